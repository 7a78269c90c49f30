"""Forward kinematics: the pose from the leg lengths (RR-1003 §3.2).

The seven methods compared in §3.2.3 are all available, by name or by the
report's number:

===  ========================  ==============================================
 #   name                      iteration
===  ========================  ==============================================
 1   ``kinematic``             kinematic Jacobian; the state is kept as
                               Euler angles, recomputed every iteration
 2   ``least_squares``         minimise H = Σ(ρ_est − ρ)² (§3.2.2),
                               Levenberg-Marquardt
 3   ``euler``                 Euler-angle Jacobian on (x, y, z, ψ, θ, φ)
 4   ``kinematic_matrix``      kinematic Jacobian; the rotation matrix is
                               updated directly, no Euler angles
 5   ``euler_xy``              method 3, then x0, y0 re-estimated from the
                               lengths and the orientation
 6   ``kinematic_xy``          method 1 with the x0, y0 estimate
 7   ``kinematic_matrix_xy``   method 4 with the x0, y0 estimate
===  ========================  ==============================================

The iterative methods (§3.2.1) correct the estimate by ΔX = J·(ρ − ρ_est).
With ``jacobian="full"`` J is recomputed at every iterate (Newton's method);
with ``jacobian="constant"`` it is evaluated once at a reference pose, as
in the report: (0, 0, 40 cm, 0, 0, 0) for the kinematic Jacobian and
(0, 0, 40 cm, 0, 12°, 0) for the Euler one, i.e. the geometry's nominal pose,
tilted by θ = 12° for the Euler Jacobian (singular at θ = 0).

The kinematic-Jacobian correction is a twist: the angular part ω rotates
the current matrix, R ← exp(ω)·R (§3.2.1).

The "x0, y0 estimate" of methods 5-7 (§3.2.1, from the report's part 1): for
a given orientation R, the squared lengths ρ_i² = |p + R·b_i − a_i|² differ
from one leg to another by terms *linear* in p, so x0 and y0 follow from the
lengths, the orientation and z0 by a linear least-squares solve. The
iteration then only has to find the angles (and z0).

``method="auto"`` runs the report's fall-back strategy (§3.2.5) over the
levels of ``strategy``: by default Newton with the kinematic Jacobian, then
least squares; :data:`REPORT_STRATEGY` adds the report's first level, the
constant Euler Jacobian near a known nominal pose.

Every solve stops when max_i |ρ_est,i − ρ_i| ≤ ``tol`` (the report used
0.01 cm; the default here is 1e-11 m). A pose is only ever returned when its
leg lengths match; otherwise :class:`~gauche_pin.errors.ForwardKinematicsError`
is raised, carrying the last iterate.

The lengths also fit other assembly modes (§3.2), the mirror pose below the
base among them. By default (``assembly="working"``) forward kinematics
stays in the working assembly mode (:mod:`~gauche_pin.kinematics.assembly`:
legs up, platform upright, universal joints within ±90°): it refuses a guess
outside it (:class:`~gauche_pin.errors.AssemblyModeError`, before any
iteration) and never returns a pose outside it (a level that converges there
fails with the reason ``"assembly_mode"``, and the next level is tried).
With ``assembly="any"`` it returns whichever mode it converges to, and
:attr:`FKResult.assembly` names it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin
import scipy.optimize
from scipy.linalg import lapack

from .._checks import as_array, split_pose
from ..errors import (
    AssemblyModeError,
    ConfigurationError,
    ForwardKinematicsError,
    GauchePinError,
    InfeasibleLegLengthsError,
    StrokeLimitFKError,
)
from ..geometry import Geometry
from ..poses import euler_rate_matrix, euler_to_rotation, euler_unchecked
from ._kernels import jinv_from, leg_vectors, split_pose_fast
from .assembly import WORKING, mode_of, working_fast

__all__ = [
    "AUTO_STRATEGY",
    "DEFAULT_TOLERANCE",
    "EULER_REFERENCE_TILT",
    "METHODS",
    "REPORT_STRATEGY",
    "FKAttempt",
    "FKResult",
    "StrokeLimitFKError",
    "forward_kinematics",
]

DEFAULT_TOLERANCE = 1e-11
"""Default stopping threshold on max_i |ρ_est,i − ρ_i| [m]."""

MAX_TOLERANCE = 1e-3
"""Largest accepted threshold [m] (ten times the report's 0.01 cm)."""

EULER_REFERENCE_TILT = np.radians(12.0)
"""θ of the report's constant Euler Jacobian (§3.2.3) [rad]."""

METHODS: dict[str, int] = {
    "kinematic": 1,
    "least_squares": 2,
    "euler": 3,
    "kinematic_matrix": 4,
    "euler_xy": 5,
    "kinematic_xy": 6,
    "kinematic_matrix_xy": 7,
}
"""Method names and their numbers in RR-1003 §3.2.3."""

_BY_NUMBER = {v: k for k, v in METHODS.items()}

AUTO_STRATEGY: tuple[tuple[str, str], ...] = (
    ("kinematic_matrix", "full"),
    ("least_squares", "full"),
)
"""Levels of ``method="auto"``: (method, jacobian) pairs tried in turn."""

REPORT_STRATEGY: tuple[tuple[str, str], ...] = (
    ("euler", "constant"),
    ("kinematic", "constant"),
    ("least_squares", "full"),
)
"""The report's three-level strategy for tasks near a known nominal pose (§3.2.5)."""

_MAX_ITERATIONS = {"full": 50, "constant": 200}
_DIVERGENCE_FACTOR = 1e3
_STALL_ITERATIONS = 25


@dataclasses.dataclass(frozen=True)
class FKAttempt:
    """One level tried by the fall-back strategy.

    Attributes:
        method: method name.
        jacobian: ``"full"`` or ``"constant"``.
        converged: whether this level converged.
        iterations: corrections applied (Jacobian evaluations for least squares).
        residual: max_i |ρ_est,i − ρ_i| at its last iterate [m].
        reason: ``"converged"``, ``"diverged"``, ``"max_iterations"``,
            ``"singular"``, ``"local_minimum"`` (least squares stopped at a
            non-zero minimum of H) or ``"assembly_mode"`` (the solve converged
            to a pose outside the working assembly mode, the mirror pose below
            the base for example; see :mod:`~gauche_pin.kinematics.assembly`).
    """

    method: str
    jacobian: str
    converged: bool
    iterations: int
    residual: float
    reason: str


@dataclasses.dataclass(frozen=True)
class FKResult:
    """Result of :func:`forward_kinematics`.

    Attributes:
        pose: pose of the platform centre C (the last iterate when not
            converged).
        converged: True when max_i |ρ_est,i − ρ_i| ≤ tol at ``pose``.
        iterations: corrections applied by the method that produced ``pose``
            (Jacobian evaluations for least squares).
        residual: max_i |ρ_est,i − ρ_i| at ``pose`` [m].
        method: name of the method that produced ``pose``.
        jacobian: ``"full"`` or ``"constant"``.
        reason: why the iteration stopped (see :class:`FKAttempt`).
        attempts: every level tried, in order (one entry unless ``"auto"``).
        assembly: the assembly mode of ``pose``
            (:data:`~gauche_pin.kinematics.assembly.ASSEMBLY_MODES`):
            ``"working"``, always, for a converged result of
            ``assembly="working"`` (the default); with ``assembly="any"`` it
            may be ``"below_base"`` (the mirror pose), ``"upside_down"`` or
            ``"joint_limit"``.
    """

    pose: pin.SE3
    converged: bool
    iterations: int
    residual: float
    method: str
    jacobian: str = "full"
    reason: str = "converged"
    attempts: tuple[FKAttempt, ...] = ()
    assembly: str = WORKING

    @property
    def total_iterations(self) -> int:
        """Iterations summed over every level tried."""
        return sum(a.iterations for a in self.attempts) if self.attempts else self.iterations


# -- the iterations ---------------------------------------------------------------


@dataclasses.dataclass
class _Run:
    """Mutable outcome of one level (internal)."""

    p: np.ndarray
    R: np.ndarray
    iterations: int
    residual: float
    reason: str
    T: pin.SE3 | None = None
    working: bool | None = None  # the pose in the working mode, when known
    start_working: bool | None = None  # the same of the starting pose

    def pose(self) -> pin.SE3:
        return self.T if self.T is not None else pin.SE3(self.R, self.p)

    def mode(self, geometry: Geometry) -> str:
        """The assembly mode of the pose reached."""
        if self.working:
            return WORKING
        return mode_of(geometry, leg_vectors(geometry._At, geometry._Bt, self.p, self.R)[1],
                       float(self.R[2, 2])).name


class _Watch:
    """Divergence detector for the iterative methods (internal).

    An iteration has diverged when its residual is not finite, has grown by
    :data:`_DIVERGENCE_FACTOR` over the first one, or has not improved on its
    best value for :data:`_STALL_ITERATIONS` iterations (the chaotic wandering
    of a constant Jacobian outside its basin, the report's "–" entries), or
    when C has left the region of the platform.
    """

    def __init__(self, scale: float) -> None:
        self.scale = scale
        self.first = float("nan")
        self.best = float("inf")
        self.since_best = 0

    def diverged(self, res: float, p: np.ndarray) -> bool:
        if self.first != self.first:
            self.first = res
        if res < self.best:
            self.best = res
            self.since_best = 0
        else:
            self.since_best += 1
        if not res < _DIVERGENCE_FACTOR * self.first + self.scale:  # also catches NaN
            return True
        if self.since_best > _STALL_ITERATIONS:
            return True
        return not max(abs(float(p[0])), abs(float(p[1])), abs(float(p[2]))) < 10.0 * self.scale


def _xy_estimate(At: np.ndarray, Bt: np.ndarray, rho: np.ndarray, R: np.ndarray,
                 z: float) -> np.ndarray:
    """x0, y0 from the lengths, the orientation and z0 (methods 5-7)."""
    c = R @ Bt - At  # c_i = R·b_i − a_i, (3, 6)
    c_mean = c.mean(axis=1, keepdims=True)
    dc = c - c_mean
    c2 = np.einsum("ij,ij->j", c, c)
    r2 = rho * rho
    rhs = (r2 - r2.mean()) - (c2 - c2.mean()) - 2.0 * z * dc[2]
    M = 2.0 * dc[:2].T  # (6, 2)
    return np.linalg.lstsq(M, rhs, rcond=None)[0]


def _iterate_kinematic(geometry: Geometry, rho: np.ndarray, p: np.ndarray, R: np.ndarray,
                       *, constant_J: np.ndarray | None, euler_state: bool, xy: bool,
                       tol: float, max_iterations: int) -> _Run:
    """Methods 1, 4, 6, 7: corrections with the kinematic Jacobian.

    This is the hot path of the control cycle (method 4, full Jacobian): a
    handful of numpy calls per iteration, LAPACK ``gesv`` for the step.
    """
    At, Bt = geometry._At, geometry._Bt
    watch = _Watch(geometry._fk_scale)
    p = p.copy()
    euler = euler_unchecked(R[None], None)[0] if euler_state else None
    res = float("inf")
    for k in range(max_iterations + 1):
        CB, d, rho_e = leg_vectors(At, Bt, p, R)
        err = rho - rho_e
        res = float(np.abs(err).max())
        if res <= tol:
            return _Run(p, R, k, res, "converged")
        if watch.diverged(res, p):
            return _Run(p, R, k, res, "diverged")
        if k == max_iterations:
            break
        if constant_J is None:
            # Jinv is Fortran-ordered (a transposed C array): gesv takes it as is.
            _, _, step, info = lapack.dgesv(jinv_from(CB, d, rho_e), err)
            if info != 0:
                return _Run(p, R, k, res, "singular")
        else:
            step = constant_J @ err
        p += step[:3]
        R = pin.exp3(step[3:]) @ R
        if euler is not None:
            # Method 1/6: the state is the Euler triplet, read back from R.
            euler = euler_unchecked(R[None], euler[None])[0]
            R = euler_to_rotation(euler[0], euler[1], euler[2])
        if xy:
            p[:2] = _xy_estimate(At, Bt, rho, R, p[2])
    return _Run(p, R, max_iterations, res, "max_iterations")


def _newton_spatial(geometry: Geometry, rho: np.ndarray, T: pin.SE3, *, tol: float,
                    max_iterations: int, jinv_out: np.ndarray | None = None,
                    check_start: bool = False) -> _Run:
    """Method 4 with the full Jacobian: the hot path of the control cycle.

    Newton's method on the squared lengths g_i = ρ_est,i² − ρ_i², whose
    Jacobian is 2·(d_i, A_i × d_i) with d_i = B_i − A_i: the kinematic
    Jacobian reduced at the base origin, scaled by 2ρ_i. Both blocks are
    linear in the pose matrix H, so an iteration is a few matrix products
    (A_i × d_i = A_i × (H·b_i) is one precomputed (18, 12) map). The
    correction is a spatial twist, applied as T ← exp(ξ)·T; no Euler angles.

    The stopping test max_i |g_i| ≤ tol·min_i ρ_i implies
    max_i |ρ_est,i − ρ_i| ≤ tol, since |ρ_est − ρ| = |g|/(ρ_est + ρ).

    On convergence, ``jinv_out`` (6, 6), when given, receives the inverse
    Jacobian at the solution, from the leg vectors already at hand (as
    :func:`~gauche_pin.kinematics._kernels.jinv_at` computes it), and
    ``working`` of the result says whether the solution is in the working
    assembly mode; with ``check_start``, ``start_working`` says the same of
    ``T`` (both from the leg vectors at hand, by the quick test of
    :func:`~gauche_pin.kinematics.assembly.working_fast`).
    """
    Bh, At, AxH = geometry._Bh, geometry._At, geometry._AxH
    add_reduce, max_reduce, absolute, matmul = np.add.reduce, np.maximum.reduce, np.abs, np.matmul
    dgesv, exp6, motion = lapack.dgesv, pin.exp6, pin.Motion
    t2 = rho * rho
    lengths = rho.tolist()
    rho_min, rho_max = min(lengths), max(lengths)
    gtol = tol * rho_min
    start_working = None
    limit = float("inf")
    best = float("inf")
    since_best = 0
    res = float("inf")
    Jt = np.empty((6, 6))
    d = Jt[:3]  # the leg vectors are the first block of the Jacobian
    moments = Jt[3:].reshape(18)
    sq = np.empty((3, 6))
    for k in range(max_iterations + 1):
        H34 = T.homogeneous[:3]
        matmul(H34, Bh, out=d)
        d -= At
        g = add_reduce(np.multiply(d, d, out=sq))
        g -= t2
        res = float(max_reduce(absolute(g)))
        if res <= gtol:
            # Converged: every g_i + ρ_i² = ρ_est,i² is positive, no NaN guard needed.
            rho_est = np.sqrt(g + t2)
            true_res = float(max_reduce(absolute(rho_est - rho)))
            # Each ρ_est,i ≤ ρ_i + tol: the bound of the quick mode test.
            working = working_fast(geometry, d, float(H34[2, 2]), rho_max + tol)
            if k == 0 and check_start:
                start_working = working
            if jinv_out is not None:
                # Rows (n_i, (A_i − C) × n_i): A_i × d_i is linear in H, minus p × d_i.
                matmul(AxH, H34.ravel(), out=moments)
                Jt[3:] -= pin.skew(H34[:, 3]) @ d
                np.divide(Jt, rho_est, out=jinv_out.T)
            return _Run(T.translation, T.rotation, k, true_res, "converged", T, working,
                        start_working)
        if k == 0:
            limit = _DIVERGENCE_FACTOR * res + geometry._fk_scale * rho_min
            if check_start:  # ρ_est,i² = g_i + ρ_i² ≤ res + ρ_max²
                start_working = working_fast(geometry, d, float(H34[2, 2]),
                                             math.sqrt(res + rho_max * rho_max))
        if res < best:
            best, since_best = res, 0
        else:
            since_best += 1
        if not res < limit or since_best > _STALL_ITERATIONS:  # NaN fails "<" too
            return _Run(T.translation, T.rotation, k, _true_residual(g, t2, rho), "diverged", T,
                        start_working=start_working)
        if k == max_iterations:
            break
        matmul(AxH, H34.ravel(), out=moments)
        _, _, step, info = dgesv(Jt.T, g)  # Jt.T is Fortran-ordered: no copy
        if info != 0:
            return _Run(T.translation, T.rotation, k, _true_residual(g, t2, rho), "singular", T,
                        start_working=start_working)
        step *= -0.5
        T = exp6(motion(step)) * T
    return _Run(T.translation, T.rotation, max_iterations, _true_residual(g, t2, rho),
                "max_iterations", T, start_working=start_working)


def warm_pose(geometry: Geometry, rho: np.ndarray, guess: pin.SE3, tol: float,
              jinv_out: np.ndarray | None = None) -> pin.SE3 | None:
    """The control cycle's forward kinematics (internal): Newton from a
    close guess, no validation and no fall-back.

    ``rho`` must be a finite float64 (6,) array within the stroke and
    ``guess`` a valid SE3. Returns the pose, or None when this fast path does
    not converge in the working assembly mode (then call
    :func:`forward_kinematics`, which tries its whole strategy and explains
    a failure). On success ``jinv_out`` (6, 6), if given, holds the inverse
    Jacobian at the pose.
    """
    run = _newton_spatial(geometry, rho, guess, tol=tol, max_iterations=_MAX_ITERATIONS["full"],
                          jinv_out=jinv_out)
    if run.reason != "converged" or run.T is None or not run.working:
        return None
    return run.T


def _true_residual(g: np.ndarray, t2: np.ndarray, rho: np.ndarray) -> float:
    """max_i |ρ_est,i − ρ_i| from the squared-length residual g = ρ_est² − ρ²."""
    with np.errstate(invalid="ignore"):
        return float(np.nanmax(np.abs(np.sqrt(np.maximum(g + t2, 0.0)) - rho)))


def _iterate_euler(geometry: Geometry, rho: np.ndarray, coords: np.ndarray,
                   *, constant_J: np.ndarray | None, xy: bool, tol: float,
                   max_iterations: int) -> _Run:
    """Methods 3 and 5: corrections of (x, y, z, ψ, θ, φ) with the Euler Jacobian."""
    At, Bt = geometry._At, geometry._Bt
    scale = geometry._fk_scale
    X = coords.copy()
    R = euler_to_rotation(X[3], X[4], X[5])
    watch = _Watch(scale)
    for k in range(max_iterations + 1):
        CB, d, rho_e = leg_vectors(At, Bt, X[:3], R)
        err = rho - rho_e
        res = float(np.abs(err).max())
        if res <= tol:
            return _Run(X[:3].copy(), R, k, res, "converged")
        if watch.diverged(res, X[:3]):
            return _Run(X[:3].copy(), R, k, res, "diverged")
        if k == max_iterations:
            break
        if constant_J is None:
            Jinv = jinv_from(CB, d, rho_e)
            Je = np.hstack([Jinv[:, :3], Jinv[:, 3:] @ euler_rate_matrix(X[3], X[4])])
            # Pseudo-inverse: Je loses rank at sin θ = 0, where ψ and φ turn
            # about the same axis; the minimum-norm step splits the correction.
            step = np.linalg.lstsq(Je, err, rcond=1e-9)[0]
        else:
            step = constant_J @ err
        X += step
        R = euler_to_rotation(X[3], X[4], X[5])
        if xy:
            X[:2] = _xy_estimate(At, Bt, rho, R, X[2])
    return _Run(X[:3].copy(), R, max_iterations, res, "max_iterations")


def _least_squares(geometry: Geometry, rho: np.ndarray, p0: np.ndarray, R0: np.ndarray,
                   *, tol: float, max_iterations: int) -> _Run:
    """Method 2: minimise H = Σ(ρ_est − ρ)² (§3.2.2) with Levenberg-Marquardt.

    The unknowns are a translation of C and a rotation vector w applied to
    the guess, R = exp(w)·R0; this is free of the Euler-angle singularity.
    """
    At, Bt = geometry._At, geometry._Bt

    def pose_of(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return p0 + x[:3], pin.exp3(x[3:]) @ R0

    def fun(x: np.ndarray) -> np.ndarray:
        p, R = pose_of(x)
        return leg_vectors(At, Bt, p, R)[2] - rho

    def jac(x: np.ndarray) -> np.ndarray:
        p, R = pose_of(x)
        Jinv = jinv_from(*leg_vectors(At, Bt, p, R))
        # dω = Jl(w)·dw with the left Jacobian Jl(w) = Jr(w)ᵀ of SO(3).
        return np.hstack([Jinv[:, :3], Jinv[:, 3:] @ pin.Jexp3(x[3:]).T])

    sol = scipy.optimize.least_squares(
        fun, np.zeros(6), jac=jac, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15,
        max_nfev=max_iterations * 10,
    )
    p, R = pose_of(sol.x)
    res = float(np.abs(leg_vectors(At, Bt, p, R)[2] - rho).max())
    iterations = int(sol.njev) if sol.njev is not None else int(sol.nfev)
    if res <= tol:
        reason = "converged"
    elif sol.status > 0:
        reason = "local_minimum"  # a stationary point of H with H > 0
    else:
        reason = "max_iterations"
    return _Run(p, R, iterations, res, reason)


# -- public entry point -------------------------------------------------------------


def _method_name(method: str | int) -> str:
    if isinstance(method, bool) or not isinstance(method, str | int):
        raise _bad_method(method)
    if isinstance(method, int):
        if method not in _BY_NUMBER:
            raise _bad_method(method)
        return _BY_NUMBER[method]
    if method not in METHODS:
        raise _bad_method(method)
    return method


def _bad_method(method: object) -> GauchePinError:
    return ConfigurationError(
        f"unknown forward kinematics method {method!r}; use 'auto', one of "
        f"{', '.join(METHODS)}, or a report number 1-7"
    )


_Start = tuple[np.ndarray, np.ndarray, "np.ndarray | None", "pin.SE3 | None"]


def _start(geometry: Geometry, guess: Any) -> _Start:
    """(p, R, coordinates or None, SE3 or None) of the initial estimate."""
    if guess is None:
        H = geometry._nominal_pose
        return H[:3, 3], H[:3, :3], None, None
    if isinstance(guess, pin.SE3):
        p, R = split_pose_fast(guess)
        return p, R, None, guess  # never mutated: every update makes a new SE3
    if np.shape(guess) == (4, 4):
        p, R = split_pose(guess, "guess")
        return p, R, None, None
    coords = as_array(guess, "guess", (6,))
    return coords[:3], euler_to_rotation(coords[3], coords[4], coords[5]), coords, None


def _reference_pose(geometry: Geometry, reference: Any, euler: bool) -> np.ndarray:
    """Coordinates (x, y, z, ψ, θ, φ) of the constant Jacobian's reference."""
    if reference is None:
        nominal = geometry.nominal_pose
        coords = np.concatenate([nominal.translation,
                                 euler_unchecked(nominal.rotation[None], None)[0]])
        if euler:
            coords[4] += EULER_REFERENCE_TILT
        return coords
    if isinstance(reference, pin.SE3) or np.shape(reference) == (4, 4):
        p, R = split_pose(reference, "reference")
        return np.concatenate([p, euler_unchecked(R[None], None)[0]])
    return as_array(reference, "reference", (6,))


def _run_level(geometry: Geometry, rho: np.ndarray, start: _Start, method: str,
               jac_kind: str, reference: Any, tol: float, max_iterations: int | None) -> _Run:
    if jac_kind not in _MAX_ITERATIONS:
        raise _bad_jacobian(jac_kind)
    n_max = _MAX_ITERATIONS[jac_kind] if max_iterations is None else int(max_iterations)
    p, R, coords, T = start
    if method == "kinematic_matrix" and jac_kind == "full":
        return _newton_spatial(geometry, rho, T if T is not None else pin.SE3(R, p), tol=tol,
                               max_iterations=n_max)
    if method == "least_squares":
        return _least_squares(geometry, rho, p, R, tol=tol, max_iterations=n_max)
    euler_method = method in ("euler", "euler_xy")
    constant_J = None
    ref = None
    if jac_kind == "constant":
        ref = _reference_pose(geometry, reference, euler_method)
        R_ref = euler_to_rotation(ref[3], ref[4], ref[5])
        Jinv = jinv_from(*leg_vectors(geometry._At, geometry._Bt, ref[:3], R_ref))
        if euler_method:
            Jinv = np.hstack([Jinv[:, :3], Jinv[:, 3:] @ euler_rate_matrix(ref[3], ref[4])])
        try:
            constant_J = np.linalg.inv(Jinv)
        except np.linalg.LinAlgError:
            return _Run(p.copy(), R, 0, float("inf"), "singular")
    if euler_method:
        if coords is None:
            # Read the angles on the branch closest to the constant Jacobian's.
            ref_angles = ref[3:] if ref is not None else np.zeros(3)
            coords = np.concatenate([p, euler_unchecked(R[None], ref_angles[None])[0]])
        return _iterate_euler(geometry, rho, coords, constant_J=constant_J,
                              xy=method == "euler_xy", tol=tol, max_iterations=n_max)
    return _iterate_kinematic(
        geometry, rho, p, R, constant_J=constant_J,
        euler_state=method in ("kinematic", "kinematic_xy"),
        xy=method.endswith("_xy"), tol=tol, max_iterations=n_max,
    )


def _bad_jacobian(kind: object) -> GauchePinError:
    return ConfigurationError(f"jacobian must be 'full' or 'constant', got {kind!r}")


def _lengths(rho: Any) -> tuple[np.ndarray, float, float]:
    """Validated (6,) leg lengths and their min and max, cheaply for the
    common float64 array."""
    if type(rho) is np.ndarray and rho.shape == (6,) and rho.dtype == np.float64:
        values = rho.tolist()
        if math.isfinite(sum(values)):
            return rho, min(values), max(values)
    r = as_array(rho, "rho", (6,))
    return r, float(r.min()), float(r.max())


_AUTO_LEVELS = [(name, kind) for name, kind in AUTO_STRATEGY]


def _levels(strategy: Any) -> list[tuple[str, str]]:
    """Validated (method, jacobian) levels of a user strategy."""
    try:
        items = list(strategy)
    except TypeError as exc:
        raise ConfigurationError(f"strategy must be a sequence, got {strategy!r}",
                                 key="strategy") from exc
    if not items:
        raise ConfigurationError("strategy needs at least one level", key="strategy")
    levels = []
    for item in items:
        if isinstance(item, str | int):
            levels.append((_method_name(item), "full"))
        elif isinstance(item, tuple | list) and len(item) == 2:
            if not isinstance(item[1], str) or item[1] not in _MAX_ITERATIONS:
                raise _bad_jacobian(item[1])
            levels.append((_method_name(item[0]), str(item[1])))
        else:
            raise ConfigurationError(f"a strategy level is a method or a (method, jacobian) "
                                     f"pair, got {item!r}", key="strategy")
    return levels


def forward_kinematics(
    geometry: Geometry,
    rho: Any,
    guess: Any = None,
    method: str | int = "auto",
    *,
    jacobian: str = "full",
    reference: Any = None,
    strategy: Sequence[str | tuple[str, str]] | None = None,
    tol: float = DEFAULT_TOLERANCE,
    max_iterations: int | None = None,
    assembly: str = WORKING,
) -> FKResult:
    """Pose of the platform from its six leg lengths.

    Args:
        geometry: the platform.
        rho: (6,) leg lengths [m].
        guess: initial estimate: a :class:`pinocchio.SE3`, or coordinates
            (x, y, z, ψ, θ, φ) [m, rad] (the Euler methods then start from
            exactly these angles). Default: the nominal pose.
        method: ``"auto"`` (the fall-back strategy), a name of :data:`METHODS`,
            or the report's number 1-7.
        jacobian: ``"full"`` (recomputed every iteration) or ``"constant"``
            (evaluated once at ``reference``); ignored by least squares.
        reference: pose or coordinates of the constant Jacobian; default the
            nominal pose (tilted by θ = 12° for the Euler methods).
        strategy: levels of ``"auto"``, each a method name (full Jacobian) or a
            (method, jacobian) pair; default :data:`AUTO_STRATEGY`.
        tol: stopping threshold on max_i |ρ_est,i − ρ_i| [m].
        max_iterations: per level; default 50 (full), 200 (constant), and
            10× as many function evaluations for least squares.
        assembly: ``"working"`` (default): only poses in the working
            assembly mode (:mod:`~gauche_pin.kinematics.assembly`), from a
            guess in it; ``"any"``: any mode, named by
            :attr:`FKResult.assembly` (the mirror pose below the base from a
            guess below the base, for example).

    Returns:
        A converged :class:`FKResult`.

    Raises:
        AssemblyModeError: ``assembly="working"`` and the guess is outside
            the working assembly mode (below the base, upside down, or
            beyond a universal joint's limits); nothing is tried.
        StrokeLimitFKError: a length is outside the stroke (nothing is tried).
        InfeasibleLegLengthsError: no level converged and the lengths provably
            have no pose (two legs that cannot close their quadrilateral).
        ForwardKinematicsError: no level converged (in the working mode:
            reason ``"assembly_mode"`` when a level converged outside it);
            ``.result`` holds the last iterate and ``.result.attempts`` every
            level tried.
        NonFiniteError, InputShapeError, NotARotationError: bad arguments.
    """
    r, r_min, r_max = _lengths(rho)
    if assembly == WORKING:
        only_working = True
    elif assembly == "any":
        only_working = False
    else:
        raise ConfigurationError(f"assembly must be 'working' or 'any', got {assembly!r}",
                                 key="assembly")
    try:
        tol_ = float(tol)
    except (TypeError, ValueError):
        tol_ = float("nan")
    if not 0.0 < tol_ <= MAX_TOLERANCE:
        raise ConfigurationError(
            f"tol must be in (0, {MAX_TOLERANCE:g}] m, got {tol!r}", key="tol")
    if not isinstance(jacobian, str) or jacobian not in _MAX_ITERATIONS:
        raise _bad_jacobian(jacobian)
    if method == "auto" and jacobian != "full":
        raise ConfigurationError(
            "jacobian applies to a named method; give 'auto' a strategy of "
            "(method, jacobian) pairs instead", key="jacobian")
    if max_iterations is not None and (isinstance(max_iterations, bool)
                                       or not isinstance(max_iterations, int | np.integer)
                                       or max_iterations < 1):
        raise ConfigurationError(f"max_iterations must be an integer ≥ 1, got "
                                 f"{max_iterations!r}", key="max_iterations")
    lo, hi = geometry.stroke
    if r_min < lo or r_max > hi:
        i = int(geometry.out_of_stroke(r)[0])
        raise StrokeLimitFKError(i + 1, float(r[i]), geometry.stroke)
    fast: _Run | None = None
    if method == "auto" and strategy is None and reference is None and max_iterations is None \
            and isinstance(guess, pin.SE3):
        # The control cycle's call: warm-started Newton, no set-up at all.
        split_pose_fast(guess)
        fast = _newton_spatial(geometry, r, guess, tol=tol_,
                               max_iterations=_MAX_ITERATIONS["full"], check_start=only_working)
        if fast.reason == "converged" and fast.T is not None and \
                ((fast.working and fast.start_working) or not only_working):
            attempt = FKAttempt("kinematic_matrix", "full", True, fast.iterations,
                                fast.residual, "converged")
            return FKResult(fast.T, True, fast.iterations, fast.residual, "kinematic_matrix",
                            "full", "converged", (attempt,), fast.mode(geometry))
    if method == "auto":
        levels = _AUTO_LEVELS if strategy is None else _levels(strategy)
    elif strategy is not None:
        raise ConfigurationError("strategy applies to method='auto' only", key="strategy")
    else:
        levels = [(_method_name(method), jacobian)]
    start = _start(geometry, guess)
    if only_working and not (fast is not None and fast.start_working):
        p0, R0 = start[0], start[1]
        mode = mode_of(geometry, leg_vectors(geometry._At, geometry._Bt, p0, R0)[1],
                       float(R0[2, 2]))
        if not mode.working:
            raise AssemblyModeError(
                "forward kinematics: the guess", mode.name, mode.describe(), mode.legs,
                "give a guess in the working mode (the default, the nominal pose, is), or "
                "assembly='any' to accept any assembly mode")
    attempts: list[FKAttempt] = []
    run: _Run | None = None
    for k, (name, kind) in enumerate(levels):
        if k == 0 and fast is not None:
            run = fast  # the first AUTO level already ran on the fast path
        else:
            run = _run_level(geometry, r, start, name, kind, reference, tol_, max_iterations)
        if run.reason == "converged" and run.working is None:
            run.working = run.mode(geometry) == WORKING
        if only_working and run.reason == "converged" and not run.working:
            run.reason = "assembly_mode"  # another assembly mode: not a solution here
        attempts.append(FKAttempt(name, kind, run.reason == "converged", run.iterations,
                                  run.residual, run.reason))
        if run.reason == "converged":
            break
    last = attempts[-1]
    result = FKResult(
        pose=run.pose(),  # type: ignore[union-attr]
        converged=last.converged,
        iterations=last.iterations,
        residual=last.residual,
        method=last.method,
        jacobian=last.jacobian,
        reason=last.reason,
        attempts=tuple(attempts),
        assembly=run.mode(geometry),  # type: ignore[union-attr]
    )
    if result.converged:
        return result
    summary = "; ".join(
        f"{a.method}/{a.jacobian}: {a.reason} after {a.iterations} iterations, "
        f"residual {a.residual:.3g} m" for a in attempts
    )
    message = f"forward kinematics failed (tolerance {tol_:.3g} m): {summary}"
    proof = _infeasibility(geometry, r)
    if proof is not None:
        raise InfeasibleLegLengthsError(f"{message}; no pose exists: {proof}", result,
                                        "infeasible")
    raise ForwardKinematicsError(message, result, last.reason)


def _infeasibility(geometry: Geometry, rho: np.ndarray) -> str | None:
    """A proof that no pose has the lengths ``rho``, or None.

    For legs i and j, the quadrilateral A_i B_i B_j A_j has sides ρ_i,
    |B_i B_j|, ρ_j and |A_i A_j| (fixed by the geometry), so each side is at
    most the sum of the three others.
    """
    A, B = geometry.base_points, geometry.platform_points
    a = np.linalg.norm(A[:, None] - A[None], axis=2)
    b = np.linalg.norm(B[:, None] - B[None], axis=2)
    ri, rj = rho[:, None], rho[None, :]
    slack = np.minimum.reduce([a + b + rj - ri, ri + rj + b - a, ri + rj + a - b])
    i, j = np.unravel_index(int(np.argmin(slack)), slack.shape)
    if slack[i, j] >= 0.0:
        return None
    return (f"legs {i + 1} and {j + 1} (ρ = {rho[i]:.6g}, {rho[j]:.6g} m) cannot close the "
            f"quadrilateral with |A{i + 1}A{j + 1}| = {a[i, j]:.6g} m and "
            f"|B{i + 1}B{j + 1}| = {b[i, j]:.6g} m")

