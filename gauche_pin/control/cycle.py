"""The cycle every QP controller shares: estimate, then the leg-speed QP.

:class:`QPController` runs, for one :class:`~gauche_pin.hardware.Reading`:

1. the force readings that are not measurements held at the leg's last good
   value: a saturated count always, an inconsistent one (a glitch) with
   glitch rejection (§2.4.1, :class:`~.estimation.GlitchFilter`); a leg
   saturated on successive readings stops the cycle
   (``Status.FORCE_SATURATED``);
2. the pose by forward kinematics of the measured lengths, warm-started
   (with the inverse Jacobian and the Jacobian at that pose);
3. the contact wrench on the environment, −(J⁻ᵗ·f − weight), with the
   calibrated moving mass M and centre of gravity G (§2.4.2);
4. the subclass's law, a desired twist of the platform;
5. the leg-speed QP of :mod:`gauche_pin.control.leg_qp` (speed, stroke,
   predicted force, workspace and optional singularity limits), whose
   solution is the command.

A failed estimate or solve returns a safe stop (zero speeds) with a status;
nothing in the cycle raises for a numerical failure.
"""

from __future__ import annotations

import abc
import collections
import dataclasses
import time
from typing import Any

import numpy as np
import pinocchio as pin

from .._config import Params, param
from ..errors import ConfigurationError, InputTypeError
from ..geometry import Geometry
from ..hardware.interface import Reading
from ..model.urdf import MassProperties
from ..spec import LegSpec
from .base import Controller
from .command import Command, Diagnostics, Mode, Status
from .estimation import GlitchFilter, PoseEstimator, weight_wrench
from .leg_qp import LegSpeedQP, LimitParams, log_manipulability_gradient, manipulability
from .qp import QPResult, make_solver

__all__ = ["CycleParams", "QPController", "nominal_moving_mass"]

ZERO3 = np.zeros(3)
ZERO3.flags.writeable = False
_ZERO6 = np.zeros(6)
_ZERO6.flags.writeable = False
_NO_GLITCH = np.zeros(6, dtype=bool)
_NO_GLITCH.flags.writeable = False


def nominal_moving_mass(geometry: Geometry) -> tuple[float, tuple[float, float, float]]:
    """The moving mass [kg] and its centre of gravity (platform frame) [m] of
    the uncalibrated model: the platform of :class:`MassProperties` plus the
    leg tips at the B_i (what the physics carries)."""
    m = MassProperties()
    total = m.platform_mass + 6 * m.tip_mass
    com = (m.platform_mass * np.array(m.platform_com)
           + m.tip_mass * geometry.platform_points.sum(axis=0)) / total
    return total, (float(com[0]), float(com[1]), float(com[2]))


@dataclasses.dataclass(frozen=True)
class CycleParams(Params):
    """Parameters every QP controller has (keys of its TOML table).

    Attributes:
        moving_mass: calibrated mass M of the moving part [kg]; None: the
            model's nominal value (see :func:`nominal_moving_mass`).
        moving_com: calibrated centre of gravity G, platform frame [m];
            None: the nominal one.
        glitch_rejection: reject inconsistent successive force readings
            (§2.4.1); saturated readings are held whatever this is.
        glitch_threshold: largest consistent change between readings [counts].
        solver: QP solver name (``"osqp"`` or any installed for qpsolvers).
        fk_tolerance: forward-kinematics threshold [m].
        limits: the QP's limits (:class:`LimitParams`, TOML table ``limits``).
    """

    moving_mass: float | None = param(None, unit="kg", ge=0.0)
    moving_com: tuple[float, float, float] | None = param(None, unit="m")
    glitch_rejection: bool = False
    glitch_threshold: int = param(20, unit="counts", gt=0)
    solver: str = param("osqp", nonempty=True)
    fk_tolerance: float = param(1e-9, unit="m", gt=0.0, le=1e-3)
    limits: LimitParams = dataclasses.field(default_factory=LimitParams)

    def with_hardware(self, legs: LegSpec) -> CycleParams:
        """These parameters with their limits :meth:`~LimitParams.resolved`
        against the legs' hardware, and every check that needs them run."""
        try:
            limits = self.limits.resolved(legs)
        except ConfigurationError as exc:
            raise ConfigurationError(exc.message, key=f"limits.{exc.key}") from exc
        out = self if limits is self.limits else dataclasses.replace(self, limits=limits)
        if limits.period is None:  # after the other checks: they name their own keys
            try:
                limits.control_period  # noqa: B018 - it raises
            except ConfigurationError as exc:
                raise ConfigurationError(exc.message, key="limits.period") from exc
        return out


