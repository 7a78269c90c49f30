"""The leg-speed QP: track a platform twist within the robot's limits.

For the leg speeds x = ρ̇ [m/s] over the next control period T::

    minimise  ½‖J·x − t*‖²_W              (J = Jinv⁻¹: x ↦ the platform twist)
    s.t.      |x_i| ≤ v_max                 the jacks' 2 cm/s (§2.3)
              ρ_min ≤ ρ_i + T·x_i ≤ ρ_max    the strokes (ρ_i, f_i and p moved
                                            first by the orders still in
                                            flight, see ``latency``)
              |f_i| + k·T·‖x‖ ≤ F_lim        the leg forces predicted with the
                                            damper stiffness k for any contact
                                            (LegSpeedQP.force_bound), F_lim =
                                            margin·min(30 daN sensor, 150 daN
                                            actuator)
              p_min ≤ p + T·(J·x)_v ≤ p_max  the workspace of C (outside it:
                                            no motion further out)
              ∇log|det Jinv|·(J·x) ≥ 0      optional: no step towards a
                                            singularity once |det Jinv| is
                                            under a fraction of its nominal
                                            value

t* is the desired twist (v_C, ω) in world axes; W weighs the angular part
by a length² (rotations count as the velocity of a point at that lever).
When every limit is slack the solution is exactly x = Jinv·t*; a binding
limit scales and bends the motion as little as the metric W allows.

No slack variable is needed: zero speeds satisfy every row whenever the
measured lengths are within their strokes, which the forward kinematics
checks (a leg at its force limit may stay still, a platform pushed out of
the workspace may only move back in). The QP is thus feasible by
construction, except when orders already in flight will carry a leg past a
stroke end that its force forbids it to retreat from: then the bounds
contradict each other, and the controller stops.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pinocchio as pin

from .._config import Params, param
from ..errors import ConfigurationError
from ..geometry import Geometry
from ..kinematics._kernels import jinv_at
from ..spec import LegSpec
from .qp import QPProblem

_SQRT6 = math.sqrt(6.0)

__all__ = ["ROW_NAMES", "LegSpeedQP", "LimitParams", "leg_speed_qp", "log_manipulability_gradient",
           "manipulability"]

ROW_NAMES: tuple[str, ...] = tuple(
    [f"leg{i + 1}" for i in range(6)] + ["workspace_x", "workspace_y", "workspace_z",
                                         "singularity"])
"""Meaning of the QP's constraint rows."""


