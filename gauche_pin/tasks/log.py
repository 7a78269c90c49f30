"""The log of a task run: one row per control cycle, plus metadata.

A :class:`RunLog` holds named columns (numpy arrays of equal length) and a
metadata mapping. It is written as ``log.csv`` (a header line of column
names, one row per cycle) and ``run.json`` (the metadata), and read back by
:meth:`RunLog.load`, so statistics, plots and the viewer's replay work from
the files as well as from a live run.

Columns of a contour or crank run (SI units; world axes unless said):

================  ==========================================================
``t``             time of the reading [s]
``mode``          controller mode: 0 search, 1 contact, 2 lost, 3 other
``status``        0 when the cycle was ``ok``, 1 for a safe stop
``x, y, z``       estimated position of C [m]
``rx, ry, rz``    estimated orientation of the platform, rotation vector [rad]
``u, v``          the tool's point in the object's (platform) frame [m]: the
                  contour as traced on the object
``fx, fy, fz``    measured force the robot exerts on its environment, after
                  gravity compensation, before the friction correction [N]
``fu, fv``        the same force in the object's frame, its plane part [N]
``force``         its magnitude in the task plane, ``hypot(fu, fv)`` [N]
``true_normal``   the emulator's true normal contact force [N] (NaN when
                  unknown, e.g. on a real robot)
``true_friction`` the emulator's true tangential contact force [N] (NaN)
``rho1..rho6``    measured leg lengths [m]
``f1..f6``        measured leg forces, tension positive [N]
``rhodot1..6``    ordered leg speeds [m/s]
``cycle``         controller cycle time [s]
``held``          legs whose force reading the controller held at its last
                  good value (a saturated count or a rejected glitch), as
                  the bitmask Σ 2^(i−1) over those legs i (0: none)
``saturated``     legs whose force count was at an ADC limit, same bitmask
================  ==========================================================

Metadata keys written by the tasks: ``task`` (kind), ``name``, ``source``
(the task file), ``robot`` (the robot's ``describe()``: ``robot``, and an
emulator's ``preset``, ``seed`` and ``scene``, a remote robot's
``address``, ``mode``, ``server`` and measured ``link_latency_ms``),
``force_setpoint`` [N], ``speed`` [m/s], ``contact_threshold`` [N],
``link_period`` [s] (the robot's), ``duration`` [s] (robot time),
``wall_time`` [s], ``stop`` (why the run ended), ``saturated_readings``
and ``rejected_readings`` (per leg, the force readings the controller held:
saturated counts, rejected glitches), and each task's own: a contour's
``object``, ``tool_position`` [m], ``r_tool`` [m], ``tool_height`` [m]; a
crank's ``centre`` [m] and ``radius`` [m].
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .._outputs import output_folder
from ..errors import ConfigurationError, InputShapeError, MissingFileError, OutputPathError

__all__ = ["CONTOUR_COLUMNS", "MODE_CODES", "RunLog"]

MODE_CODES = {"search": 0, "contact": 1, "lost": 2}
"""The ``mode`` column's codes (any other mode is 3)."""

CONTOUR_COLUMNS: tuple[str, ...] = (
    "t", "mode", "status", "x", "y", "z", "rx", "ry", "rz", "u", "v", "fx", "fy", "fz",
    "fu", "fv", "force", "true_normal", "true_friction",
    *(f"rho{i}" for i in range(1, 7)), *(f"f{i}" for i in range(1, 7)),
    *(f"rhodot{i}" for i in range(1, 7)), "cycle", "held", "saturated",
)
"""The columns of a contour or crank run, in file order."""


