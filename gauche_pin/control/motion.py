"""Position and velocity controllers through the same cycle (RR-1003 §4.5).

They share the estimation and the leg-speed QP of
:class:`~gauche_pin.control.cycle.QPController`, so the jacks' speed, the
strokes, the predicted leg forces and the workspace are hard limits for
them too:

* :class:`JointPositionController` -- proportional control of the leg
  lengths, ρ̇_d = k·(ρ_d − ρ), scaled as a whole into the speed limit;
* :class:`CartesianPositionController` -- proportional control of the pose
  of C, v = k·(p_d − p), ω = k_ω·log(R_d·Rᵀ), each part scaled into its own
  speed limit (the §4.5 localisation experiment moves the platform so);
* :class:`VelocityController` -- a commanded twist of C, or commanded leg
  speeds, passed through the limits.

A position controller reports :attr:`reached` once within its tolerance and
then orders zero speeds with status ``ok``.
"""

from __future__ import annotations

import abc
import dataclasses
import math
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from .._checks import as_array, split_pose
from .._config import param
from ..errors import ConfigurationError
from ..geometry import Geometry
from ..hardware.interface import Reading
from ..poses import pose_from_coordinates
from .command import Command, Mode
from .cycle import CycleParams, QPController

__all__ = [
    "CartesianPositionController",
    "CartesianPositionParams",
    "JointPositionController",
    "JointPositionParams",
    "VelocityController",
    "VelocityParams",
]


class _Collocated:
    """Removes the dampers' dynamic deflection from the measured lengths.

    The potentiometers measure the whole leg, jack plus damper (§2.3), so a
    position loop on them also sees the platform's lightly damped modes on
    the dampers (a sway of a few hertz), which a proportional gain above
    about 1/s destabilises (measured on the emulator). The jack's own
    length, ρ − f/k, is free of those modes, since a jack integrates its
    speed order. The loop therefore feeds back

        ρ̃ = ρ − (f − f̄)/k,

    with f̄ the leg force low-passed over ``time_constant``: the modes'
    deflection is removed, the steady deflection under the load (which the
    target must include) is kept, so the loop still converges on the true
    lengths.
    """

    def __init__(self, stiffness: float, time_constant: float) -> None:
        self.stiffness = stiffness
        self.time_constant = time_constant
        self.reset()

    def reset(self) -> None:
        self.mean: np.ndarray | None = None
        self.t = 0.0

    def offset(self, t: float, forces: np.ndarray) -> np.ndarray:
        """(f − f̄)/k [m], updating f̄ with the reading at time ``t`` [s]."""
        if self.mean is None or self.time_constant <= 0.0:
            self.mean = np.array(forces, dtype=float)
        else:
            alpha = min(max(t - self.t, 0.0) / self.time_constant, 1.0)
            self.mean += alpha * (forces - self.mean)
        self.t = t
        return (forces - self.mean) / self.stiffness


def _scaled(v: np.ndarray, limit: float) -> np.ndarray:
    """``v`` scaled down as a whole so that its norm is at most ``limit``."""
    norm = math.sqrt(float(v @ v))
    return v * (limit / norm) if norm > limit else v


class _PositionController(QPController):
    """Shared by the position controllers: a target, a tolerance, and the
    feedback of the lengths without the dampers' dynamic deflection."""

    params: Any

    def __init__(self, geometry: Geometry | None, params: Any) -> None:
        super().__init__(geometry, params)
        self.collocated = _Collocated(self.geometry.damper_stiffness,
                                      self.params.deflection_filter)
        self.reset()

    def reset(self, pose: Any = None) -> None:
        """Restart (the pose estimate from ``pose``) towards ``params.target``."""
        super().reset(pose)
        self.collocated.reset()
        self.target: Any = None
        if self.params.target is not None:
            self.set_target(self.params.target)
        self.reached = False

    @abc.abstractmethod
    def set_target(self, target: Any) -> None:
        """Aim at ``target``."""


@dataclasses.dataclass(frozen=True)
class JointPositionParams(CycleParams):
    """Parameters of :class:`JointPositionController`.

    Attributes:
        target: leg lengths ρ_d to reach [m]; None holds the first measured
            lengths until :meth:`JointPositionController.set_target`.
        gain: k [1/s] of ρ̇_d = k·(ρ_d − ρ).
        max_speed: the largest leg speed ordered [m/s]; None: the limits'
            ``max_leg_speed`` (the jacks', 2 cm/s).
        tolerance: the target is reached when max_i |ρ_d,i − ρ_i| ≤ this [m].
        deflection_filter: time constant [s] of the low-pass leg force f̄
            whose deflection the loop keeps (see the module docstring); 0
            feeds back the raw measured lengths (then keep ``gain`` ≤ 1/s).

    And those of :class:`~gauche_pin.control.cycle.CycleParams`.
    """

    target: tuple[float, float, float, float, float, float] | None = param(None, unit="m")
    gain: float = param(2.0, unit="1/s", gt=0.0)
    max_speed: float | None = param(None, unit="m/s", gt=0.0)
    tolerance: float = param(1e-4, unit="m", gt=0.0)
    deflection_filter: float = param(0.5, unit="s", ge=0.0)

    def check(self) -> None:
        vmax = self.limits.max_leg_speed
        if vmax is not None and self.max_speed is not None and self.max_speed > vmax:
            raise ConfigurationError(f"must not exceed the leg speed limit {vmax:g} m/s, got "
                                     f"{self.max_speed!r}", key="max_speed")


