"""The platform's performance at a pose (RR-1003 §2.4.3-2.4.4, §4.2-4.4, §5.3).

Every quantity is a function of the inverse Jacobian J⁻¹ (rows
(n_i, CB_i × n_i), world axes, twists (v, ω) of C), so each one is given at
one pose (``stiffness(geometry, pose)``) and, vectorised, over a stack of
inverse Jacobians (``stiffness_of(Jinv)`` with Jinv of shape (N, 6, 6)) for
the atlases of :mod:`gauche_pin.analysis.atlas`. Axes are ordered
(x, y, z, rx, ry, rz): forces [N] and moments about C [N·m], velocities of
C [m/s] and angular velocities [rad/s], world axes.

* the stiffness K = k·Jinvᵀ·Jinv (§4.2; the report writes "k J⁻¹ J⁻ᵗ" in
  its transposed convention), with the dampers' k = 800 N/cm, and the
  compliance C = K⁻¹ (the report shows it with k = 1; its "K = JJᵀ/k" is
  this compliance);
* the largest Cartesian velocity along each axis alone for a leg speed
  limit (§4.4): v_max,j = ρ̇_max / max_i |Jinv_ij|;
* the largest load along each axis alone for a leg force limit (§2.4.4):
  the leg forces of a unit wrench along j are the column j of Jinv⁻ᵀ, so
  F_max,j = f_max / max_i |(Jinv⁻ᵀ)_ij|;
* the worst Cartesian force error of one ADC count on every leg force
  (§2.4.3): ΔF_j = Δf·Σ_i |Jinv_ij| (the signs chosen worst);
* the manipulability |det Jinv| (§5.3) and the condition number.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .._checks import _has_shape, as_array, as_positive
from ..errors import ConfigurationError
from ..geometry import Geometry
from ..kinematics import inverse_jacobian
from . import subspace

__all__ = [
    "AXES",
    "REPORT_FORCE_COUNT",
    "StiffnessModes",
    "characteristic_length",
    "compliance",
    "compliance_of",
    "compliance_to_report",
    "condition_number",
    "condition_number_of",
    "force_error",
    "force_error_of",
    "manipulability",
    "manipulability_of",
    "max_cartesian_velocity",
    "max_cartesian_velocity_of",
    "max_load",
    "max_load_of",
    "stiffness",
    "stiffness_modes",
    "stiffness_modes_of",
    "stiffness_of",
    "stiffness_to_report",
]

AXES = ("x", "y", "z", "rx", "ry", "rz")
"""The order of the six axes of every quantity: translations of C, then
rotations about axes through C, world axes."""

REPORT_FORCE_COUNT = 0.15
"""The report's rounded force of one ADC count [N] ("about 0.15 N", §2.4.3),
with which it computes its force errors; the hardware's own count is
``geometry.legs.force_count`` (0.146 N on the main gauche), the default of
:func:`force_error`."""

# The hardware limits (k, the jacks' speed, the sensors' range, one ADC count)
# are the platform's: ``geometry.legs`` (gauche_pin.spec.LegSpec). The
# functions of a geometry read them there unless given; those of a bare
# inverse Jacobian (``*_of``) take them as arguments.


def _stack(Jinv: Any, name: str = "Jinv") -> np.ndarray:
    """A validated finite (N, 6, 6) stack (a single (6, 6) becomes N = 1)."""
    shape = np.shape(Jinv) if _has_shape(Jinv) else ()
    A = as_array(Jinv, name, (None, 6, 6) if len(shape) == 3 else (6, 6))
    return A if A.ndim == 3 else A[None]


def _jinv(geometry: Geometry, pose: Any) -> np.ndarray:
    return inverse_jacobian(geometry, pose)[None]


# -- stiffness -------------------------------------------------------------------------


def stiffness_of(Jinv: Any, k: float) -> np.ndarray:
    """K = k·Jinvᵀ·Jinv, (N, 6, 6) [N/m, N/rad, N·m/rad] for dampers of
    stiffness ``k`` [N/m] (§4.2)."""
    A = _stack(Jinv)
    return as_positive(k, "k", "N/m") * np.einsum("nij,nik->njk", A, A)


def stiffness(geometry: Geometry, pose: Any, k: float | None = None) -> np.ndarray:
    """Cartesian stiffness at C, (6, 6), ordered (x, y, z, rx, ry, rz), world
    axes [N/m, N/rad, N·m/rad]: the wrench at C for a small twist, with the
    legs' dampers of stiffness ``k`` [N/m] (default the geometry's,
    ``geometry.damper_stiffness``: 800 N/cm on the main gauche, §4.2)."""
    return stiffness_of(_jinv(geometry, pose), _k(geometry, k))[0]


def _k(geometry: Geometry, k: float | None) -> float:
    return geometry.damper_stiffness if k is None else k


def compliance_of(Jinv: Any, k: float) -> np.ndarray:
    """C = K⁻¹ = Jinv⁻¹·Jinv⁻ᵀ/k, (N, 6, 6) [m/N, 1/N, rad/(N·m)].

    Near a singular Jinv the compliance along the singular direction grows
    without bound (about 1e26 at Fichter's ψ = 90°, round-off deciding how
    far); it is NaN only where the inversion fails outright."""
    A = _stack(Jinv)
    inv = _inverse(A)
    return np.einsum("nij,nkj->nik", inv, inv) / as_positive(k, "k", "N/m")


def compliance(geometry: Geometry, pose: Any, k: float | None = None) -> np.ndarray:
    """The compliance K⁻¹ at C, (6, 6) [m/N, ...], k [N/m] defaulting to the
    geometry's; the report shows it with k = 1 (§4.2: its "K = JJᵀ/k")."""
    return compliance_of(_jinv(geometry, pose), _k(geometry, k))[0]


