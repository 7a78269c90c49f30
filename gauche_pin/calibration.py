"""Force-sensor calibration (RR-1003 §2.4.2): the model, its least-squares
solve, its identifiability, and the tare of §2.10.3.

**The model.** Each strain gauge's count mes_i gives the axial leg force
f_i = a_i·mes_i + b_i [N] (tension positive). At rest, the legs balance the
weight of the moving equipment (mass M, centre of mass G in the platform
frame) and of a known mass m put on the platform (centre of mass P)::

    F = Σ f_i n_i = (m + M)·g
    M_C = Σ CB_i × f_i n_i = R·(m·P + M·G) × g

with n_i the unit vector of leg i (A_i → B_i), C the platform centre, R the
platform's rotation and g = (0, 0, −9.81) m/s² (§2.4.2 writes O for C).
In matrix form, per pose, Jinvᵀ·(a∘mes + b) = w(M, G, P): six equations
(:mod:`gauche_pin.statics`' sign convention). The report counts five
independent ones: under vertical gravity the right side of M_z is 0 for any
mass, so that row holds no mass unknown, but it does constrain the gains
and offsets, and it is kept (the report's 25-equation residual is given
too, :attr:`CalibrationEstimate.report_residual`).

**The unknowns** are the report's 17: a_i, b_i (12), M, G_x, G_y, P_x, P_y.
G_z and P_z are known heights: G_z from the platform's drawing (the plate
carries most of the moving mass, §2.4.2: "la masse principale étant due au
plateau mobile on connaît la position selon la verticale du centre de
gravité"), P_z from the mass's own height on the plate. On level poses they
do not enter at all: g is along the platform's z there, and z × z = 0.

**Identifiability** (:func:`identifiability`) is the design's (the poses
and loads): it is read on the Jacobian of the counts the model predicts at
the estimate, where the equations hold exactly (measured counts leave a
residual, and a symmetry is an exact null vector only where the equations
hold). Two symmetries of the
equations hold whatever the poses are, as long as one mass m is on the
platform throughout:

* *scale*: (a, b, m + M, m·P + M·G) → λ·(a, b, m + M, m·P + M·G) leaves
  every equation true, with M' = λ(m + M) − m. A known mass does not fix
  the gains' scale when it is the only load the poses see;
* *which mass is where*: only m·P + M·G enters the moments, so moving P and
  G along m·δP = −M·δG changes nothing (two directions on level poses).

So the report's procedure (one mass, five level poses) leaves three
combinations unobservable: its Jacobian has rank 14 of 17. The smallest
extension that identifies all 17 is to record the same circle twice, once
without the mass and once with it (:data:`PROCEDURES`, ``"two_loads"``):
the difference of the loads is the known m, which fixes the scale, the
unloaded circle gives G and the loaded one P. Tilted poses alone do not
suffice: they tie the scale to the assumed G_z and P_z only.

**The solve** (:func:`solve`) is :func:`scipy.optimize.least_squares` (trust
region), with an optional robust loss against glitched averages; the moment
rows are divided by a length (``moment_scale``, 0.1 m: the platform's size)
so that both kinds of rows weigh alike. Standard errors are the
Gauss-Newton ones, s²·(JᵀJ)⁺ with s² the weighted residual's variance,
for the identifiable unknowns only (the others are ``inf``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from ._checks import as_array, as_se3
from .errors import ConfigurationError
from .geometry import Geometry
from .hardware.calibration import ForceCalibration
from .kinematics.jacobian import inverse_jacobian
from .statics import leg_forces_from_wrench

__all__ = ["PROCEDURES", "STANDARD_GRAVITY", "UNKNOWNS", "CalibrationEstimate", "Observation",
           "equipment_wrench", "identifiability", "solve", "tare"]

STANDARD_GRAVITY = 9.81
"""[m/s²] g, as the emulator's dynamics use it."""

UNKNOWNS: tuple[str, ...] = (*(f"a{i}" for i in range(1, 7)), *(f"b{i}" for i in range(1, 7)),
                             "M", "Gx", "Gy", "Px", "Py")
"""The report's 17 unknowns, in the order of the solve's vector: the gains
a_i [N/count], the offsets b_i [N], the moving mass M [kg], its centre of
mass G_x, G_y and the known mass's P_x, P_y [m] (platform frame)."""

PROCEDURES = ("report", "two_loads")
"""``"report"``: the report's five level poses with the mass on (§2.4.2);
``"two_loads"``: the same poses without the mass, then with it."""