@dataclasses.dataclass(frozen=True)
class LimitParams(Params):
    """Limits the leg-speed QP enforces (SI units).

    The hardware's limits are the platform's, ``geometry.legs`` (a
    :class:`~gauche_pin.spec.LegSpec`): a limit left at None here is the
    hardware's, and a limit given must not exceed it. A controller resolves
    them when it is built (:meth:`resolved`). The period and the latency are
    the robot's link's: :meth:`~gauche_pin.control.Controller.for_robot`, a
    task, or ``load_controller(path, robot=...)`` fill them in.

    Attributes:
        period: control period T, the horizon of the predictions [s]: the
            robot's link period (None until a robot or the caller sets it;
            a controller refuses to be built without it).
        max_leg_speed: jack speed limit [m/s]; None: ``legs.max_speed``
            (2 cm/s, §2.3).
        sensor_range: force sensor range [N]; None: ``legs.sensor_range``
            (30 daN, §2.3).
        actuator_limit: jack force limit [N]; None: ``legs.max_force``
            (150 daN, §2.3).
        force_margin: fraction of the force limits the predictions keep.
        workspace: (x_min, x_max, y_min, y_max, z_min, z_max) of the platform
            centre C [m]; default (None) the nominal pose ±8 cm in x, y and
            ±4 cm in z (the report's workspace, §2.4.3).
        latency: time [s] from a reading to the execution of the order
            that answers it (link both ways, queueing); the orders sent in
            that time are still to execute, so the predictions of the
            strokes, the forces and the workspace add their displacement
            (counted whole: conservative).
        singularity_margin: fraction of the nominal pose's manipulability
            |det J⁻¹| below which the QP forbids any step that lowers it
            (a margin from singularity, §4); 0 disables it.
        angular_weight: the length² [m²] that weighs rotations in the metric.
    """

    period: float | None = param(None, unit="s", gt=0.0)
    max_leg_speed: float | None = param(None, unit="m/s", gt=0.0)
    sensor_range: float | None = param(None, unit="N", gt=0.0)
    actuator_limit: float | None = param(None, unit="N", gt=0.0)
    force_margin: float = param(0.95, gt=0.0, le=1.0)
    workspace: tuple[float, float, float, float, float, float] | None = param(None, unit="m")
    latency: float = param(0.0, unit="s", ge=0.0, le=20.0)
    singularity_margin: float = param(0.0, ge=0.0)
    angular_weight: float = param(0.01, unit="m²", gt=0.0)

    def check(self) -> None:
        if self.workspace is not None and not all(
                lo < hi for lo, hi in zip(self.workspace[::2], self.workspace[1::2], strict=True)):
            raise ConfigurationError(f"must be six bounds with min < max, got "
                                     f"{self.workspace!r}", key="workspace")

    def resolved(self, legs: LegSpec) -> LimitParams:
        """These limits with the hardware's in place of None.

        Raises:
            ConfigurationError: a limit beyond the hardware's, naming the key.
        """
        hardware = {"max_leg_speed": (legs.max_speed, "m/s"),
                    "sensor_range": (legs.sensor_range, "N"),
                    "actuator_limit": (legs.max_force, "N")}
        changes: dict[str, Any] = {}
        for key, (limit, unit) in hardware.items():
            value = getattr(self, key)
            if value is None:
                changes[key] = limit
            elif value > limit:
                raise ConfigurationError(f"must not exceed the hardware's {limit:g} {unit} "
                                         f"(geometry.legs), got {value!r}", key=key)
        return dataclasses.replace(self, **changes) if changes else self

    @property
    def speed_limit(self) -> float:
        """The leg speed limit [m/s] of :meth:`resolved` limits."""
        if self.max_leg_speed is None:
            raise ConfigurationError("the speed limit needs the hardware's: call "
                                     "resolved(geometry.legs) first", key="max_leg_speed")
        return self.max_leg_speed

    @property
    def is_resolved(self) -> bool:
        """Whether every hardware limit is set (see :meth:`resolved`)."""
        return None not in (self.max_leg_speed, self.sensor_range, self.actuator_limit)

    @property
    def control_period(self) -> float:
        """The control period T [s] (refused when not set)."""
        if self.period is None:
            raise ConfigurationError(
                "the control period is not set: give the robot's link period [s], or build "
                "the controller for a robot (Controller.for_robot(robot, ...), "
                "load_controller(path, robot=robot))", key="period")
        return self.period

    @property
    def pending_orders(self) -> int:
        """Orders still to execute when a new one is computed: ⌈latency/T⌉."""
        if self.latency <= 0.0:
            return 0
        return math.ceil(self.latency / self.control_period - 1e-9)

    @property
    def force_limit(self) -> float:
        """The predicted leg forces' bound [N] (of :meth:`resolved` limits)."""
        if self.sensor_range is None or self.actuator_limit is None:
            raise ConfigurationError("the force limit needs the hardware's: call "
                                     "resolved(geometry.legs) first", key="sensor_range")
        return self.force_margin * min(self.sensor_range, self.actuator_limit)

    def workspace_bounds(self, geometry: Geometry) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) bounds of C [m]."""
        if self.workspace is None:
            p = geometry.nominal_pose.translation
            half = np.array([0.08, 0.08, 0.04])
            return p - half, p + half
        w = np.asarray(self.workspace, dtype=float)
        return w[::2].copy(), w[1::2].copy()


class LegSpeedQP:
    """Builds the leg-speed QP of the module docstring each cycle.

    The constant parts (the metric, the identity rows, the strokes and the
    force prediction's stiffness) are computed once here; :meth:`build` fills
    in the pose-dependent ones with as few numpy calls as it can, since it
    runs in every control cycle.

    Args:
        geometry: the platform (strokes, damper stiffness).
        limits: the limits.
        bounds: workspace (lower, upper) of C [m]; default
            ``limits.workspace_bounds(geometry)``.
    """

    def __init__(self, geometry: Geometry, limits: LimitParams,
                 bounds: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        self.geometry = geometry
        limits = limits.resolved(geometry.legs)
        self.limits = limits
        self.bounds = limits.workspace_bounds(geometry) if bounds is None else bounds
        a = limits.angular_weight
        self._w = np.array([1.0, 1.0, 1.0, a, a, a])
        T = limits.control_period
        self._T = T
        self._vmax = limits.speed_limit
        lo, hi = geometry.stroke
        self._stroke = (lo, hi)
        self._F = limits.force_limit
        # Fortran order: the solver reads A column by column.
        self._A0 = np.zeros((10, 6), order="F")
        self._A0[:6] = np.eye(6)
        self._ws_lo = np.asarray(self.bounds[0], dtype=float)
        self._ws_hi = np.asarray(self.bounds[1], dtype=float)

    def box(self, rho: np.ndarray, forces: np.ndarray, pending: np.ndarray | None = None
            ) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) bounds of each leg speed [m/s]: speed ∩ stroke ∩
        predicted force (see :meth:`force_bound`).

        ``pending`` (6,) [m] is the leg motion still to come from orders
        already sent (see :attr:`LimitParams.latency`).
        """
        T, vmax = self._T, self._vmax
        lo_s, hi_s = self._stroke
        if pending is not None:
            rho = rho + pending
        half = self._force_room(forces, pending)
        stroke_lo = (lo_s - rho) / T
        stroke_hi = (hi_s - rho) / T
        if half > 0.0:  # the common case: a symmetric force box
            b = min(half, vmax)
            return np.maximum(stroke_lo, -b, out=stroke_lo), np.minimum(stroke_hi, b,
                                                                         out=stroke_hi)
        lower, upper = self.force_bound(forces, pending)
        np.maximum(lower, stroke_lo, out=lower)
        np.minimum(upper, stroke_hi, out=upper)
        return lower, upper

    def _force_room(self, forces: np.ndarray, pending: np.ndarray | None) -> float:
        """Half-width [m/s] of the force box, ≤ 0 when a leg is at its limit."""
        k = self.geometry.damper_stiffness
        room = (self._F - max(map(abs, forces.tolist()))) / k
        if pending is not None:
            room -= math.sqrt(float(pending @ pending))
        return room / (self._T * _SQRT6)

    def force_bound(self, forces: np.ndarray, pending: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
        """Leg-speed bounds [m/s] that keep every leg force within F_lim.

        The dampers (stiffness k, in series with every jack) make the leg
        forces change by Δf = −k·(I − Π)·Δρ for a jack motion Δρ, where Π
        projects on the motions the platform is free to follow: Π = 0 for a
        platform blocked in every direction, Π = I for a free one, and in
        between for any contact, rigid or compliant. So, whatever the
        contact, |Δf_i| ≤ k·‖Δρ‖₂ for every leg, and the forces stay within
        F_lim if k·‖pending + T·x‖₂ ≤ F_lim − max_i |f_i|. That ball is
        replaced by the box inscribed in it, |x_j| ≤ r/(T·√6), linear and
        still conservative.

        When a leg is already at or beyond F_lim, nothing is provably safe
        but undoing the load: each leg may then only move the way that
        lowers its own force in the blocked model (a tensed leg extends, a
        compressed one retracts), up to the speed limit.
        """
        vmax = self._vmax
        half = self._force_room(forces, pending)
        if half > 0.0:
            b = min(half, vmax)
            return np.full(6, -b), np.full(6, b)
        lower = np.where(forces > 0.0, 0.0, -vmax)
        upper = np.where(forces < 0.0, 0.0, vmax)
        return lower, upper

    def build(self, J: np.ndarray, rho: np.ndarray, forces: np.ndarray,
              position: np.ndarray, twist: np.ndarray,
              singular_direction: np.ndarray | None = None,
              pending: np.ndarray | None = None) -> QPProblem:
        """The QP at one pose.

        Args:
            J: (6, 6) Jacobian (leg speeds ↦ twist of C in world axes).
            rho: (6,) measured leg lengths [m].
            forces: (6,) measured leg forces, tension positive [N].
            position: (3,) position of C [m].
            twist: (6,) desired twist (v_C, ω) [m/s, rad/s].
            singular_direction: (6,) gradient of log|det Jinv| with respect
                to the twist, to forbid approaching a singularity; None
                leaves that row free.
            pending: (6,) leg motion [m] of the orders sent but not yet
                executed; None for none.
        """
        JW = J.T * self._w  # Jᵀ·W
        P = JW @ J  # positive definite: J is invertible wherever the QP is built
        q = JW @ twist
        np.negative(q, out=q)
        T = self._T
        A = self._A0.copy(order="F")
        A[6:9] = J[:3]
        l = np.empty(10)  # noqa: E741 - OSQP's names
        u = np.empty(10)
        l[:6], u[:6] = self.box(rho, forces, pending)
        if pending is not None:
            position = position + J[:3] @ pending
        # Outside the workspace (pushed there), only motion back inwards is
        # allowed, so zero speeds stay feasible and the platform can return.
        np.subtract(self._ws_lo, position, out=l[6:9])
        np.subtract(self._ws_hi, position, out=u[6:9])
        np.minimum(l[6:9], 0.0, out=l[6:9])
        np.maximum(u[6:9], 0.0, out=u[6:9])
        l[6:9] /= T
        u[6:9] /= T
        if singular_direction is None:
            l[9], u[9] = -np.inf, np.inf
        else:
            A[9] = singular_direction @ J
            l[9], u[9] = 0.0, np.inf
        return QPProblem(P, q, A, l, u, ROW_NAMES)


def leg_speed_qp(geometry: Geometry, limits: LimitParams, J: np.ndarray, rho: np.ndarray,
                 forces: np.ndarray, position: np.ndarray, twist: np.ndarray,
                 singular_direction: np.ndarray | None = None,
                 pending: np.ndarray | None = None) -> QPProblem:
    """The QP of the module docstring at one pose (see :meth:`LegSpeedQP.build`;
    build a :class:`LegSpeedQP` once to call it every cycle)."""
    return LegSpeedQP(geometry, limits).build(J, rho, forces, position, twist,
                                              singular_direction, pending)


def manipulability(geometry: Geometry, H: np.ndarray) -> float:
    """|det J⁻¹| at the pose matrix H [m³], the report's distance to
    singularity (§4, zero on a singular pose)."""
    return abs(float(np.linalg.det(jinv_at(geometry, H)[0])))


def log_manipulability_gradient(geometry: Geometry, H: np.ndarray, step: float = 1e-6
                                ) -> np.ndarray:
    """Gradient of log|det J⁻¹| with respect to the twist (v_C, ω), world
    axes at C [1/m, 1/rad], by central differences of ``step`` [m, rad].

    It costs twelve inverse Jacobians (about 0.1 ms), so the controller only
    evaluates it close to a singularity.
    """
    p, R = H[:3, 3], H[:3, :3]
    grad = np.empty(6)
    K = np.eye(4)
    for k in range(6):
        values = []
        for sign in (1.0, -1.0):
            K[:3, :3] = R
            K[:3, 3] = p
            if k < 3:
                K[k, 3] += sign * step
            else:
                w = np.zeros(3)
                w[k - 3] = sign * step
                K[:3, :3] = pin.exp3(w) @ R
            values.append(math.log(max(manipulability(geometry, K), 1e-300)))
        grad[k] = (values[0] - values[1]) / (2.0 * step)
    return grad