@dataclasses.dataclass(frozen=True)
class StiffnessModes:
    """Eigen-decomposition of the stiffness (§4.3).

    K mixes units (N/m, N/rad, N·m/rad), so its eigenvalues depend on the
    length that makes rotations comparable with translations: the modes are
    those of K_L = D·K·D with D = diag(1, 1, 1, 1/L, 1/L, 1/L), the stiffness
    against the displacement of a point at distance L. The report works in
    cm (L = 1 cm): its eigenvalues [N/cm] are ``values / 100`` with
    ``length = 0.01``, the default.

    Attributes:
        values: (6,) eigenvalues of K_L, ascending [N/m].
        twists: (6, 6) column j the eigen-twist (v, ω) of C of ``values[j]``
            in world axes [m, rad], scaled so that |(v, L·ω)| = 1. For equal
            eigenvalues (within 1e-9 of the largest; 35.05 ×2 and 135166 ×2
            at the nominal pose) the columns are the canonical basis of
            their eigenspace, and a simple eigenvalue's vector has the
            canonical sign (:func:`.subspace.eigh`, axes in the order ω_x,
            ω_y, ω_z, v_x, v_y, v_z of (v, L·ω)), not LAPACK's choice.
        pitches: (6,) pitch of each eigen-twist, ω·v/|ω|² [m/rad] (∞ for a
            pure translation): a "screwing" mode has a finite non-zero pitch.
        length: L [m].
    """

    values: np.ndarray
    twists: np.ndarray
    pitches: np.ndarray
    length: float

    @property
    def report_values(self) -> np.ndarray:
        """The eigenvalues in the report's N/cm (valid for ``length`` = 1 cm)."""
        return self.values * 1e-2


def stiffness_modes(geometry: Geometry, pose: Any, k: float | None = None,
                    length: float = 0.01) -> StiffnessModes:
    """The eigenvalues and eigen-twists of K at a pose (k [N/m] defaulting to
    the geometry's), rotations weighted by ``length`` [m] (§4.3: at ψ = 50°
    one mode is a soft screwing about z, 450.4 N/cm in the report's units
    with k = 800 N/cm)."""
    return stiffness_modes_of(stiffness(geometry, pose, k), length)