class JointPositionController(_PositionController):
    """Proportional control of the leg lengths through the leg-speed QP.

    The desired leg speeds k·(ρ_d − ρ) are scaled as a whole (the motion
    keeps its direction in joint space) so the largest is ``max_speed``;
    the QP then tracks them under the limits (when none binds it returns
    them exactly).

    Args:
        geometry: the platform (default the main gauche).
        params: :class:`JointPositionParams`.
    """

    kind = "joint_position"
    Params = JointPositionParams
    params: JointPositionParams

    def __init__(self, geometry: Geometry | None = None,
                 params: JointPositionParams | None = None) -> None:
        super().__init__(geometry, JointPositionParams() if params is None else params)

    def set_target(self, target: Any) -> None:
        """Aim at the leg lengths ``target`` [m].

        Raises:
            StrokeLimitError: a length outside the stroke (the command would
                be out of stroke).
            NonFiniteError, InputShapeError: not six finite numbers.
        """
        self.target = self.geometry.check_stroke(as_array(target, "target", (6,))).copy()
        self.reached = False
        self.mode = Mode.IDLE

    def law(self, reading: Reading, pose: pin.SE3, forces: np.ndarray, wrench: np.ndarray,
            glitches: np.ndarray, t0: float) -> Command:
        rho = reading.leg_lengths
        if self.target is None:
            self.target = np.array(rho, dtype=float)
        p = self.params
        error = self.target - rho
        self.reached = float(np.abs(error).max()) <= p.tolerance
        error += self.collocated.offset(reading.t, forces)
        self.mode = Mode.IDLE if self.reached else Mode.MOVING
        rate = np.zeros(6) if self.reached else p.gain * error
        peak = float(np.abs(rate).max())
        vmax = p.limits.speed_limit if p.max_speed is None else p.max_speed
        if peak > vmax:
            rate *= vmax / peak
        twist = self.pose_estimator.jacobian @ rate
        return self.command(reading, pose, forces, twist, wrench, wrench[:3].copy(), glitches,
                            t0)


@dataclasses.dataclass(frozen=True)
class CartesianPositionParams(CycleParams):
    """Parameters of :class:`CartesianPositionController`.

    Attributes:
        target: pose to reach, (x, y, z, ψ, θ, φ) [m, rad] in the report's
            z-x-z Euler angles; None holds the first estimated pose until
            :meth:`CartesianPositionController.set_target`.
        gain: k [1/s] of v = k·(p_d − p).
        angular_gain: k_ω [1/s] of ω = k_ω·log(R_d·Rᵀ).
        max_linear_speed: largest ‖v‖ ordered [m/s].
        max_angular_speed: largest ‖ω‖ ordered [rad/s].
        position_tolerance: reached when ‖p_d − p‖ ≤ this [m] ...
        angle_tolerance: ... and the rotation error ≤ this [rad].
        deflection_filter: as for :class:`JointPositionParams`: the pose
            fed back is that of the lengths ρ̃ (to first order, the pose
            moved by J·(ρ̃ − ρ)).

    And those of :class:`~gauche_pin.control.cycle.CycleParams`.
    """

    target: tuple[float, float, float, float, float, float] | None = None
    gain: float = param(2.0, unit="1/s", gt=0.0)
    angular_gain: float = param(2.0, unit="1/s", gt=0.0)
    max_linear_speed: float = param(0.01, unit="m/s", gt=0.0)
    max_angular_speed: float = param(0.05, unit="rad/s", gt=0.0)
    position_tolerance: float = param(1e-4, unit="m", gt=0.0)
    angle_tolerance: float = param(1e-3, unit="rad", gt=0.0)
    deflection_filter: float = param(0.5, unit="s", ge=0.0)

    def check(self) -> None:
        vmax = self.limits.max_leg_speed
        if vmax is not None and self.max_linear_speed > vmax:
            raise ConfigurationError(f"must not exceed the leg speed limit {vmax:g} m/s, got "
                                     f"{self.max_linear_speed!r}", key="max_linear_speed")


