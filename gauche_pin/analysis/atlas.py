"""Atlases: a quantity over a grid of two free pose coordinates (RR-1003
Figs 2.3-2.12, 4.1-4.7, 5.4-5.9).

The report studies its indices by sweeping two of the six coordinates
(x, y, z, ψ, θ, φ) of the platform centre C, the other four held at a base
pose, and drawing the result as a 3-D view. :func:`atlas` does this for any
quantity of :data:`QUANTITIES` and any two coordinates, vectorised: the
N = n0·n1 poses are built at once, their inverse Jacobians come from one
batched kernel (that of :func:`gauche_pin.inverse_jacobian_batch`), and each quantity
is a reduction over that (N, 6, 6) stack (:mod:`.quantities`).

Coordinates are SI: x, y, z in m, ψ, θ, φ in rad (z-x-z Euler angles,
R = Rz(ψ)·Rx(θ)·Rz(φ)). The report's units (cm, N/cm, N·cm, ...) are only
a view: :attr:`Atlas.report_values` and the plots.

The atlas evaluates the geometry at every grid pose whether or not the legs
can reach it (the report's own Fig. 5.4 sweeps ±30 cm, far beyond the
strokes); :attr:`Atlas.reachable` marks the poses the platform can take:
every leg length within its stroke, in the working assembly mode
(:mod:`gauche_pin.kinematics.assembly`: legs up, platform upright,
universal joints within ±90°).

The poses are computed :data:`CHUNK` at a time, so that the memory is that
of the values and of one chunk's work (:func:`atlas_memory`), whatever the
grid; an atlas that would need more than its limit (by default
:data:`MEMORY_FRACTION` of the available memory, :func:`memory_limit`) is
refused before anything is allocated. Every pose is computed alone, so the
values do not depend on the chunking: they are bit for bit those of one
batch of all the poses.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from .._checks import as_array, as_positive, split_pose
from ..errors import ConfigurationError, InputShapeError, MemoryLimitError, NonFiniteError
from ..geometry import Geometry
from ..kinematics._kernels import jinv_batch_from, legs_batch
from ..kinematics.assembly import working_mask
from ..poses import euler_to_rotation, pose_to_coordinates
from .quantities import (
    _inverse,
    characteristic_length,
    condition_number_of,
    force_error_of,
    manipulability_of,
    max_cartesian_velocity_of,
    max_load_of,
)

__all__ = [
    "CHUNK",
    "COORDINATES",
    "MEMORY_FRACTION",
    "PLOT_DIGITS",
    "PLOT_FLOOR",
    "QUANTITIES",
    "Atlas",
    "Extremum",
    "Quantity",
    "atlas",
    "atlas_memory",
    "grid_axis",
    "memory_limit",
    "quantity",
    "round_values",
]

COORDINATES = ("x", "y", "z", "psi", "theta", "phi")
"""The six pose coordinates an atlas may sweep: position of C [m], z-x-z
Euler angles [rad]."""

PLOT_DIGITS = 8
"""Significant digits an atlas keeps for drawing (:meth:`Atlas.rounded`)."""
PLOT_FLOOR = 1e-10
"""Below this fraction of an atlas's largest finite |value|, a value is
rounding noise (about 1e-15 of it here) and is drawn as 0."""

CHUNK = 4096
"""Poses an atlas computes at a time."""

MEMORY_FRACTION = 0.5
"""Share of the available memory an atlas may take by default."""

BYTES_PER_POSE = 2 * 1024
"""Memory of one pose in a chunk's work [B]: its pose, leg vectors,
inverse Jacobian and a reduction's temporaries (1.3 kB at most, measured
over every quantity, and a margin)."""

BYTES_PER_VALUE = 8 + 1 + 16
"""Memory the result keeps per pose [B]: its value and reachable flag, and
the temporaries of :meth:`Atlas.minimum` (the same size again)."""

_ANGLE = frozenset(("psi", "theta", "phi"))
_SYMBOL = {"x": "x", "y": "y", "z": "z", "psi": "ψ", "theta": "θ", "phi": "φ"}

Reducer = Callable[[np.ndarray, "_Params"], np.ndarray]


@dataclasses.dataclass(frozen=True)
class _Params:
    """The limits and constants the reducers use (SI)."""

    k: float
    leg_speed: float
    leg_force: float
    count: float
    length: float


def _stiffness_diagonal(A: np.ndarray, p: _Params) -> np.ndarray:
    # diag(k·Jinvᵀ·Jinv): the squared norms of the columns.
    return p.k * np.einsum("nij,nij->nj", A, A)


def _compliance_diagonal(A: np.ndarray, p: _Params) -> np.ndarray:
    # diag(Jinv⁻¹·Jinv⁻ᵀ)/k: the squared norms of the rows of Jinv⁻¹.
    inv = _inverse(A)
    return np.einsum("nij,nij->ni", inv, inv) / p.k


def _velocity(A: np.ndarray, p: _Params) -> np.ndarray:
    return max_cartesian_velocity_of(A, p.leg_speed)


def _load(A: np.ndarray, p: _Params) -> np.ndarray:
    return max_load_of(A, p.leg_force)


def _force_error(A: np.ndarray, p: _Params) -> np.ndarray:
    return force_error_of(A, p.count)


def _manipulability(A: np.ndarray, p: _Params) -> np.ndarray:
    return manipulability_of(A)[:, None]


def _condition(A: np.ndarray, p: _Params) -> np.ndarray:
    return condition_number_of(A, p.length)[:, None]


@dataclasses.dataclass(frozen=True)
class Quantity:
    """One scalar an atlas can map.

    Attributes:
        name: the registry key (``"K_xx"``, ``"v_x"``, ``"F_z"``, ...).
        description: what it is, with its report section.
        unit: its SI unit.
        report_unit: the unit the report draws it in.
        report_scale: SI value × ``report_scale`` = report value.
        reduce: (N, 6, 6) Jinv stack and parameters → (N, m) values.
        column: which of the m columns.
        figures: the report's figures of this quantity.
    """

    name: str
    description: str
    unit: str
    report_unit: str
    report_scale: float
    reduce: Reducer = dataclasses.field(repr=False)
    column: int = 0
    figures: tuple[str, ...] = ()


def _registry() -> dict[str, Quantity]:
    q: dict[str, Quantity] = {}
    lin = ("x", "y", "z")

    def add(name: str, *args: Any, **kw: Any) -> None:
        q[name] = Quantity(name, *args, **kw)

    stiff_figs = {"xx": ("4.1",), "zz": ("4.2",), "rx": ("4.3",), "rz": ("4.4",)}
    for j, a in enumerate(("xx", "yy", "zz", "rx", "ry", "rz")):
        rot = j >= 3
        add(f"K_{a}", f"stiffness diagonal term K_{a} (§4.2)",
            "N·m/rad" if rot else "N/m", "N·cm/rad" if rot else "N/cm",
            1e2 if rot else 1e-2, _stiffness_diagonal, j, stiff_figs.get(a, ()))
        add(f"C_{a}", f"compliance diagonal term C_{a} (§4.2)",
            "rad/(N·m)" if rot else "m/N", "rad/(N·cm)" if rot else "cm/N",
            1e-2 if rot else 1e2, _compliance_diagonal, j)
    vel_figs = {"v_x": ("4.5",), "v_y": ("4.6",), "omega_x": ("4.7",)}
    for j, a in enumerate(lin):
        add(f"v_{a}", f"largest velocity of C along {a} for the leg speed limit (§4.4)",
            "m/s", "cm/s", 1e2, _velocity, j, vel_figs.get(f"v_{a}", ()))
        add(f"omega_{a}", f"largest angular velocity about {a} for the leg speed limit (§4.4)",
            "rad/s", "rad/s", 1.0, _velocity, j + 3, vel_figs.get(f"omega_{a}", ()))
        add(f"F_{a}", f"largest force at C along {a} for the leg force limit (§2.4.4)",
            "N", "N", 1.0, _load, j, {"x": ("2.9",), "y": ("2.10",),
                                      "z": ("2.11", "2.12")}[a])
        add(f"M_{a}", f"largest moment about {a} at C for the leg force limit (§2.4.4)",
            "N·m", "N·cm", 1e2, _load, j + 3)
        add(f"dF_{a}", f"worst error of F_{a} from one ADC count per leg (§2.4.3)",
            "N", "N", 1.0, _force_error, j, {"x": ("2.3", "2.6"), "y": ("2.4", "2.7"),
                                             "z": ("2.5", "2.8")}[a])
        add(f"dM_{a}", f"worst error of M_{a} from one ADC count per leg (§2.4.3)",
            "N·m", "N·cm", 1e2, _force_error, j + 3)
    add("manipulability", "manipulability |det Jinv| (§5.3)", "m³", "cm³", 1e6,
        _manipulability, 0, ("5.4", "5.5", "5.6", "5.7", "5.8", "5.9"))
    add("condition", "condition number of Jinv, moment columns over the platform radius",
        "1", "1", 1.0, _condition, 0)
    return q


QUANTITIES: Mapping[str, Quantity] = _registry()
"""Every quantity :func:`atlas` can map, by name."""


def quantity(name: str) -> Quantity:
    """The :class:`Quantity` called ``name``.

    Raises:
        ConfigurationError: an unknown name (the message lists the known ones).
    """
    if not isinstance(name, str) or name not in QUANTITIES:
        raise ConfigurationError(f"unknown quantity {name!r}; known: {', '.join(QUANTITIES)}",
                                 key="quantity")
    return QUANTITIES[name]


@dataclasses.dataclass(frozen=True)
class Extremum:
    """Where an atlas reaches its minimum or maximum.

    Attributes:
        value: the value [the quantity's SI unit].
        coordinates: the two swept coordinates there [m or rad].
        index: its (i, j) in :attr:`Atlas.values`.
    """

    value: float
    coordinates: tuple[float, float]
    index: tuple[int, int]


@dataclasses.dataclass(frozen=True)
class Atlas:
    """A quantity over a grid of two pose coordinates.

    Attributes:
        quantity: the :class:`Quantity` mapped.
        axes: the two swept coordinates, from :data:`COORDINATES`.
        grid: the two 1-D arrays of swept values [m or rad], ascending or as
            given.
        values: (n0, n1), ``values[i, j]`` at ``(grid[0][i], grid[1][j])``
            [the quantity's SI unit]. Near a singular pose the loads along
            the singular direction fall to zero and the compliances grow
            without bound; NaN only where Jinv could not be inverted at all.
        reachable: (n0, n1) bool, every leg length within its stroke and the
            pose in the working assembly mode
            (:mod:`gauche_pin.kinematics.assembly`).
        base: (6,) the coordinates of the fixed four (x, y, z [m], ψ, θ, φ
            [rad]).
        geometry: the geometry's name.
    """

    quantity: Quantity
    axes: tuple[str, str]
    grid: tuple[np.ndarray, np.ndarray]
    values: np.ndarray
    reachable: np.ndarray
    base: np.ndarray
    geometry: str

    @property
    def report_values(self) -> np.ndarray:
        """The values in the report's unit (:attr:`Quantity.report_unit`)."""
        return self.values * self.quantity.report_scale

    def rounded(self, digits: int = PLOT_DIGITS, floor: float = PLOT_FLOOR) -> Atlas:
        """This atlas with its values rounded (:func:`round_values`): what
        the figures draw, so that their pixels and extremum markers do not
        depend on the last bits of the values, which change with the CPU,
        BLAS kernel or thread count (their noise, about 1e-15 relative, is
        far below 8 digits, and mirror-image values become exactly equal,
        so that their ties are decided by the scan order alone)."""
        values = round_values(self.values, digits, floor)
        values.setflags(write=False)
        return dataclasses.replace(self, values=values)

    def report_grid(self) -> tuple[np.ndarray, np.ndarray]:
        """The grid in the report's units: cm for positions, degrees for angles."""
        return (_to_report(self.axes[0], self.grid[0]), _to_report(self.axes[1], self.grid[1]))

    def minimum(self, rtol: float = 1e-9) -> Extremum:
        """The smallest value and where (see :meth:`_extremum` for ties)."""
        return self._extremum(-1.0, rtol)

    def maximum(self, rtol: float = 1e-9) -> Extremum:
        """The largest value and where (see :meth:`_extremum` for ties)."""
        return self._extremum(1.0, rtol)

    def _extremum(self, sign: float, rtol: float) -> Extremum:
        """Values within ``rtol`` of the extremum tie (mirror-image points of
        a symmetric platform differ by rounding only); a tie goes to the first
        point in a scan with the first axis outermost, ascending (the
        report's convention, REPRODUCTION.md; "first" in the order of the
        grids as given). NaN values are ignored; an infinite value (a leg
        unmoved by that axis) is an extremum like any other."""
        v = sign * self.values
        valid = ~np.isnan(v)
        if not valid.any():
            raise ConfigurationError(f"atlas of {self.quantity.name} has only NaN values",
                                     key="values")
        best = np.max(v[valid])
        tie = rtol * max(abs(best), np.finfo(float).tiny) if np.isfinite(best) else 0.0
        close = valid & (v >= best - tie)
        flat = int(np.flatnonzero(close.ravel())[0])
        i, j = divmod(flat, self.values.shape[1])
        return Extremum(float(self.values[i, j]),
                        (float(self.grid[0][i]), float(self.grid[1][j])), (i, j))


def round_values(values: Any, digits: int = PLOT_DIGITS, floor: float = PLOT_FLOOR
                 ) -> np.ndarray:
    """``values`` rounded to ``digits`` significant digits, and set to 0 where
    |value| < floor·max|finite values| (rounding noise about a zero, e.g. the
    manipulability on a singularity). NaN and ±∞ are kept.

    The decimal rounding is Python's correctly rounded ``format``, so the
    result is the same on every platform for the same input.

    Raises:
        ConfigurationError: ``digits`` not an integer in 1..17, or ``floor``
            not in [0, 1).
    """
    if isinstance(digits, bool) or not isinstance(digits, (int, np.integer)) \
            or not 1 <= digits <= 17:
        raise ConfigurationError(f"digits must be an integer in 1..17, got {digits!r}",
                                 key="digits")
    f = float(floor)
    if not 0.0 <= f < 1.0:
        raise ConfigurationError(f"floor must be in [0, 1), got {floor!r}", key="floor")
    v = np.array(values, dtype=float)
    finite = np.isfinite(v)
    if not finite.any():
        return v
    limit = f * float(np.abs(v[finite]).max())
    spec = f".{int(digits) - 1}e"
    flat = v.reshape(-1)
    for i in np.flatnonzero(finite.reshape(-1)):
        x = float(flat[i])
        flat[i] = 0.0 if abs(x) < limit else float(format(x, spec))
    return flat.reshape(v.shape)


def _to_report(axis: str, values: np.ndarray) -> np.ndarray:
    return np.degrees(values) if axis in _ANGLE else values * 1e2


def grid_axis(start: float, stop: float, n: int, name: str = "range") -> np.ndarray:
    """``n`` evenly spaced values from ``start`` to ``stop`` included
    (``numpy.linspace``), validated.

    Raises:
        NonFiniteError: a NaN or infinite bound.
        ConfigurationError: ``n`` < 1, or not an integer.
    """
    bounds = np.array([start, stop], dtype=float)
    if not np.isfinite(bounds).all():
        raise NonFiniteError(name, (start, stop))
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise ConfigurationError(f"the number of points must be an integer, got n = {n!r}",
                                 key=name)
    if n < 1:
        raise ConfigurationError(f"a grid needs at least 1 point, got n = {n!r}", key=name)
    return np.linspace(bounds[0], bounds[1], int(n))


def _axes(axes: Any) -> tuple[str, str]:
    if isinstance(axes, str):
        axes = tuple(a.strip() for a in axes.split(","))
    try:
        names = tuple(axes)
    except TypeError:
        raise ConfigurationError(f"axes must be two coordinate names, got {axes!r}",
                                 key="axes") from None
    if len(names) != 2:
        raise ConfigurationError(f"an atlas sweeps two coordinates, got {names!r}", key="axes")
    for a in names:
        if a not in COORDINATES:
            raise ConfigurationError(f"unknown coordinate {a!r}; known: {', '.join(COORDINATES)}",
                                     key="axes")
    if names[0] == names[1]:
        raise ConfigurationError(f"the two coordinates must differ, got {names!r}", key="axes")
    return (str(names[0]), str(names[1]))


def _grids(ranges: Any, n: Any, grid: Any) -> tuple[np.ndarray, np.ndarray]:
    if grid is not None:
        if isinstance(grid, (str, bytes)) or not hasattr(grid, "__len__") or len(grid) != 2:
            raise InputShapeError("grid", np.shape(grid) if hasattr(grid, "__len__") else (),
                                  "two 1-D arrays")
        out = []
        for k, g in enumerate(grid):
            if np.ndim(g) != 1 or np.size(g) < 1:
                raise ConfigurationError(
                    f"grid {k} must be a 1-D array of at least 1 point, got shape "
                    f"{np.shape(g)}", key="grid")
            out.append(as_array(g, f"grid[{k}]", (None,)).copy())
        return out[0], out[1]
    if ranges is None:
        raise ConfigurationError("give the ranges of the two coordinates or the grid",
                                 key="ranges")
    try:
        r = np.asarray(ranges, dtype=float)
    except (TypeError, ValueError):
        raise InputShapeError("ranges", (), "(2, 2) numbers: ((start0, stop0), (start1, "
                              "stop1))") from None
    if r.shape != (2, 2):
        raise InputShapeError("ranges", r.shape, "(2, 2): ((start0, stop0), (start1, stop1))")
    counts = (n, n) if np.ndim(n) == 0 else tuple(n)
    if len(counts) != 2:
        raise InputShapeError("n", (len(counts),), "an int or two ints")
    return (grid_axis(r[0, 0], r[0, 1], counts[0], "ranges[0]"),
            grid_axis(r[1, 0], r[1, 1], counts[1], "ranges[1]"))


def grid_poses(axes: Sequence[str], grid: tuple[np.ndarray, np.ndarray], base: np.ndarray,
               rotation: np.ndarray | None = None, start: int = 0, stop: int | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """The (N, 3) positions [m] and (N, 3, 3) rotations of an atlas's poses,
    first axis outermost (N = n0·n1), or of its poses ``start`` to ``stop``
    (flat indices) only. Without a swept angle every pose has ``rotation``
    (default the base angles' rotation)."""
    n1 = len(grid[1])
    end = len(grid[0]) * n1 if stop is None else stop
    flat = np.arange(start, end)
    coords = np.broadcast_to(base, (len(flat), 6)).copy()
    coords[:, COORDINATES.index(axes[0])] = grid[0][flat // n1]
    coords[:, COORDINATES.index(axes[1])] = grid[1][flat % n1]
    if _ANGLE.isdisjoint(axes):
        R0 = euler_to_rotation(*base[3:]) if rotation is None else rotation
        R = np.broadcast_to(R0, (len(coords), 3, 3))
    else:
        R = euler_to_rotation(coords[:, 3], coords[:, 4], coords[:, 5])
    return np.ascontiguousarray(coords[:, :3]), R


def atlas_memory(shape: tuple[int, int]) -> int:
    """Estimated memory of an atlas of ``shape`` = (n0, n1) poses [B]: what
    its result keeps, and one chunk's work (:data:`BYTES_PER_VALUE`,
    :data:`BYTES_PER_POSE`, :data:`CHUNK`)."""
    n = int(shape[0]) * int(shape[1])
    return n * BYTES_PER_VALUE + min(n, CHUNK) * BYTES_PER_POSE


def memory_limit(fraction: float = MEMORY_FRACTION) -> tuple[float, str]:
    """(limit [B], where it comes from): ``fraction`` of the memory available
    to this process, the smaller of the system's (``MemAvailable`` of
    /proc/meminfo, else the free pages of ``os.sysconf``) and the room left
    under a cgroup's limit (containers); (inf, "no limit known") when none
    can be read."""
    available, source = float("inf"), "no limit known"
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    available, source = float(line.split()[1]) * 1024.0, "available memory"
                    break
    except (OSError, ValueError, IndexError):
        pass
    if available == float("inf"):
        try:
            available = float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
            source = "free memory"
        except (AttributeError, OSError, ValueError):
            pass
    try:
        with open("/sys/fs/cgroup/memory.max", encoding="ascii") as f:
            cap = f.read().strip()
        if cap != "max":
            with open("/sys/fs/cgroup/memory.current", encoding="ascii") as f:
                room = float(cap) - float(f.read().strip())
            if room < available:
                available, source = max(room, 0.0), "memory left under the cgroup's limit"
    except (OSError, ValueError):
        pass
    share = "half" if fraction == 0.5 else f"{fraction:g} ×"
    return fraction * available, f"{share} the {source}" if available != float("inf") else source


def atlas(geometry: Geometry, name: str, axes: Any = ("x", "y"), ranges: Any = None, *,
          n: Any = 20, grid: Any = None, base: Any = None, k: float | None = None,
          leg_speed: float | None = None, leg_force: float | None = None,
          count: float | None = None, length: float | None = None,
          max_memory: float | None = None) -> Atlas:
    """Map the quantity ``name`` over two pose coordinates.

    Args:
        geometry: the platform.
        name: a key of :data:`QUANTITIES` (``"K_xx"``, ``"v_x"``, ``"F_z"``,
            ``"dF_x"``, ``"manipulability"``, ...).
        axes: the two swept coordinates, e.g. ``("x", "y")`` or ``"psi,theta"``.
        ranges: ((start0, stop0), (start1, stop1)) [m or rad], each swept with
            ``n`` points, bounds included.
        n: points per axis, an int or a pair.
        grid: instead of ``ranges`` and ``n``, the two 1-D arrays of values.
        base: the pose (:class:`pinocchio.SE3`) or (6,) coordinates [m, rad]
            holding the four other coordinates; default the geometry's
            nominal pose. A pose is used as is when only positions are swept;
            to sweep an angle from a yawed pose with θ = 0, where Euler angles
            only define ψ ± φ, give coordinates.
        k: leg stiffness for K and C [N/m]; default the geometry's
            (``geometry.legs.damper_stiffness``).
        leg_speed: leg speed limit for the velocities [m/s]; default
            ``geometry.legs.max_speed``.
        leg_force: leg force limit for the loads [N]; default
            ``geometry.legs.sensor_range``.
        count: one ADC count of a leg force for the errors [N]; default
            ``geometry.legs.force_count``.
        length: length scaling the moment columns of Jinv for the condition
            number [m]; default the platform radius
            (:func:`~gauche_pin.analysis.quantities.characteristic_length`).
        max_memory: the memory the atlas may take [B]; default
            :data:`MEMORY_FRACTION` of the available memory
            (:func:`memory_limit`).

    Returns:
        The :class:`Atlas`.

    Raises:
        MemoryLimitError: the atlas would need more than ``max_memory``
            (:func:`atlas_memory`); raised before the work.
        ConfigurationError: an unknown quantity or coordinate, a grid of zero
            points, a non-positive limit, an angle swept from a θ = 0 pose.
        NonFiniteError: NaN or infinite ranges, grid or base.
        InputShapeError: ranges not (2, 2).
    """
    q = quantity(name)
    ax = _axes(axes)
    g = _grids(ranges, n, grid)
    shape = (len(g[0]), len(g[1]))
    if max_memory is None:
        limit, source = memory_limit()
    else:
        limit, source = as_positive(max_memory, "max_memory", "B"), "max_memory"
    estimate = atlas_memory(shape)
    if estimate > limit:
        raise MemoryLimitError(f"an atlas of {shape[0]} × {shape[1]} poses", estimate, limit,
                               source, "use fewer points")
    if base is None:
        base = geometry.nominal_pose
    R0 = None
    if hasattr(base, "homogeneous") or np.shape(base) == (4, 4):
        _, R0 = split_pose(base, "base")
        b = pose_to_coordinates(base)
        yaw = math.atan2(float(R0[1, 0]), float(R0[0, 0]))
        if not _ANGLE.isdisjoint(ax) and abs(R0[2, 2]) > 1.0 - 1e-12 and abs(yaw) > 1e-12:
            # θ = 0 (or π) with a yaw: only ψ ± φ is defined, so sweeping one
            # angle from this pose would silently hold an arbitrary split.
            raise ConfigurationError(
                f"the base pose has θ = {np.degrees(b[4]):.6g}°, where the Euler angles "
                "only define ψ ± φ: give base as coordinates (x, y, z, ψ, θ, φ) to sweep "
                f"{'/'.join(a for a in ax if a in _ANGLE)}", key="base")
    else:
        b = as_array(base, "base", (6,)).copy()  # frozen below: never the caller's array
    if length is None:
        length = characteristic_length(geometry)
    legs = geometry.legs
    k = legs.damper_stiffness if k is None else k
    leg_speed = legs.max_speed if leg_speed is None else leg_speed
    leg_force = legs.sensor_range if leg_force is None else leg_force
    count = legs.force_count if count is None else count
    params = _Params(as_positive(k, "k", "N/m"), as_positive(leg_speed, "leg_speed", "m/s"),
                     as_positive(leg_force, "leg_force", "N"), as_positive(count, "count", "N"),
                     as_positive(length, "length", "m"))
    total = shape[0] * shape[1]
    values = np.empty(total)
    reachable = np.empty(total, dtype=bool)
    lo, hi = geometry.stroke
    for start in range(0, total, CHUNK):
        stop = min(start + CHUNK, total)
        P, R = grid_poses(ax, g, b, R0, start, stop)
        CB, d, rho = legs_batch(geometry, P, R)
        Jinv = jinv_batch_from(CB, d, rho)
        with np.errstate(divide="ignore", invalid="ignore"):
            values[start:stop] = q.reduce(Jinv, params)[:, q.column]
        reach = ((rho >= lo) & (rho <= hi)).all(axis=1)
        reach &= working_mask(geometry, d, R)
        reachable[start:stop] = reach
    values = values.reshape(shape)
    reachable = reachable.reshape(shape)
    for a in (*g, values, reachable, b):
        a.setflags(write=False)
    return Atlas(q, ax, g, values, reachable, b, geometry.name)
