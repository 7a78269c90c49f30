"""The workstation's force calibration table (RR-1003 §2.4.2).

The strain gauges' counts mes_i become forces f_i = a_i·mes_i + b_i on the
workstation, with a table of gains a_i and offsets b_i: nominal until a
calibration (§2.4.2) estimates them. A :class:`ForceCalibration` is that
table, loaded into a robot with
:meth:`~gauche_pin.hardware.interface.Robot.set_force_calibration` and saved
as JSON.

A :class:`CalibrationFile` is what the calibration task writes
(``calibration.toml``): the table, the moving equipment's mass M and centre
of mass G (the tare of §2.10.3), the residuals, the standard errors, the
procedure, the date and the robot it was measured on; a task names it in
its ``calibration`` key.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from .._checks import frozen_array
from .._outputs import output_file
from ..errors import ConfigurationError, MissingFileError
from ..spec import LegSpec

__all__ = ["CalibrationFile", "ForceCalibration"]


@dataclasses.dataclass(frozen=True, eq=False)
class ForceCalibration:
    """The workstation's force calibration table, f_i = a_i·mes_i + b_i (§2.4.2).

    Attributes:
        gains: (6,) a_i [N/count], each > 0.
        offsets: (6,) b_i [N].

    Raises:
        InputShapeError, NonFiniteError: not six finite numbers.
        ConfigurationError: a gain ≤ 0.
    """

    gains: np.ndarray
    offsets: np.ndarray

    def __post_init__(self) -> None:
        g = frozen_array(self.gains, "gains", (6,))
        if not np.all(g > 0.0):
            raise ConfigurationError(f"force gains must be > 0 N/count, got {g.tolist()}",
                                     key="gains")
        object.__setattr__(self, "gains", g)
        object.__setattr__(self, "offsets", frozen_array(self.offsets, "offsets", (6,)))

    @classmethod
    def nominal(cls, legs: LegSpec) -> ForceCalibration:
        """The uncalibrated table: every gain the ADC's nominal count
        (``legs.force_count``), no offset."""
        return cls(np.full(6, legs.force_count), np.zeros(6))

    def convert(self, counts: Any) -> np.ndarray:
        """Forces [N] of (6,) counts (integers, or unrounded values)."""
        return self.gains * counts + self.offsets

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ForceCalibration):
            return NotImplemented
        return bool(np.array_equal(self.gains, other.gains)
                    and np.array_equal(self.offsets, other.offsets))

    def __hash__(self) -> int:
        return hash((self.gains.tobytes(), self.offsets.tobytes()))

    def to_dict(self) -> dict[str, list[float]]:
        """JSON-ready: ``{"gains_N_per_count": [...], "offsets_N": [...]}``."""
        return {"gains_N_per_count": self.gains.tolist(), "offsets_N": self.offsets.tolist()}

    @classmethod
    def from_dict(cls, data: Any, source: str | None = None) -> ForceCalibration:
        """The inverse of :meth:`to_dict`.

        Raises:
            ConfigurationError: a missing or unknown key, or bad values
                (naming ``source``).
        """
        keys = {"gains_N_per_count", "offsets_N"}
        if not isinstance(data, dict) or set(data) != keys:
            got = sorted(data) if isinstance(data, dict) else data
            raise ConfigurationError(f"a force calibration has exactly the keys "
                                     f"{sorted(keys)}, got {got!r}", source)
        try:
            return cls(data["gains_N_per_count"], data["offsets_N"])
        except ConfigurationError as exc:
            raise ConfigurationError(exc.message, source, exc.key) from exc
        except (ValueError, TypeError) as exc:
            raise ConfigurationError(str(exc), source) from exc

    def save(self, path: str | Path, *, overwrite: bool = False) -> Path:
        """Write the table as JSON to ``path`` and return the path.

        Args:
            path: the file (its folder is created if missing).
            overwrite: replace a file already there (an earlier table).

        Raises:
            OutputPathError: ``path`` cannot be written, or exists and
                ``overwrite`` is false.
        """
        p = output_file(path, overwrite=overwrite, what="force calibration file")
        p.write_text(json.dumps(self.to_dict(), indent=2) + "\n", encoding="utf-8")
        return p

    @classmethod
    def load(cls, path: str | Path) -> ForceCalibration:
        """Read a table written by :meth:`save`.

        Raises:
            MissingFileError: no such file.
            ConfigurationError: not JSON, or not a calibration.
        """
        p = Path(path)
        if not p.is_file():
            raise MissingFileError(str(p), "force calibration file")
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ConfigurationError(f"not JSON: {exc}", str(p)) from exc
        return cls.from_dict(data, str(p))


_ROBOT_KEYS = ("robot", "preset", "seed")
"""The robot description keys a calibration file records and checks."""


@dataclasses.dataclass(frozen=True, eq=False)
class CalibrationFile:
    """A calibration's result as a file (``calibration.toml``, §2.4.2).

    Attributes:
        table: the gains and offsets.
        moving_mass: M [kg], the moving equipment's mass.
        com: G (3,) [m], its centre of mass in the platform frame.
        procedure: the procedure that measured it (``"two_loads"``, ``"report"``).
        rank: its problem's rank; ``unknowns``: how many unknowns it had.
        residual: Σ of the squared equation errors [N², (N·m)²].
        report_residual: the same over the report's 25 equations' kinds.
        standard_errors: by unknown name, [N/count, N, kg, m]; None where
            the data do not determine it.
        date: when it was measured (ISO 8601, UTC).
        robot: the robot it was measured on (``robot``, and an emulator's
            ``preset`` and ``seed``).

    Raises:
        ConfigurationError: a mass ≤ 0 or non-finite values.
    """

    table: ForceCalibration
    moving_mass: float
    com: tuple[float, float, float]
    procedure: str
    rank: int
    unknowns: int
    residual: float
    report_residual: float
    standard_errors: dict[str, float | None]
    date: str
    robot: dict[str, Any]

    def __post_init__(self) -> None:
        values = [self.moving_mass, *self.com, self.residual, self.report_residual]
        if not all(isinstance(v, int | float) and math.isfinite(v) for v in values):
            raise ConfigurationError(f"non-finite values in a calibration: M "
                                     f"{self.moving_mass!r}, G {self.com!r}, residuals "
                                     f"{self.residual!r}, {self.report_residual!r}",
                                     key="moving_mass")
        if not self.moving_mass > 0.0:
            raise ConfigurationError(f"the moving mass must be > 0 kg, got "
                                     f"{self.moving_mass!r}", key="moving_mass")

    @property
    def identifiable(self) -> bool:
        """Whether the measurement determined every unknown."""
        return self.rank == self.unknowns

    @classmethod
    def from_estimate(cls, estimate: Any, robot: dict[str, Any], procedure: str,
                      date: str | None = None) -> CalibrationFile:
        """The file of a :class:`~gauche_pin.calibration.CalibrationEstimate`
        measured on the robot ``robot`` (its ``describe()``) now, or on
        ``date``."""
        when = date or datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        errors = {k: (float(v) if math.isfinite(v) else None)
                  for k, v in estimate.standard_errors.items()}
        gx, gy, gz = (float(c) for c in estimate.com)
        return cls(estimate.calibration, float(estimate.moving_mass), (gx, gy, gz),
                   procedure, int(estimate.rank),
                   len(estimate.values), float(estimate.residual),
                   float(estimate.report_residual), errors, when,
                   {k: robot[k] for k in _ROBOT_KEYS if k in robot})

    def check_robot(self, robot: dict[str, Any], source: str | None = None) -> None:
        """Refuse a robot other than the one this was measured on (its
        ``describe()``: an emulator's preset and seed draw its sensors) and
        a calibration that did not determine every unknown.

        Raises:
            ConfigurationError: naming the file and what differs.
        """
        if not self.identifiable:
            raise ConfigurationError(
                f"this calibration ({self.procedure!r} procedure) determined {self.rank} of its "
                f"{self.unknowns} unknowns: its gains' scale or G is arbitrary. Calibrate with "
                "procedure = 'two_loads'", source, "calibration")
        for key in _ROBOT_KEYS:
            if key in self.robot and key in robot and self.robot[key] != robot[key]:
                raise ConfigurationError(
                    f"measured on a robot with {key} {self.robot[key]!r}, this one has "
                    f"{robot[key]!r}: a calibration belongs to the robot it was measured on",
                    source, "calibration")

    def to_toml(self) -> str:
        """The file's text."""
        def value(v: Any) -> str:
            if isinstance(v, bool):
                return "true" if v else "false"
            if isinstance(v, int | float):
                return repr(float(v)) if isinstance(v, float) else str(v)
            if isinstance(v, str):
                return json.dumps(v, ensure_ascii=False)
            return "[" + ", ".join(value(x) for x in v) + "]"

        lines = ["# The force sensors' calibration (RR-1003 §2.4.2), written by the "
                 "calibration task.", "# f_i = a_i·mes_i + b_i; M and G tare the moving "
                 "equipment (§2.10.3). SI units.", "", "[calibration]",
                 f"gains_N_per_count = {value(self.table.gains.tolist())}",
                 f"offsets_N = {value(self.table.offsets.tolist())}",
                 f"moving_mass_kg = {value(self.moving_mass)}",
                 f"com_m = {value(list(self.com))}",
                 f"procedure = {value(self.procedure)}",
                 f"rank = {self.rank}", f"unknowns = {self.unknowns}",
                 f"residual = {value(self.residual)}",
                 f"report_residual = {value(self.report_residual)}",
                 f"date = {value(self.date)}", "", "[calibration.robot]"]
        lines += [f"{k} = {value(v)}" for k, v in self.robot.items()]
        lines += ["", "[calibration.standard_errors]  # absent: not determined"]
        lines += [f"{k} = {value(v)}" for k, v in self.standard_errors.items() if v is not None]
        return "\n".join(lines) + "\n"

    def save(self, path: str | Path, *, overwrite: bool = False) -> Path:
        """Write :meth:`to_toml` to ``path`` and return it.

        Raises:
            OutputPathError: ``path`` cannot be written, or exists and
                ``overwrite`` is false.
        """
        p = output_file(path, overwrite=overwrite, what="calibration file")
        p.write_text(self.to_toml(), encoding="utf-8")
        return p

    @classmethod
    def load(cls, path: str | Path) -> CalibrationFile:
        """Read a file written by :meth:`save`.

        Raises:
            MissingFileError: no such file.
            ConfigurationError: not TOML, or a missing, unknown or
                non-finite entry (naming the file and the key).
        """
        p = Path(path)
        if not p.is_file():
            raise MissingFileError(str(p), "calibration file")
        source = str(p)
        try:
            data = tomllib.loads(p.read_text(encoding="utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ConfigurationError(f"not TOML: {exc}", source) from exc
        table = data.get("calibration")
        if set(data) != {"calibration"} or not isinstance(table, dict):
            raise ConfigurationError("a calibration file holds one [calibration] table",
                                     source, "calibration")
        required = {"gains_N_per_count", "offsets_N", "moving_mass_kg", "com_m", "procedure",
                    "rank", "unknowns", "residual", "report_residual", "date"}
        known = required | {"robot", "standard_errors"}
        missing = sorted(required - set(table))
        if missing:
            raise ConfigurationError("missing entry", source, f"calibration.{missing[0]}")
        unknown = sorted(set(table) - known)
        if unknown:
            raise ConfigurationError("unknown entry", source, f"calibration.{unknown[0]}")
        try:
            gains = ForceCalibration(table["gains_N_per_count"], table["offsets_N"])
            com = [float(c) for c in table["com_m"]]
            if len(com) != 3 or not all(math.isfinite(c) for c in com):
                raise ConfigurationError(f"must be 3 finite numbers, got {table['com_m']!r}",
                                         key="com_m")
            errors: dict[str, float | None] = {
                str(k): float(v) for k, v in table.get("standard_errors", {}).items()}
            return cls(gains, float(table["moving_mass_kg"]), (com[0], com[1], com[2]),
                       str(table["procedure"]), int(table["rank"]), int(table["unknowns"]),
                       float(table["residual"]), float(table["report_residual"]), errors,
                       str(table["date"]), dict(table.get("robot", {})))
        except ConfigurationError as exc:
            raise ConfigurationError(exc.message, source, f"calibration.{exc.key}"
                                     if exc.key else "calibration") from exc
        except (TypeError, ValueError) as exc:
            raise ConfigurationError(str(exc), source, "calibration") from exc