_G = np.array([0.0, 0.0, -STANDARD_GRAVITY])


def _cross_g(v: np.ndarray) -> np.ndarray:
    """(..., 3) v × g for g = (0, 0, −9.81) m/s² (np.cross's cost, without it)."""
    out = np.zeros_like(v)
    out[..., 0] = _G[2] * v[..., 1]
    out[..., 1] = -_G[2] * v[..., 0]
    return out


@dataclasses.dataclass(frozen=True)
class Observation:
    """One pose's record: where the platform was, what the gauges read.

    Attributes:
        pose: the platform's pose (SE3), from the measured leg lengths.
        counts: (6,) the force counts mes_i, averaged over the pose's readings.
        load: the known mass on the platform there [kg] (0: none).
    """

    pose: pin.SE3
    counts: np.ndarray
    load: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "pose", as_se3(self.pose))
        object.__setattr__(self, "counts", as_array(self.counts, "counts", (6,)).copy())
        load = float(self.load)
        if not (math.isfinite(load) and load >= 0.0):
            raise ConfigurationError(f"a load must be a finite mass >= 0 kg, got {self.load!r}",
                                     key="load")
        object.__setattr__(self, "load", load)


@dataclasses.dataclass(frozen=True)
class CalibrationEstimate:
    """What :func:`solve` found.

    Attributes:
        calibration: the gains and offsets, as a table.
        moving_mass: M [kg].
        com: G (3,) [m], platform frame (G_z the given one).
        payload_com: P (3,) [m] (P_z the given one), or None when no pose
            had the mass on.
        values: every unknown of :data:`UNKNOWNS` by name (those absent
            from the problem, P without a load, are missing).
        standard_errors: by name; ``inf`` for an unidentifiable unknown.
        rank: the rank of the problem's Jacobian (its number of unknowns
            when all are identifiable).
        singular_values: of the column-scaled Jacobian, descending.
        unobservable: the combinations the data do not determine: each a
            dict of unknown → component of a unit null vector (components
            below 0.02 left out), in the scaled unknowns.
        residual: Σ of the squared differences of the two sides of every
            equation (6 per pose), forces in N and moments in N·m.
        report_residual: the same over the report's 5 equations per pose
            (F and M_x, M_y).
        equations: the number of equations (6 per pose).
        converged: the solver's success flag.
        residuals: (K, 6) each pose's equation errors at the estimate,
            left side minus right side, F [N] then M_C [N·m].
    """

    calibration: ForceCalibration
    moving_mass: float
    com: np.ndarray
    payload_com: np.ndarray | None
    values: dict[str, float]
    standard_errors: dict[str, float]
    rank: int
    singular_values: np.ndarray
    unobservable: tuple[dict[str, float], ...]
    residual: float
    report_residual: float
    equations: int
    converged: bool
    residuals: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 6)))

    @property
    def identifiable(self) -> bool:
        """Whether every unknown is determined."""
        return not self.unobservable

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {"gains_N_per_count": self.calibration.gains.tolist(),
                "offsets_N": self.calibration.offsets.tolist(),
                "moving_mass_kg": self.moving_mass, "com_m": self.com.tolist(),
                "payload_com_m": None if self.payload_com is None
                else self.payload_com.tolist(),
                "standard_errors": {k: (v if math.isfinite(v) else None)
                                    for k, v in self.standard_errors.items()},
                "rank": self.rank, "unknowns": len(self.values),
                "singular_values": self.singular_values.tolist(),
                "unobservable": list(self.unobservable), "residual": self.residual,
                "report_residual": self.report_residual, "equations": self.equations,
                "converged": self.converged, "residuals": self.residuals.tolist()}


