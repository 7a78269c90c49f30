"""The double reading of the force sensors (RR-1003 §2.4.1, last paragraph).

"Cette constatation impose donc la nécessité de réaliser deux mesures
successives de force et d'en vérifier la cohérence, ce qui est très
pénalisant": about 5 % of the readings hold one count 20-30 off, and now
and then an ADC saturates. :class:`DoubleReading` wraps any
:class:`~gauche_pin.hardware.interface.Robot` so that every reading is two
successive samples, one link period apart, compared leg by leg:

* the legs whose two counts agree within ``threshold`` take the second
  sample's values;
* while some legs disagree, up to ``retries`` more samples are taken, each
  compared with every earlier one, and a leg is settled by the first
  sample that agrees with an earlier one (a lone glitch among three
  samples is outvoted);
* a leg on which no two samples agree after the retries takes the median
  of its samples (three or more: a lone glitch or saturation sorts to an
  end; a force changing fast, as the platform sways during a move, gives
  its middle value); with no retry, it is reported as not a measurement
  (``force_saturated``), which every controller holds at its last good
  value.

What it cannot catch: two successive samples of a leg glitched alike (on
the emulator about 4e-5 per leg and pair of samples: 21-30 counts of the
same sign agree within 10), which look like a real change of force.

The cost is the point: a reading takes at least two link periods instead of
one, so a controller that reads once per cycle runs at half its rate or
less. A task switches it on with its ``[task]`` keys ``double_reading =
true``, ``double_reading_threshold`` and ``double_reading_retries``. The
wrapper forwards everything else, and the ground truth when the robot has
it (for logging).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..errors import ConfigurationError
from .interface import CommandStatus, ForceCalibration, Reading, Robot

__all__ = ["DoubleReading"]


class DoubleReading(Robot):
    """``robot`` with every reading taken twice and checked (see the module
    docstring).

    Args:
        robot: the robot to read through.
        threshold: the largest difference of two consistent counts [counts]:
            the report's 20 by default (a glitch is 21-30 counts off; a
            platform swaying on its dampers while it moves changes its
            counts by up to about 13 between two samples, which a lower
            threshold would flag, stopping a move).
        retries: the extra samples taken while some legs disagree.

    Attributes:
        samples: samples taken so far.
        readings: readings returned so far (each of two samples or more).
        rejected: (6,) per leg, the readings in which that leg was reported
            as not a measurement.
        voted: (6,) per leg, the readings in which no two samples agreed
            and the median sample was taken.
        retried: readings that took a third sample or more.
    """

    def __init__(self, robot: Robot, threshold: int = 20, retries: int = 1) -> None:
        if not isinstance(robot, Robot):
            raise ConfigurationError(f"robot must be a Robot, got {robot!r}", key="robot")
        if not (isinstance(threshold, int) and 0 < threshold < 4096):
            raise ConfigurationError(f"must be a whole count in [1, 4095], got {threshold!r}",
                                     key="double_reading_threshold")
        if not (isinstance(retries, int) and 0 <= retries <= 10):
            raise ConfigurationError(f"must be 0 to 10 samples, got {retries!r}",
                                     key="double_reading_retries")
        self._robot = robot
        self.threshold, self.retries = threshold, retries
        self.samples = self.readings = self.retried = 0
        self.rejected = np.zeros(6, dtype=int)
        self.voted = np.zeros(6, dtype=int)
        self._last: Reading | None = None

    # -- the vetted reading ------------------------------------------------------

    def read(self) -> Reading:
        """Two samples or more, compared (see the module docstring)."""
        self._check_open()
        inner = self._robot
        first = inner.read()
        second = self._next(first)
        self.samples += 2
        counts = np.asarray(second.leg_force_counts)
        agree = np.abs(counts - np.asarray(first.leg_force_counts)) <= self.threshold
        settled = agree & ~first.force_saturated & ~second.force_saturated
        forces = np.array(second.leg_forces, dtype=float)
        saturated = np.array(second.force_saturated, dtype=bool)
        out_counts = counts.copy()
        earlier = [first, second]
        last = second
        tries = 0
        while not settled.all() and tries < self.retries:
            sample = self._next(last)
            self.samples += 1
            tries += 1
            c = np.asarray(sample.leg_force_counts)
            ok = np.zeros(6, dtype=bool)
            for e in earlier:  # a leg settles on the first earlier sample it agrees with
                ok |= ((np.abs(c - np.asarray(e.leg_force_counts)) <= self.threshold)
                       & ~e.force_saturated)
            ok &= ~settled & ~sample.force_saturated
            forces[ok] = sample.leg_forces[ok]
            out_counts[ok] = c[ok]
            saturated[ok] = False
            settled |= ok
            earlier.append(sample)
            last = sample
        if tries:
            self.retried += 1
        bad = ~settled
        if bad.any() and len(earlier) >= 3:
            # No pair agrees: the force is changing fast (a move's sway) or
            # glitched twice. The median of the samples is a glitch-proof
            # middle value; a saturated sample sorts to an end.
            c = np.array([e.leg_force_counts for e in earlier], dtype=float)
            f = np.array([e.leg_forces for e in earlier], dtype=float)
            middle = np.argsort(c, axis=0)[len(earlier) // 2]
            legs = np.flatnonzero(bad)
            out_counts[legs] = c[middle[legs], legs].astype(out_counts.dtype)
            forces[legs] = f[middle[legs], legs]
            saturated[legs] = False
            self.voted += bad
            bad = np.zeros(6, dtype=bool)
        self.rejected += bad
        saturated = saturated | bad
        reading = dataclasses.replace(
            last, leg_forces=_frozen(forces), leg_force_counts=_frozen(out_counts),
            force_saturated=_frozen(saturated))
        self.readings += 1
        self._last = reading
        return reading

    def _next(self, after: Reading) -> Reading:
        """The next sample after ``after``: a link period on, and another
        while the link has carried no newer one (a sample compared with
        itself would agree with its own glitch)."""
        inner = self._robot
        for _ in range(4):
            inner.advance(inner.link_period)
            sample = inner.read()
            if sample.t > after.t:
                return sample
        from ..errors import LinkError

        raise LinkError(f"no new sample in 4 link periods after t = {after.t:.4f} s "
                        f"(link period {inner.link_period:g} s)")

    def describe(self) -> dict[str, Any]:
        out = dict(self._robot.describe())
        out["double_reading"] = {"threshold_counts": self.threshold, "retries": self.retries,
                                 "samples": self.samples, "readings": self.readings,
                                 "retried": self.retried, "rejected": self.rejected.tolist(),
                                 "voted": self.voted.tolist()}
        return out

    # -- forwarded ---------------------------------------------------------------

    @property
    def inner(self) -> Robot:
        """The robot read through."""
        return self._robot

    @property
    def geometry(self) -> Any:
        return self._robot.geometry

    @property
    def time(self) -> float:
        return self._robot.time

    @property
    def link_period(self) -> float:
        return self._robot.link_period

    @property
    def lost_orders(self) -> int:
        return self._robot.lost_orders

    @property
    def order_latency(self) -> float:
        """The inner robot's: a reading is its last sample, as fresh as a
        single one (it is the cycle that is longer)."""
        return self._robot.order_latency

    def command_velocity(self, rho_dot: Any) -> CommandStatus:
        self._check_open()
        return self._robot.command_velocity(rho_dot)

    def command_position(self, rho: Any) -> CommandStatus:
        self._check_open()
        return self._robot.command_position(rho)

    def advance(self, duration: float) -> None:
        self._check_open()
        self._robot.advance(duration)

    @property
    def force_calibration(self) -> ForceCalibration:
        return self._robot.force_calibration

    def set_force_calibration(self, calibration: ForceCalibration) -> None:
        self._robot.set_force_calibration(calibration)

    @property
    def has_truth(self) -> bool:
        """Whether the inner robot knows its truth (forwarded, for logging)."""
        return bool(getattr(self._robot, "has_truth", False))

    def truth(self) -> Any:
        return self._robot.truth()  # type: ignore[attr-defined]

    @property
    def true_force_calibration(self) -> ForceCalibration:
        return self._robot.true_force_calibration  # type: ignore[attr-defined,no-any-return]

    def _release(self) -> None:
        self._robot.close()


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a
