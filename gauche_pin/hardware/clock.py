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
from typing import Any

import numpy as np

from .._checks import as_scalar
from ..errors import ConfigurationError

__all__ = ["StepClock", "seconds"]

_SLACK = 1e-6  # [steps] a total this close below a whole step counts as it


def seconds(value: Any, key: str = "duration") -> float:
    """A duration [s] as a float ≥ 0: a real number (not a string, a bool or
    an array).

    Raises:
        ConfigurationError: not a number, or negative.
        NonFiniteError: NaN or infinite.
    """
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ConfigurationError(f"{key} must be a number of seconds, got {value!r}", key=key)
    d = as_scalar(value, key)
    if d < 0.0:
        raise ConfigurationError(f"{key} must be ≥ 0 s, got {d!r}", key=key)
    return d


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