class RunLog:
    """Columns of equal length (one row per control cycle) and metadata.

    Args:
        columns: name → 1-D array, all the same length.
        metadata: JSON-serialisable values describing the run.

    Raises:
        InputShapeError: columns of different lengths or not 1-D.
    """

    def __init__(self, columns: Mapping[str, Any], metadata: Mapping[str, Any] | None = None
                 ) -> None:
        cols = {str(k): np.asarray(v, dtype=float) for k, v in columns.items()}
        n = len(next(iter(cols.values()))) if cols else 0
        for k, v in cols.items():
            if v.shape != (n,):
                raise InputShapeError(f"log column {k!r}", v.shape, f"({n},)")
        self.columns = cols
        self.metadata: dict[str, Any] = dict(metadata or {})

    # -- building ------------------------------------------------------------------

    @classmethod
    def from_rows(cls, names: Iterable[str], rows: Iterable[Iterable[float]],
                  metadata: Mapping[str, Any] | None = None) -> RunLog:
        """A log from rows of values in the order of ``names``."""
        names = list(names)
        data = np.array([list(r) for r in rows], dtype=float).reshape(-1, len(names))
        return cls({n: data[:, i] for i, n in enumerate(names)}, metadata)

    # -- access --------------------------------------------------------------------

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            raise ConfigurationError(f"no column {name!r} in the log; it has "
                                     f"{', '.join(self.columns)}", key=name) from None

    def __contains__(self, name: object) -> bool:
        return name in self.columns

    def stack(self, *names: str) -> np.ndarray:
        """Columns side by side, (n, len(names))."""
        return np.column_stack([self[n] for n in names])

    def select(self, mask: np.ndarray) -> RunLog:
        """The rows where ``mask`` is true, same metadata."""
        return RunLog({k: v[mask] for k, v in self.columns.items()}, self.metadata)

    # -- files ---------------------------------------------------------------------

    def save(self, folder: str | Path, *, overwrite: bool = False) -> tuple[Path, Path]:
        """Write ``log.csv`` and ``run.json`` into ``folder`` (created).

        Args:
            folder: the folder.
            overwrite: replace a ``log.csv`` or ``run.json`` already there
                (an earlier log); without it such a folder is refused.

        Raises:
            OutputPathError: ``folder`` cannot be made or written, or it
                holds an earlier log and ``overwrite`` is false.
        """
        out = output_folder(folder, overwrite=True, what="log folder")
        csv_path, json_path = out / "log.csv", out / "run.json"
        earlier = [p.name for p in (csv_path, json_path) if p.exists()]
        if earlier and not overwrite:
            raise OutputPathError(str(out), f"it holds an earlier log ({', '.join(earlier)}); "
                                  "pass overwrite=True to replace it, or choose another folder")
        names = list(self.columns)
        data = np.column_stack([self.columns[n] for n in names]) if names else np.zeros((0, 0))
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(names)
        for row in data:
            writer.writerow([_number(x) for x in row])
        csv_path.write_text(buffer.getvalue(), encoding="utf-8")
        json_path.write_text(json.dumps(self.metadata, indent=2, default=_jsonable) + "\n",
                             encoding="utf-8")
        return csv_path, json_path

    @classmethod
    def load(cls, folder: str | Path) -> RunLog:
        """Read a log written by :meth:`save` (``folder`` or its ``log.csv``).

        Raises:
            MissingFileError: no ``log.csv`` there.
            ConfigurationError: a malformed file.
        """
        path = Path(folder)
        csv_path = path if path.suffix == ".csv" else path / "log.csv"
        if not csv_path.is_file():
            raise MissingFileError(str(csv_path), "run log")
        json_path = csv_path.with_name("run.json")
        try:
            with csv_path.open(encoding="utf-8", newline="") as handle:
                reader = csv.reader(handle)
                names = next(reader)
                rows = [[float(x) for x in row] for row in reader]
        except (StopIteration, ValueError) as exc:
            raise ConfigurationError(f"malformed run log: {exc}", str(csv_path)) from exc
        if any(len(r) != len(names) for r in rows):
            raise ConfigurationError("malformed run log: rows of different lengths",
                                     str(csv_path))
        metadata: dict[str, Any] = {}
        if json_path.is_file():
            try:
                metadata = json.loads(json_path.read_text(encoding="utf-8"))
            except json.JSONDecodeError as exc:
                raise ConfigurationError(f"malformed run metadata: {exc}",
                                         str(json_path)) from exc
        return cls.from_rows(names, rows, metadata)


def _number(x: float) -> str:
    return "nan" if math.isnan(x) else repr(float(x))


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON-serialisable: {value!r}")