def stiffness_modes_of(K: Any, length: float = 0.01) -> StiffnessModes:
    """:func:`stiffness_modes` of a given (6, 6) stiffness [SI]."""
    Km = as_array(K, "K", (6, 6))
    asym = float(np.abs(Km - Km.T).max())
    if asym > 1e-9 * float(np.abs(Km).max()):
        raise ConfigurationError(
            f"K must be symmetric: max |K - Kᵀ| = {asym:.3g}, above 1e-9 of max |K|", key="K")
    L = as_positive(length, "length", "m")
    d = np.array([1.0, 1.0, 1.0, 1.0 / L, 1.0 / L, 1.0 / L])
    w, U = subspace.eigh(d[:, None] * Km * d[None, :], order=subspace.TWIST_ORDER)
    V = d[:, None] * U  # back to (v, ω)
    omega = V[3:]
    wsq = np.einsum("ij,ij->j", omega, omega)
    with np.errstate(divide="ignore", invalid="ignore"):
        pitch = np.where(wsq * L * L > 1e-12,
                         np.einsum("ij,ij->j", omega, V[:3]) / wsq, np.inf)
    for a in (w, V, pitch):
        a.setflags(write=False)
    return StiffnessModes(w, V, pitch, L)


def stiffness_to_report(K: Any) -> np.ndarray:
    """A stiffness [N/m, N/rad, N·m/rad] in the report's units [N/cm, N/rad
    (= N·cm/cm), N·cm/rad]: the translational block times 1e-2, the
    rotational block times 1e2."""
    Km = _stack(K, "K")
    d = np.array([0.1, 0.1, 0.1, 10.0, 10.0, 10.0])
    out = d[:, None] * Km * d[None, :]
    return out[0] if np.ndim(K) == 2 else out


def compliance_to_report(C: Any) -> np.ndarray:
    """A compliance [m/N, 1/N, rad/(N·m)] in the report's units [cm/N, 1/N,
    rad/(N·cm)]. The report's matrix (§4.2) is for k = 1 N/cm, that is
    ``compliance_to_report(compliance(g, pose, k=100.0))``."""
    Cm = _stack(C, "C")
    d = np.array([10.0, 10.0, 10.0, 0.1, 0.1, 0.1])
    out = d[:, None] * Cm * d[None, :]
    return out[0] if np.ndim(C) == 2 else out


# -- speeds, loads, errors -------------------------------------------------------------


def max_cartesian_velocity_of(Jinv: Any, leg_speed: float) -> np.ndarray:
    """(N, 6): along each axis alone, the largest velocity before a leg
    reaches ``leg_speed`` [m/s]: ρ̇_max / max_i |Jinv_ij| [m/s, rad/s] (§4.4)."""
    A = _stack(Jinv)
    with np.errstate(divide="ignore"):
        return as_positive(leg_speed, "leg_speed", "m/s") / np.abs(A).max(axis=1)


def max_cartesian_velocity(geometry: Geometry, pose: Any,
                           leg_speed: float | None = None) -> np.ndarray:
    """(6,) the largest velocity of C along each axis alone (v_x, v_y, v_z
    [m/s], ω_x, ω_y, ω_z [rad/s]) with every leg within ``leg_speed`` [m/s]
    (default the jacks' ``geometry.legs.max_speed``, §4.4: 2 cm/s)."""
    vmax = geometry.legs.max_speed if leg_speed is None else leg_speed
    return max_cartesian_velocity_of(_jinv(geometry, pose), vmax)[0]


def max_load_of(Jinv: Any, leg_force: float) -> np.ndarray:
    """(N, 6): along each axis alone, the largest wrench at C before a leg
    force reaches ``leg_force`` [N]: f_max / max_i |(Jinv⁻ᵀ)_ij| [N, N·m]
    (§2.4.4). Near a singular Jinv the load along the singular direction
    falls to zero (the platform cannot resist it: 3e-13 N for F_z at
    Fichter's ψ = 90°); NaN only where the inversion fails outright."""
    A = _stack(Jinv)
    legs_per_unit = np.abs(_inverse(A).transpose(0, 2, 1)).max(axis=1)
    return as_positive(leg_force, "leg_force", "N") / legs_per_unit


