"""The workstation's force calibration table (RR-1003 §2.4.2).

The strain gauges' counts mes_i become forces f_i = a_i·mes_i + b_i on the
workstation, with a table of gains a_i and offsets b_i: nominal until a
calibration (§2.4.2) estimates them. A :class:`ForceCalibration` is that
table, loaded into a robot with
:meth:`~gauche_pin.hardware.interface.Robot.set_force_calibration` and saved
as JSON.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from .._checks import frozen_array
from .._outputs import output_file
from ..errors import ConfigurationError, MissingFileError
from ..spec import LegSpec

__all__ = ["ForceCalibration"]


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
