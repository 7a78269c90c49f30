"""A robot clock of whole steps, and durations as arguments (internal to the robots).

An emulator advances by whole physics steps, a remote robot by whole ticks of
its server. :class:`StepClock` turns the durations a workstation asks for
into whole steps and **carries the remainder into the next call**: three
``advance(0.0004)`` on a 1 ms clock make one step, ``advance(0.0123)`` makes
12 and leaves 0.3 ms for the next. No requested time is lost, and the clock
never runs ahead of what was asked (within a millionth of a step, the
tolerance of the arithmetic).
"""

from __future__ import annotations

import math

from .._checks import as_seconds as seconds

__all__ = ["StepClock", "seconds"]

_SLACK = 1e-6  # [steps] a total this close below a whole step counts as it


class StepClock:
    """Durations into whole steps of ``dt`` [s], the remainder carried.

    Attributes:
        dt: the step [s].
        carry: the requested time not yet stepped [s] (in [0, dt) up to
            rounding).
    """

    def __init__(self, dt: float) -> None:
        self.dt = float(dt)
        self.carry = 0.0

    def steps(self, duration: float) -> int:
        """The whole steps to make for ``duration`` [s] (validated, ≥ 0) more."""
        total = self.carry + duration
        n = max(0, math.floor(total / self.dt + _SLACK))
        self.carry = total - n * self.dt
        return n

    def reset(self) -> None:
        """Forget the carried remainder (the clock restarts)."""
        self.carry = 0.0
