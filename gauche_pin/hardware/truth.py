"""Ground truth: an optional protocol, for tests and logging only.

A real robot knows only its sensors. An emulator also knows the true pose,
forces, contacts and sensor coefficients; it offers them through the
:class:`SupportsTruth` protocol. Procedures (tasks, controllers) never use
the truth to act: a run log records it beside the robot's own estimates when
the robot offers it, and NaN otherwise (:func:`truth_of`).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    import pinocchio as pin

    from ..simulation.contact import ContactInfo
    from .interface import ForceCalibration

__all__ = ["SupportsTruth", "TruthState", "truth_of"]


def _no_leg() -> np.ndarray:
    return np.zeros(6, dtype=bool)


@dataclasses.dataclass(frozen=True)
class TruthState:
    """A robot's ground truth at one instant.

    Attributes:
        t: time [s].
        pose: platform pose (a copy).
        twist: (v_C, ω) in world axes [m/s, rad/s].
        leg_lengths: (6,) true leg lengths [m].
        leg_forces: (6,) true axial leg forces [N], tension positive.
        damper_deflections: (6,) [m].
        jack_lengths: (6,) [m].
        jack_speeds: (6,) the speeds the jacks' servos drove over the last
            physics step [m/s] (within the jacks' limit; 0 for a stalled or
            stopped jack).
        contacts: the :class:`~gauche_pin.simulation.contact.ContactInfo` of
            every contact, in order (the scene's first).
        force_limited: (6,) legs whose jack's overload clutch slipped at the
            force limit over the last step.
        stroke_limited: (6,) legs stopped at a jack stroke end.
        queue_length: orders waiting in the controller's queue.
        stalled: (6,) legs whose servo stalled at its current limit over the
            last step.
        jack_rates: (6,) the jacks' real rates of extension over the last
            step [m/s]: ``jack_speeds`` plus any clutch slip, which the
            hardware imposes and which may exceed the speed limit.
    """

    t: float
    pose: pin.SE3
    twist: np.ndarray
    leg_lengths: np.ndarray
    leg_forces: np.ndarray
    damper_deflections: np.ndarray
    jack_lengths: np.ndarray
    jack_speeds: np.ndarray
    contacts: tuple[ContactInfo, ...]
    force_limited: np.ndarray
    stroke_limited: np.ndarray
    queue_length: int
    stalled: np.ndarray = dataclasses.field(default_factory=_no_leg)
    jack_rates: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(6))


@runtime_checkable
class SupportsTruth(Protocol):
    """A robot that knows its ground truth (an emulator, or a remote one
    that serves it). ``has_truth`` may be False for an implementation that
    can offer it only sometimes (a remote robot whose server does not)."""

    @property
    def has_truth(self) -> bool:
        """Whether :meth:`truth` and :attr:`true_force_calibration` answer."""
        ...  # pragma: no cover

    def truth(self) -> TruthState:
        """The true state now."""
        ...  # pragma: no cover

    @property
    def true_force_calibration(self) -> ForceCalibration:
        """The force sensors' true coefficients (a_i, b_i)."""
        ...  # pragma: no cover


def truth_of(robot: Any) -> TruthState | None:
    """``robot``'s ground truth now, or None when it offers none."""
    if isinstance(robot, SupportsTruth) and robot.has_truth:
        return robot.truth()
    return None