class CartesianPositionController(_PositionController):
    """Proportional control of the pose of C through the leg-speed QP.

    v = k·(p_d − p) and ω = k_ω·log(R_d·Rᵀ) (world axes), each scaled into
    its speed limit; the QP tracks the twist under the limits.

    Args:
        geometry: the platform (default the main gauche).
        params: :class:`CartesianPositionParams`.
    """

    kind = "cartesian_position"
    Params = CartesianPositionParams
    params: CartesianPositionParams

    def __init__(self, geometry: Geometry | None = None,
                 params: CartesianPositionParams | None = None) -> None:
        super().__init__(geometry, CartesianPositionParams() if params is None else params)

    def set_target(self, target: Any) -> None:
        """Aim at the pose ``target``: an SE3, a 4×4 matrix or (x, y, z, ψ, θ, φ).

        Raises:
            StrokeLimitError: the pose needs a leg outside its stroke.
            NonFiniteError, InputShapeError, NotARotationError: a bad pose.
        """
        if isinstance(target, pin.SE3) or np.shape(target) == (4, 4):
            p, R = split_pose(target, "target")
            T = pin.SE3(np.array(R), np.array(p))
        else:
            T = pose_from_coordinates(as_array(target, "target", (6,)))
        self.geometry.check_stroke(self.geometry.leg_lengths(T))
        self.target = T
        self.reached = False
        self.mode = Mode.IDLE

    def law(self, reading: Reading, pose: pin.SE3, forces: np.ndarray, wrench: np.ndarray,
            glitches: np.ndarray, t0: float) -> Command:
        if self.target is None:
            self.target = pin.SE3(pose)
        p = self.params
        dp = self.target.translation - pose.translation
        dw = pin.log3(self.target.rotation @ pose.rotation.T)
        self.reached = (float(np.linalg.norm(dp)) <= p.position_tolerance
                        and float(np.linalg.norm(dw)) <= p.angle_tolerance)
        self.mode = Mode.IDLE if self.reached else Mode.MOVING
        twist = np.zeros(6)
        # The pose of ρ̃ = ρ − (f − f̄)/k is the estimate moved by J·(ρ̃ − ρ).
        shift = self.pose_estimator.jacobian @ self.collocated.offset(reading.t, forces)
        if not self.reached:
            twist[:3] = _scaled(p.gain * (dp + shift[:3]), p.max_linear_speed)
            twist[3:] = _scaled(p.angular_gain * (dw + shift[3:]), p.max_angular_speed)
        return self.command(reading, pose, forces, twist, wrench, wrench[:3].copy(), glitches,
                            t0)


@dataclasses.dataclass(frozen=True)
class VelocityParams(CycleParams):
    """Parameters of :class:`VelocityController`.

    Attributes:
        space: ``"cartesian"`` (a twist (v_C, ω) of C, world axes
            [m/s, rad/s]) or ``"joint"`` (six leg speeds [m/s]).
        velocity: the initial order, in that space.

    And those of :class:`~gauche_pin.control.cycle.CycleParams`.
    """

    space: Literal["cartesian", "joint"] = "cartesian"
    velocity: tuple[float, float, float, float, float, float] = (0.0,) * 6


class VelocityController(QPController):
    """A commanded twist of C, or commanded leg speeds, within the limits.

    The QP returns the order unchanged when no limit binds; otherwise the
    nearest feasible motion (for example the twist slowed down as a whole
    when a leg would exceed 2 cm/s).

    Args:
        geometry: the platform (default the main gauche).
        params: :class:`VelocityParams`.
    """

    kind = "velocity"
    Params = VelocityParams
    params: VelocityParams

    def __init__(self, geometry: Geometry | None = None,
                 params: VelocityParams | None = None) -> None:
        super().__init__(geometry, VelocityParams() if params is None else params)
        self.reset()

    def reset(self, pose: Any = None) -> None:
        """Restart (the pose estimate from ``pose``) with ``params.velocity``."""
        super().reset(pose)
        self.set_velocity(self.params.velocity)

    def set_velocity(self, velocity: Any) -> None:
        """The new order, in ``params.space`` units [m/s, rad/s].

        Raises:
            NonFiniteError, InputShapeError: not six finite numbers.
        """
        v = as_array(velocity, "velocity", (6,)).copy()
        self.velocity = v
        self.mode = Mode.IDLE if not v.any() else Mode.MOVING

    def law(self, reading: Reading, pose: pin.SE3, forces: np.ndarray, wrench: np.ndarray,
            glitches: np.ndarray, t0: float) -> Command:
        if self.params.space == "joint":
            twist = self.pose_estimator.jacobian @ self.velocity
        else:
            twist = self.velocity.copy()
        return self.command(reading, pose, forces, twist, wrench, wrench[:3].copy(), glitches,
                            t0)