class _Problem:
    """The equations of a set of observations (see the module docstring)."""

    def __init__(self, geometry: Geometry, observations: Sequence[Observation],
                 g_z: float, p_z: float, moment_scale: float) -> None:
        self.obs = list(observations)
        self.loaded = any(o.load > 0.0 for o in self.obs)
        self.names = UNKNOWNS if self.loaded else UNKNOWNS[:15]
        self.JT = np.array([inverse_jacobian(geometry, o.pose).T for o in self.obs])  # (K,6,6)
        self.R = np.array([o.pose.rotation for o in self.obs])
        self.counts = np.array([o.counts for o in self.obs])
        self.loads = np.array([o.load for o in self.obs])
        self.g_z, self.p_z = float(g_z), float(p_z)
        self.weights = np.array([1.0, 1.0, 1.0] + [1.0 / moment_scale] * 3)

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, np.ndarray,
                                            np.ndarray]:
        a, b, M = x[:6], x[6:12], x[12]
        G = np.array([x[13], x[14], self.g_z])
        P = np.array([x[15], x[16], self.p_z]) if self.loaded else np.zeros(3)
        return a, b, float(M), G, P

    def raw(self, x: np.ndarray) -> np.ndarray:
        """(K, 6) left side minus right side [N, N·m]."""
        a, b, _, _, _ = self.split(x)
        lhs = np.einsum("kij,kj->ki", self.JT, self.counts * a + b)
        return np.asarray(lhs - self._rhs(x))

    def consistent(self, x: np.ndarray, design: _Problem | None = None) -> _Problem:
        """The poses and loads of ``design`` (default these) with the counts
        the model predicts there at ``x``: its Jacobian has the design's
        exact null space (a symmetry of the equations is a null vector only
        where they hold)."""
        a, b, _, _, _ = self.split(x)
        out = object.__new__(_Problem)
        out.__dict__.update((self if design is None else design).__dict__)
        f = np.linalg.solve(out.JT, out._rhs(x)[:, :, None])[:, :, 0]
        out.counts = (f - b) / a
        return out

    def _rhs(self, x: np.ndarray) -> np.ndarray:
        """(K, 6) the right sides w(M, G, P) [N, N·m]."""
        _, _, M, G, P = self.split(x)
        lever = np.einsum("kij,kj->ki", self.R, self.loads[:, None] * P + M * G)
        rhs = np.empty((len(self.obs), 6))
        rhs[:, :3] = (self.loads + M)[:, None] * _G
        rhs[:, 3:] = _cross_g(lever)
        return rhs

    def residuals(self, x: np.ndarray) -> np.ndarray:
        return (self.raw(x) * self.weights).ravel()

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        _, _, M, G, _ = self.split(x)
        K = len(self.obs)
        J = np.zeros((K, 6, len(self.names)))
        J[:, :, :6] = self.JT * self.counts[:, None, :]
        J[:, :, 6:12] = self.JT
        J[:, :3, 12] = -_G
        J[:, 3:, 12] = -_cross_g(self.R @ G)
        for col, axis in ((13, 0), (14, 1)):
            J[:, 3:, col] = -M * _cross_g(self.R[:, :, axis])
        if self.loaded:
            for col, axis in ((15, 0), (16, 1)):
                J[:, 3:, col] = -self.loads[:, None] * _cross_g(self.R[:, :, axis])
        J *= self.weights[None, :, None]
        return J.reshape(K * 6, len(self.names))


def _scales(problem: _Problem, geometry: Geometry) -> np.ndarray:
    """Typical sizes of the unknowns (the scaling of the identifiability
    analysis): a count's newtons, a newton, a kilogram, a centimetre."""
    s = [geometry.legs.force_count] * 6 + [1.0] * 6 + [1.0, 0.01, 0.01]
    return np.array(s + ([0.01, 0.01] if problem.loaded else []))


_RTOL = 1e-8
"""A singular value below this times the largest counts as zero."""


def identifiability(jacobian: np.ndarray, scales: np.ndarray, names: Sequence[str],
                    rtol: float = _RTOL) -> tuple[int, np.ndarray, tuple[dict[str, float], ...]]:
    """The rank of ``jacobian`` (columns scaled by ``scales``), its singular
    values, and its null space: the unknowns' combinations the equations do
    not determine, each a dict of name → component of a unit null vector
    (components of at most 0.02 left out). A singular value below ``rtol``
    times the largest counts as zero."""
    Js = jacobian * scales[None, :]
    _, s, Vt = np.linalg.svd(Js, full_matrices=True)
    rank = int(np.sum(s > rtol * s[0]))
    return rank, s, _named(Vt[rank:], names)


def _named(null: np.ndarray, names: Sequence[str]) -> tuple[dict[str, float], ...]:
    """Unit null vectors (rows) as dicts of name → component (components of
    at most 0.02 left out), each signed so that its largest is positive."""
    out = []
    for v in null:
        v = v * np.sign(v[np.argmax(np.abs(v))])
        out.append({n: round(float(c), 4) for n, c in zip(names, v, strict=True)
                    if abs(c) > 0.02})
    return tuple(out)


MISFIT_LIMIT = 0.05
"""The largest RMS force error of a fit, as a fraction of the known mass's
weight: beyond it the records contradict their loads (the emulated bus
leaves about 0.013 N for a 2 kg mass's 19.6 N)."""

