"""What a controller returns each cycle: the order and why.

A :class:`Command` carries the leg speeds to send [m/s], a :class:`Status`
and :class:`Diagnostics` (the estimates and the QP's outcome). A controller
never raises inside its loop for a numerical failure: it returns a safe stop
(zero speeds) with a status saying why.
"""

from __future__ import annotations

import dataclasses
import enum

import numpy as np
import pinocchio as pin

__all__ = ["Command", "Diagnostics", "Mode", "Status"]

_EMPTY = np.zeros(0)
_EMPTY.flags.writeable = False
_NO_LEG = np.zeros(6, dtype=bool)
_NO_LEG.flags.writeable = False


class Status(enum.StrEnum):
    """Outcome of a control cycle (a ``str``: ``status == "ok"`` works)."""

    OK = "ok"
    """The order was computed normally."""
    SAFE_STOP = "safe_stop"
    """A safe stop requested by the controller's logic (e.g. target reached)."""
    QP_INFEASIBLE = "qp_infeasible"
    """The constraints contradict each other (zero speeds sent)."""
    QP_FAILED = "qp_failed"
    """The QP solver failed for another reason (zero speeds sent)."""
    FK_FAILED = "fk_failed"
    """No pose matches the measured leg lengths (zero speeds sent)."""
    SEARCH_EXHAUSTED = "search_exhausted"
    """The contact search went its whole guard distance without contact."""
    LOST_CONTACT = "lost_contact"
    """Contact was lost and no recovery hook gave a velocity."""
    FORCE_SATURATED = "force_saturated"
    """A force sensor read an ADC limit on successive readings, or before
    any good reading: the force is unknown (zero speeds sent)."""


class Mode(enum.StrEnum):
    """State of a controller."""

    SEARCH = "search"
    """Moving towards a contact (force control)."""
    CONTACT = "contact"
    """In contact, the hybrid law running (force control)."""
    LOST = "lost"
    """Contact lost, a recovery running (force control)."""
    MOVING = "moving"
    """Moving towards a target or at an ordered velocity."""
    IDLE = "idle"
    """Holding: a target reached or a zero order."""


@dataclasses.dataclass(frozen=True)
class Diagnostics:
    """What the controller estimated and decided this cycle.

    Attributes:
        t: time of the reading [s].
        pose: estimated platform pose (forward kinematics of the lengths).
        wrench: (6,) contact wrench on the environment, (F [N], M about C
            [N·m]) in world axes, after gravity and friction corrections.
        force: (3,) the controlled force F_c [N] (for planar tasks its
            projection on the task plane).
        v_normal: (3,) V_n of Fig. 2.1 [m/s].
        v_tangent: (3,) V_t of Fig. 2.1 [m/s].
        twist: (6,) the desired platform twist (v_C, ω) in world axes
            [m/s, rad/s].
        mode: the controller's state.
        qp_status: the solver's own status text.
        solve_time: time spent in the QP solver [s].
        cycle_time: time spent in the whole update [s].
        glitches: (6,) legs whose force reading was held (its last good
            force used instead): a saturated count, or a glitch rejected.
        multipliers: (m,) the QP's constraint multipliers (OSQP's sign:
            > 0 on an upper bound, < 0 on a lower one), empty without a QP.
        row_names: (m,) what each multiplier's constraint is.
        saturated: (6,) legs whose force count was at an ADC limit on this
            reading (``Reading.force_saturated``; held, so also in
            ``glitches``).
    """

    t: float
    pose: pin.SE3 | None
    wrench: np.ndarray
    force: np.ndarray
    v_normal: np.ndarray
    v_tangent: np.ndarray
    twist: np.ndarray
    mode: Mode
    qp_status: str
    solve_time: float
    cycle_time: float
    glitches: np.ndarray
    multipliers: np.ndarray = dataclasses.field(default_factory=lambda: _EMPTY)
    row_names: tuple[str, ...] = ()
    saturated: np.ndarray = dataclasses.field(default_factory=lambda: _NO_LEG)

    @property
    def active(self) -> tuple[str, ...]:
        """Names of the constraints that bind (non-zero multipliers)."""
        y = self.multipliers
        if len(y) == 0:
            return ()
        scale = max(float(np.abs(y).max()), 1.0)
        return tuple(self.row_names[i] for i in np.flatnonzero(np.abs(y) > 1e-9 * scale))


@dataclasses.dataclass(frozen=True)
class Command:
    """The order of one cycle.

    Attributes:
        rho_dot: (6,) leg speeds to command [m/s].
        status: :class:`Status` (``"ok"`` when the QP solved).
        diagnostics: :class:`Diagnostics`.
    """

    rho_dot: np.ndarray
    status: Status
    diagnostics: Diagnostics

    @property
    def ok(self) -> bool:
        """Whether the cycle went normally."""
        return self.status == Status.OK
