"""The robot side of the wire protocol: a robot answering requests in integers.

:class:`ServedRobot` wraps the :class:`~gauche_pin.hardware.interface.Robot`
a :class:`~gauche_pin.hardware.server.RobotServer` serves: it turns the
robot's readings into SAMPLE payloads (its counts and flags, its clock in
ticks), the VELOCITY and POSITION payloads into orders, ADVANCE into robot
time, and answers the ground-truth channel; every call holds the robot's
lock, so the connection threads and the free-running clock may share it.

Orders arrive as integers and reach the robot as
``legs.velocity_from_units(units)`` [m/s] and
``legs.lengths_from_counts(counts)`` [m]: an emulator quantises them back to
the same integers, so its orders are those of an in-process run. Times are
ticks of :attr:`ServedRobot.tick_period`: ``round(t / tick_period)`` of the
robot's times (an emulator's physics steps, exactly).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from .. import __version__
from .._checks import as_positive
from ..errors import ConfigurationError, ProtocolError
from .descriptions import geometry_fingerprint, geometry_to_dict, truth_to_dict
from .interface import Robot
from .protocol import (
    VERSION,
    Msg,
    Sample,
    check_position_counts,
    check_velocity_units,
    decode_advance,
    decode_order,
    decode_truth_request,
    encode_ack,
    encode_json,
    encode_sample,
)
from .truth import SupportsTruth

__all__ = ["ServedRobot"]


class ServedRobot:
    """A robot answering the protocol's requests (see the module docstring).

    Args:
        robot: the robot.
        mode: ``"lockstep"`` or ``"free"`` (ADVANCE is refused free-running).
        tick_period: the robot clock's tick [s]; None: an emulator's
            ``physics_dt`` (another robot must give it).
        truth: offer the robot's ground truth, if it has one.
        max_advance: the longest ADVANCE accepted [s].
        watchdog_periods: free-running, the link periods a session may stay
            silent before its legs are stopped (announced in the WELCOME as
            ``watchdog_ticks``; lock-step has no watchdog, 0).

    Attributes:
        period_ticks, period: the link period [ticks], [s].
        watchdog_ticks, watchdog: the watchdog time [ticks], [s] (0: none).
        lock: held by every call on the robot.
        closing: set when the server closes (a long ADVANCE stops at the
            next link period).

    Raises:
        ConfigurationError: a bad argument.
    """

    def __init__(self, robot: Robot, mode: str, tick_period: float | None, truth: bool,
                 max_advance: float, watchdog_periods: int = 32) -> None:
        if not isinstance(robot, Robot):
            raise ConfigurationError(f"robot must be a Robot, got {robot!r}", key="robot")
        if isinstance(watchdog_periods, bool) or not isinstance(watchdog_periods, int) \
                or watchdog_periods < 1:
            raise ConfigurationError(f"must be an integer ≥ 1, got {watchdog_periods!r}",
                                     key="watchdog_periods")
        self.robot = robot
        self.mode = mode
        self.tick_period = _tick_period(robot, tick_period)
        self.offers_truth = bool(truth and isinstance(robot, SupportsTruth) and robot.has_truth)
        self.period_ticks = max(1, round(robot.link_period / self.tick_period))
        self.period = self.period_ticks * self.tick_period  # [s]
        self.max_advance_ticks = max(1, round(max_advance / self.tick_period))
        self.watchdog_ticks = 0 if mode == "lockstep" else watchdog_periods * self.period_ticks
        self.watchdog = self.watchdog_ticks * self.tick_period  # [s]
        self.lock = threading.RLock()
        self.closing = threading.Event()
        self._ticked = threading.Condition(self.lock)  # notified at each free-running period
        self._periods = 0  # free-running periods run

    def ticks(self, t: float) -> int:
        """A robot time [s] in ticks."""
        return round(t / self.tick_period)

    def welcome(self) -> dict[str, Any]:
        """The WELCOME's JSON object (``docs/protocol.md``)."""
        robot = self.robot
        with self.lock:
            return {"protocol": VERSION, "server": f"gauche_pin {__version__}",
                    "mode": self.mode, "tick_period": self.tick_period,
                    "link_period_ticks": self.period_ticks,
                    "max_advance_ticks": self.max_advance_ticks,
                    "watchdog_ticks": self.watchdog_ticks,
                    "order_latency": robot.order_latency, "lost_orders": robot.lost_orders,
                    "truth": self.offers_truth, "robot": robot.describe(),
                    "geometry": geometry_to_dict(robot.geometry),
                    "geometry_fingerprint": geometry_fingerprint(robot.geometry)}

    def sample(self) -> bytes:
        """The SAMPLE payload of the newest reading, stamped now."""
        with self.lock:
            reading = self.robot.read()
            tick = self.ticks(self.robot.time)
        return encode_sample(Sample(
            tick, self.ticks(reading.t), time.monotonic_ns(), reading.leg_length_counts,
            reading.leg_force_counts, reading.stalled, reading.slipped,
            reading.force_saturated))

    def order(self, kind: Msg, payload: bytes) -> bytes:
        """Apply a VELOCITY or POSITION payload; the ORDER_ACK payload.

        Raises:
            ProtocolError: ``"length"``, or ``"range"`` for a value beyond the
                DAC's or the ADC's range.
        """
        values = decode_order(payload)
        legs = self.robot.geometry.legs
        if kind == Msg.VELOCITY:
            check_velocity_units(values, legs)
        else:
            check_position_counts(values, legs)
        with self.lock:
            if kind == Msg.VELOCITY:
                status = self.robot.command_velocity(legs.velocity_from_units(values))
            else:
                status = self.robot.command_position(legs.lengths_from_counts(values))
            return encode_ack(self.ticks(status.t), status.dropped, self.robot.lost_orders)

    def advance(self, payload: bytes) -> bytes:
        """Apply an ADVANCE payload (lock-step); the SAMPLE payload after it.
        The robot advances a link period at a time (the same steps as one
        call: an emulator carries nothing between whole ticks), so that a
        server closing meanwhile stops it at the next period.

        Raises:
            ProtocolError: ``"mode"`` free-running, ``"range"`` beyond the
                longest ADVANCE, ``"shutdown"`` the server closed meanwhile.
        """
        ticks = decode_advance(payload)
        if self.mode != "lockstep":
            raise ProtocolError("mode", "ADVANCE in free-running mode: the robot's clock runs "
                                "by itself")
        if ticks > self.max_advance_ticks:
            raise ProtocolError("range", f"ADVANCE of {ticks} ticks is beyond the limit "
                                f"{self.max_advance_ticks} ticks "
                                f"({self.max_advance_ticks * self.tick_period:g} s)")
        with self.lock:
            while ticks > 0:
                if self.closing.is_set():
                    raise ProtocolError("shutdown", "the server is closing: the ADVANCE "
                                        f"stopped {ticks} ticks short")
                n = min(ticks, self.period_ticks)
                self.robot.advance(n * self.tick_period)
                ticks -= n
            return self.sample()

    def run_one_period(self) -> bytes:
        """Advance one link period (the free-running clock); the SAMPLE payload."""
        with self.lock:
            self.robot.advance(self.period)
            self._periods += 1
            self._ticked.notify_all()
            return self.sample()

    def truth(self, payload: bytes) -> bytes:
        """The TRUTH_REPLY payload of a TRUTH payload.

        Raises:
            ProtocolError: ``"no_truth"`` when the truth is not offered.
        """
        what = decode_truth_request(payload)
        if not self.offers_truth:
            raise ProtocolError("no_truth", "this server offers no ground truth")
        robot: Any = self.robot
        with self.lock:
            reply = ({"truth": truth_to_dict(robot.truth())} if what == 1 else
                     {"true_force_calibration": robot.true_force_calibration.to_dict()})
        return encode_json(reply)

    def stop_legs(self, clock_running: Callable[[], bool]) -> bool:
        """Order the legs to stand still (zero speeds) until the robot
        controller's queue takes the order: a stop that finds it full is
        lost, so after a lost one the robot's clock runs one link period and
        the stop is sent again, at most ⌈order_latency/link_period⌉ + 10
        times (as :meth:`Robot.stop`). Lock-step, or free-running once the
        clock has stopped (``clock_running()`` False: the server is
        closing), this advances the robot itself; free-running, it waits
        for the clock thread's next period. Whether a stop was taken."""
        # Not Robot.stop(): it advances the robot itself between tries, while
        # free-running the server's clock thread, not the session, advances it
        # (a second writer of the robot's time would run it ahead of the wall
        # clock). Here a lost stop waits for the clock's next period instead.
        robot = self.robot
        tries = math.ceil(robot.order_latency / self.period - 1e-9) + 10
        zeros = np.zeros(6)
        with self.lock:
            for _ in range(tries):
                if not robot.command_velocity(zeros).dropped:
                    return True
                if self.mode == "lockstep" or not self._wait_period(clock_running):
                    robot.advance(self.period)
        return False

    def _wait_period(self, clock_running: Callable[[], bool]) -> bool:
        """Wait (the lock held, released while waiting) until the free-running
        clock has run one more period; False if it is not running, or has
        not run one within two periods and a second of wall time."""
        start = self._periods
        deadline = time.monotonic() + 2.0 * self.period + 1.0
        while self._periods == start:
            left = deadline - time.monotonic()
            if left <= 0.0 or not clock_running():
                return False
            self._ticked.wait(min(left, self.period))
        return True


def _tick_period(robot: Robot, tick_period: float | None) -> float:
    if tick_period is None:
        from .emulator import Emulator

        if not isinstance(robot, Emulator):
            raise ConfigurationError("give the tick_period [s] of a robot that is not an "
                                     "emulator", key="tick_period")
        return float(robot.params.physics_dt)
    return as_positive(tick_period, "tick_period", "s")