_GAUGE_WEIGHT = 1e3
"""The weight of the rows that hold a rank-deficient estimate's free
combinations at the gauge (against the data's newtons): they act along the
design's null directions only, which the data determine weakly or not at
all."""


def solve(geometry: Geometry, observations: Sequence[Observation], *, g_z: float,
          p_z: float = 0.0, loss: str = "linear", loss_scale: float = 1.0,
          moment_scale: float = 0.1, design: Sequence[Any] | None = None
          ) -> CalibrationEstimate:
    """The least-squares calibration of ``observations`` (§2.4.2).

    Args:
        geometry: the platform.
        observations: the poses' records (at least 3: 18 equations for 17
            unknowns).
        g_z: the moving equipment's known G_z [m], platform frame.
        p_z: the known mass's known P_z [m].
        loss: ``"linear"`` (least squares), or a robust loss of
            :func:`scipy.optimize.least_squares` (``"soft_l1"``,
            ``"huber"``, ``"cauchy"``) against glitched records.
        loss_scale: the robust loss's scale [N] (residuals beyond it weigh less).
        moment_scale: the length [m] the moment rows are divided by.
        design: the poses the procedure commanded, one per observation
            (default the observed ones): the identifiability is that of
            this design. The measured poses differ from the commanded ones
            by what the load does to the dampers (a few 0.1 mrad of tilt on
            the main gauche), which ties the report's scale to G_z in
            theory and to noise in practice; the procedure's identifiability
            is its commanded poses'.

    Where the data leave combinations of the unknowns free (the report's
    procedure: :attr:`CalibrationEstimate.unobservable`), the estimate is
    moved along the design's null directions to the gains nearest the
    ADC's nominal count and G nearest C, and held there while the rest is
    fitted (:data:`_GAUGE_WEIGHT`): it picks the scale and which mass is
    where, and only the combinations the design determines mean anything.

    Raises:
        ConfigurationError: too few poses, a bad loss, or non-finite counts.
        ConvergenceError: the fit gives gains or a mass ≤ 0, or a force
            error beyond :data:`MISFIT_LIMIT` of the known weight (records
            that contradict their loads).
    """
    from scipy.optimize import least_squares

    obs = list(observations)
    if len(obs) < 3:
        raise ConfigurationError(f"a calibration needs at least 3 poses (18 equations for "
                                 f"17 unknowns), got {len(obs)}", key="poses")
    if loss not in ("linear", "soft_l1", "huber", "cauchy", "arctan"):
        raise ConfigurationError(f"unknown loss {loss!r}", key="loss")
    for name, value in (("g_z", g_z), ("p_z", p_z), ("loss_scale", loss_scale),
                        ("moment_scale", moment_scale)):
        if not math.isfinite(value):
            raise ConfigurationError(f"must be finite, got {value!r}", key=name)
    if not (loss_scale > 0.0 and moment_scale > 0.0):
        raise ConfigurationError(f"loss_scale and moment_scale must be > 0, got {loss_scale!r}"
                                 f" and {moment_scale!r}", key="loss_scale")
    problem = _Problem(geometry, obs, g_z, p_z, moment_scale)
    if design is None:
        planned = problem
    else:
        if len(design) != len(obs):
            raise ConfigurationError(f"design has {len(design)} poses for {len(obs)} "
                                     "observations", key="design")
        planned = _Problem(geometry, [dataclasses.replace(o, pose=as_se3(T))
                                      for o, T in zip(obs, design, strict=True)],
                           g_z, p_z, moment_scale)
    x0 = np.zeros(len(problem.names))
    x0[:6] = geometry.legs.force_count
    first = problem.JT[0] @ (problem.counts[0] * x0[:6])
    x0[12] = -first[2] / STANDARD_GRAVITY - problem.loads[0]
    scales = _scales(problem, geometry)

    # The gauge of a rank-deficient problem: gains nominal, G at C (8 rows).
    gauge = np.zeros((8, len(problem.names)))
    gauge[np.arange(6), np.arange(6)] = 1.0 / geometry.legs.force_count
    gauge[6, 13] = gauge[7, 14] = 1.0 / 0.01
    reference = gauge @ x0

    def fitted(start: np.ndarray, held: np.ndarray | None = None) -> np.ndarray:
        """The least-squares fit from ``start``; ``held``: (k, n) scaled
        directions along which the estimate stays at ``start``."""
        rows = np.zeros((0, len(start))) if held is None else _GAUGE_WEIGHT * held / scales

        def residuals(x: np.ndarray) -> np.ndarray:
            return np.concatenate([problem.residuals(x), rows @ (x - start)])

        def jacobian(x: np.ndarray) -> np.ndarray:
            return np.vstack([problem.jacobian(x), rows])

        fit = least_squares(residuals, start, jac=jacobian, loss=loss, f_scale=loss_scale,
                            x_scale=scales, method="lm" if loss == "linear" else "trf",
                            xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
        return np.asarray(fit.x)

    def design_svd(x: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
        Js = problem.consistent(x, planned).jacobian(x) * scales[None, :]
        _, sv, Vt = np.linalg.svd(Js, full_matrices=True)
        return int(np.sum(sv > _RTOL * sv[0])), sv, Vt

    # The start is on the gauge; where the design leaves combinations free,
    # the fit moves along its row space only (the null directions held), and
    # twice more from a start moved back onto the gauge along them.
    x = x0
    converged = True
    for turn in range(3):
        rank, _, Vt = design_svd(x)
        if rank == len(x):
            x = fitted(x)
            break
        N = Vt[rank:].T  # (n, k) scaled null directions
        if turn:
            c = np.linalg.lstsq(gauge @ (scales[:, None] * N), reference - gauge @ x,
                                rcond=None)[0]
            x = x + scales * (N @ c)
        x = fitted(x, held=N.T)
    J = problem.jacobian(x)
    rank, s, design_vt = design_svd(x)  # the design's identifiability at the estimate
    null = _named(design_vt[rank:], problem.names)
    r = problem.residuals(x)
    dof = max(len(r) - rank, 1)
    sigma2 = float(r @ r) / dof
    # Gauss-Newton covariance in the scaled unknowns, on the identifiable subspace.
    _, sv, Vt = np.linalg.svd(J * scales[None, :], full_matrices=True)
    V = Vt[:rank].T
    cov = sigma2 * (V / sv[:rank] ** 2) @ V.T
    nullspace = design_vt[rank:]
    errors = {}
    for j, name in enumerate(problem.names):
        hidden = bool(nullspace.size) and float(np.max(np.abs(nullspace[:, j]))) > 1e-6
        errors[name] = math.inf if hidden else float(math.sqrt(cov[j, j]) * scales[j])
    raw = problem.raw(x)
    a, b, M, G, P = problem.split(x)
    loads = problem.loads[problem.loads > 0.0]
    misfit = float(np.sqrt(np.mean(raw[:, :3] ** 2)))
    limit = MISFIT_LIMIT * float(loads.min()) * STANDARD_GRAVITY if loads.size else math.inf
    if not (np.all(a > 0.0) and M > 0.0) or misfit > limit:
        from .errors import ConvergenceError

        raise ConvergenceError(
            f"the records do not fit the model: the least squares give gains "
            f"{np.round(a, 5).tolist()} N/count, a moving mass of {M:.4g} kg (both must be "
            f"> 0) and an RMS force error of {misfit:.3g} N (at most {limit:.3g} N, "
            f"{100 * MISFIT_LIMIT:g} % of the known weight); was the known mass on the "
            "platform when the records say it was?")
    return CalibrationEstimate(
        calibration=ForceCalibration(a, b), moving_mass=M, com=G,
        payload_com=P if problem.loaded else None,
        values={n: float(v) for n, v in zip(problem.names, x, strict=True)},
        standard_errors=errors, rank=rank, singular_values=s, unobservable=null,
        residual=float(np.sum(raw ** 2)), report_residual=float(np.sum(raw[:, :5] ** 2)),
        equations=raw.size, converged=converged, residuals=raw)


def equipment_wrench(pose: Any, mass: float, com: Any) -> np.ndarray:
    """The wrench (F [N], M [N·m]) at C, world axes, of a weight of ``mass``
    [kg] whose centre of mass is ``com`` (platform frame) [m], at ``pose``."""
    T = as_se3(pose)
    lever = T.rotation @ as_array(com, "com", (3,))
    F = mass * _G
    return np.concatenate([F, np.cross(lever, F)])


def tare(geometry: Geometry, pose: Any, leg_forces: Any, mass: float, com: Any) -> np.ndarray:
    """The leg forces [N] of the payload alone (§2.10.3): ``leg_forces``
    minus those that carry the moving equipment (``mass`` [kg] at ``com``,
    platform frame [m], a calibration's M and G) at ``pose``."""
    f = as_array(leg_forces, "leg_forces", (6,))
    return f - leg_forces_from_wrench(geometry, pose, equipment_wrench(pose, mass, com))