def max_load(geometry: Geometry, pose: Any, leg_force: float | None = None
             ) -> np.ndarray:
    """(6,) the largest pure force at C along x, y, z [N] and moment about
    x, y, z [N·m], each alone, before a leg force reaches ``leg_force`` [N]
    (default the force sensors' range ``geometry.legs.sensor_range``,
    §2.4.4: the 30 daN sensors)."""
    fmax = geometry.legs.sensor_range if leg_force is None else leg_force
    return max_load_of(_jinv(geometry, pose), fmax)[0]


def force_error_of(Jinv: Any, count: float) -> np.ndarray:
    """(N, 6): the largest error of each wrench component [N, N·m] when every
    leg force may be off by ``count`` [N]: count·Σ_i |Jinv_ij| (§2.4.3)."""
    A = _stack(Jinv)
    return as_positive(count, "count", "N") * np.abs(A).sum(axis=1)


def force_error(geometry: Geometry, pose: Any, count: float | None = None) -> np.ndarray:
    """(6,) the worst error of F_x, F_y, F_z [N] and M_x, M_y, M_z [N·m] when
    each leg force reading is off by ``count`` [N] (default one ADC count,
    ``geometry.legs.force_count``; the report's §2.4.3 rounds it to
    :data:`REPORT_FORCE_COUNT` = 0.15 N)."""
    c = geometry.legs.force_count if count is None else count
    return force_error_of(_jinv(geometry, pose), c)[0]


# -- distance to singularity -----------------------------------------------------------


def manipulability_of(Jinv: Any) -> np.ndarray:
    """(N,) |det Jinv| [m³] (§5.3)."""
    return np.abs(np.linalg.det(_stack(Jinv)))


def manipulability(geometry: Geometry, pose: Any) -> float:
    """|det Jinv| at a pose [m³], zero on a singularity (§5.3)."""
    return float(manipulability_of(_jinv(geometry, pose))[0])


def condition_number_of(Jinv: Any, length: float | None = None) -> np.ndarray:
    """(N,) the 2-norm condition number of Jinv, its moment columns divided by
    ``length`` [m] when given (they are in m while the force columns are
    dimensionless; the platform radius makes both comparable); ∞ when
    singular."""
    A = _stack(Jinv)
    if length is not None:
        A = A.copy()
        A[:, :, 3:] /= as_positive(length, "length", "m")
    s = np.linalg.svd(A, compute_uv=False)
    with np.errstate(divide="ignore"):
        return s[:, 0] / s[:, -1]


def characteristic_length(geometry: Geometry) -> float:
    """The platform radius [m]: the mean distance from C to the platform
    joints B_i (the base radius for a point platform), the length that makes
    the moment columns of Jinv [m] comparable with its direction columns."""
    r = float(np.linalg.norm(geometry.platform_points, axis=1).mean())
    if r <= 0.0:
        return float(np.linalg.norm(geometry.base_points, axis=1).mean())
    return r


def condition_number(geometry: Geometry, pose: Any, length: float | None = None) -> float:
    """The 2-norm condition number of Jinv at a pose, its moment columns
    divided by ``length`` [m], by default the platform radius
    (:func:`characteristic_length`), as the atlases and
    :func:`~gauche_pin.analysis.singularity.singularity_indices` do."""
    L = characteristic_length(geometry) if length is None else length
    return float(condition_number_of(_jinv(geometry, pose), L)[0])


def _inverse(A: np.ndarray) -> np.ndarray:
    """Inverses of an (N, 6, 6) stack; NaN for the singular ones."""
    try:
        with np.errstate(all="ignore"):
            return np.linalg.inv(A)
    except np.linalg.LinAlgError:
        out = np.full_like(A, np.nan)
        for i, a in enumerate(A):
            try:
                out[i] = np.linalg.inv(a)
            except np.linalg.LinAlgError:
                continue
        return out