class QPController(Controller):
    """A controller whose order is the leg-speed QP tracking a desired twist.

    Subclasses implement :meth:`law`, which turns the estimated state into a
    desired twist (or a safe stop); this class does the rest of the cycle.

    Attributes:
        mass, com: the moving mass [kg] and its centre of gravity (platform
            frame) [m] used for gravity compensation.
        solver: the QP solver (:func:`~gauche_pin.control.qp.make_solver`).
        qp: the QP builder (:class:`~gauche_pin.control.leg_qp.LegSpeedQP`).
        pose_estimator: forward kinematics of the readings.
        glitch_filter: holds the saturated force readings, and the glitches
            with ``glitch_rejection``; its counts are the run's.
        mode: the controller's state (:class:`Mode`).
    """

    params: CycleParams

    def __init__(self, geometry: Geometry | None, params: CycleParams) -> None:
        super().__init__(geometry, params)
        self.params = p = self.params.with_hardware(self.geometry.legs)
        mass, com = nominal_moving_mass(self.geometry)
        self.mass = mass if p.moving_mass is None else float(p.moving_mass)
        self.com = np.array(com if p.moving_com is None else p.moving_com, dtype=float)
        self.solver = make_solver(p.solver)
        self.qp = LegSpeedQP(self.geometry, p.limits)
        nominal = manipulability(self.geometry, self.geometry.nominal_pose.homogeneous)
        self._singularity_floor = p.limits.singularity_margin * nominal
        self.pose_estimator = PoseEstimator(self.geometry, p.fk_tolerance)
        self.glitch_filter = GlitchFilter(p.glitch_threshold if p.glitch_rejection else None)
        self.mode = Mode.IDLE
        self._history: collections.deque[np.ndarray] = collections.deque(
            maxlen=max(p.limits.pending_orders, 1))
        self._in_flight = np.zeros(6)  # the sum of the history

    def reset(self, pose: Any = None) -> None:
        """Forget the estimates, the orders in flight and the solver's warm
        start; restart the pose estimate from ``pose`` (default nominal)."""
        self.pose_estimator.reset(pose)
        self.glitch_filter.reset()
        self.solver.reset()
        self._history.clear()
        self._in_flight[:] = 0.0

    def pending(self) -> np.ndarray | None:
        """Leg motion [m] still to come from the orders sent within the
        limits' latency (None when the latency is zero)."""
        if not self._history:
            return None
        return self.params.limits.control_period * self._in_flight

    def _sent(self, rho_dot: np.ndarray) -> None:
        """Remember an order for the in-flight predictions."""
        history = self._history
        if len(history) == history.maxlen:
            self._in_flight -= history[0]
        history.append(rho_dot)
        self._in_flight += rho_dot

    # -- the cycle --------------------------------------------------------------

    def update(self, reading: Reading) -> Command:
        """The order for this reading (never raises for a numerical failure).

        Raises:
            InputTypeError: ``reading`` is not a
                :class:`~gauche_pin.hardware.interface.Reading`.
        """
        t0 = time.perf_counter()
        if type(reading) is not Reading and not isinstance(reading, Reading):
            raise InputTypeError("reading", reading, "a Reading (robot.read())")
        # A saturated count is never a force; with glitch rejection an
        # inconsistent one is not either (§2.4.1): both hold the leg's last
        # good force.
        forces, glitches = self.glitch_filter.filter(
            reading.leg_forces, reading.leg_force_counts, reading.force_saturated, reading.t)
        # Fig. 2.1, "module de cinématique directe": ρ → X.
        pose = self.pose_estimator.update(reading.leg_lengths)
        if pose is None:
            return self.stop(Status.FK_FAILED, reading, None, t0, "fk failed", glitches)
        # F = J⁻ᵗ·f minus the weight is the load of the contact on the
        # platform; the wrench the robot exerts on its environment is its
        # opposite.
        wrench = weight_wrench(pose, self.mass, self.com)
        wrench -= self.pose_estimator.jinv.T @ forces
        if self.glitch_filter.unknown_any:
            legs = ", ".join(str(i + 1) for i in np.flatnonzero(self.glitch_filter.unknown))
            return self.stop(Status.FORCE_SATURATED, reading, pose, t0,
                             f"force sensor of leg {legs} saturated: the force is unknown",
                             glitches, wrench)
        return self.law(reading, pose, forces, wrench, glitches, t0)

    @abc.abstractmethod
    def law(self, reading: Reading, pose: pin.SE3, forces: np.ndarray, wrench: np.ndarray,
            glitches: np.ndarray, t0: float) -> Command:
        """The subclass's law: return :meth:`command` of a desired twist, or
        :meth:`stop`."""

    def command(self, reading: Reading, pose: pin.SE3, forces: np.ndarray, twist: np.ndarray,
                wrench: np.ndarray, force: np.ndarray, glitches: np.ndarray, t0: float,
                v_normal: np.ndarray = ZERO3, v_tangent: np.ndarray = ZERO3) -> Command:
        """The QP's leg speeds tracking ``twist`` (v_C, ω) [m/s, rad/s]."""
        H = pose.homogeneous
        singular = None
        if self._singularity_floor > 0.0 and \
                abs(float(np.linalg.det(self.pose_estimator.jinv))) < self._singularity_floor:
            singular = log_manipulability_gradient(self.geometry, H)
        problem = self.qp.build(self.pose_estimator.jacobian, reading.leg_lengths, forces,
                                H[:3, 3], twist, singular, self.pending())
        result = self.solver.solve(problem)
        if not result.solved:
            status = Status.QP_INFEASIBLE if result.infeasible else Status.QP_FAILED
            return self.stop(status, reading, pose, t0, result.status, glitches, wrench, force,
                             result)
        # Within the speed, stroke and force boxes exactly (the solver's
        # tolerance, never beyond).
        rho_dot = np.minimum(np.maximum(result.x[:6], problem.l[:6]), problem.u[:6])
        if self.params.limits.pending_orders:
            self._sent(rho_dot)
        diag = Diagnostics(reading.t, pose, wrench, force, v_normal, v_tangent, twist, self.mode,
                           result.status, result.solve_time, time.perf_counter() - t0, glitches,
                           result.y, problem.row_names, reading.force_saturated)
        return Command(rho_dot, Status.OK, diag)

    def stop(self, status: Status, reading: Reading, pose: pin.SE3 | None, t0: float, why: str,
             glitches: np.ndarray = _NO_GLITCH, wrench: np.ndarray | None = None,
             force: np.ndarray | None = None, result: QPResult | None = None) -> Command:
        """A safe stop: zero leg speeds, with ``status`` and ``why``."""
        if self.params.limits.pending_orders:
            self._sent(np.zeros(6))
        diag = Diagnostics(reading.t, pose, _ZERO6 if wrench is None else wrench,
                           ZERO3 if force is None else force, ZERO3, ZERO3, _ZERO6, self.mode,
                           why, 0.0 if result is None else result.solve_time,
                           time.perf_counter() - t0, glitches,
                           saturated=reading.force_saturated)
        return Command(np.zeros(6), status, diag)
