"""The robot interface: what controllers and tasks may use of a robot.

One interface serves the hardware emulator, a remote robot over a wire
protocol, and a real driver (RR-1003 §2.3: a workstation talking to the
robot's controller over a serial link or a shared VME memory). Controllers
and tasks depend on this module only; they never reach into an
implementation.

What a :class:`Robot` is, seen from the workstation:

* **sensors**: :meth:`Robot.read` returns the newest :class:`Reading`, the
  raw ADC counts of the six potentiometers and strain gauges and their
  values in SI units. Force counts are converted on the workstation with its
  calibration table, f_i = a_i·mes_i + b_i (§2.4.2): a
  :class:`ForceCalibration`, read with :attr:`Robot.force_calibration` and
  loaded with :meth:`Robot.set_force_calibration`;
* **orders**: :meth:`Robot.command_velocity` (leg speeds, integer DAC units
  on the wire) or :meth:`Robot.command_position` (leg lengths, potentiometer
  counts on the wire, tracked by the robot controller's own joint servo on
  its counts); each returns a
  :class:`CommandStatus`. An order is saturated to the jacks' limits
  (``geometry.legs``) whatever is asked;
* **time**: :meth:`Robot.advance` lets time pass (simulated, or the wall
  clock on hardware); samples come once per :attr:`Robot.link_period`;
* **life cycle**: :meth:`Robot.reset` brings the platform to rest at a pose
  by a move under position control, refused if unsafe (a real platform
  cannot be teleported; an emulator's ``restart`` can);
  :meth:`Robot.close`, also through ``with robot:``, stops the legs and
  releases the link; a lost or timed-out link raises
  :class:`~gauche_pin.errors.LinkError`.

Ground truth (the true pose and forces, the true calibration) is not part of
the interface: robots that know it (an emulator) implement the optional
:class:`~gauche_pin.hardware.truth.SupportsTruth` protocol, for tests and
logging only.

A :class:`Reading`'s arrays are read-only: a sample is shared by every caller
of :meth:`Robot.read`.
"""

from __future__ import annotations

import abc
import dataclasses
import math
from typing import Any

import numpy as np

from .._checks import as_positive, as_se3
from ..errors import ConfigurationError, RobotClosedError, UnsafeMoveError
from ..geometry import Geometry
from .calibration import ForceCalibration

__all__ = ["CommandStatus", "ForceCalibration", "Reading", "Robot"]


class _ForceWatch:
    """The leg forces watched during :meth:`Robot.reset`: a leg beyond the
    limit (or saturated) on two successive samples stops the move (a single
    bad reading is a sensor glitch, §2.4.1; two in a row are a load)."""

    def __init__(self, robot: Robot, limit: float) -> None:
        self.robot = robot
        self.limit = limit
        self.over = np.zeros(6, dtype=bool)

    def check(self, reading: Reading, when: str = "during the move") -> None:
        over = (np.abs(reading.leg_forces) > self.limit) | reading.force_saturated
        both = over & self.over
        self.over = over
        if both.any():
            leg = int(np.flatnonzero(both)[0])
            value = float(reading.leg_forces[leg])
            self.robot.stop()
            raise UnsafeMoveError(
                f"reset refused {when}: leg {leg + 1} carries {value:.4g} N on two successive "
                f"samples, beyond the move's limit ±{self.limit:.4g} N (or a saturated force "
                "reading); is the platform loaded or in contact?", "force", value, self.limit)

    def wait(self, duration: float, when: str = "during the move") -> Reading:
        """Let at least ``duration`` [s] pass, a link period at a time,
        checking every sample."""
        robot = self.robot
        end = robot.time + duration - 1e-9
        reading = robot.read()
        while robot.time < end:
            robot.advance(robot.link_period)
            reading = robot.read()
            self.check(reading, when)
        return reading


def _no_leg() -> np.ndarray:
    flags = np.zeros(6, dtype=bool)
    flags.flags.writeable = False
    return flags


@dataclasses.dataclass(frozen=True)
class Reading:
    """One sensor sample of the six legs.

    Attributes:
        t: the time the sample was taken [s].
        leg_lengths: (6,) leg lengths A_iB_i converted from the potentiometer
            counts [m].
        leg_forces: (6,) axial leg forces converted with the robot's current
            calibration f_i = a_i·mes_i + b_i (§2.4.2) [N], tension positive.
        leg_length_counts: (6,) raw potentiometer ADC counts (ints).
        leg_force_counts: (6,) raw strain-gauge ADC counts mes_i (ints).
        force_saturated: (6,) True where a force count is at an ADC limit.
        stalled: (6,) True where the jack's servo stalled at its current
            limit (97 % of the jacks' force limit, pushing further into the
            load) at any time since the previous sample.
        slipped: (6,) True where the jack's mechanical overload clutch
            slipped at the force limit since the previous sample: the jack
            then moved with the load, possibly faster than its speed limit
            and whatever was ordered. A limit the hardware enforces, not a
            commanded motion.
    """

    t: float
    leg_lengths: np.ndarray
    leg_forces: np.ndarray
    leg_length_counts: np.ndarray
    leg_force_counts: np.ndarray
    force_saturated: np.ndarray
    stalled: np.ndarray = dataclasses.field(default_factory=_no_leg)
    slipped: np.ndarray = dataclasses.field(default_factory=_no_leg)


@dataclasses.dataclass(frozen=True)
class CommandStatus:
    """What became of an order.

    Attributes:
        t: the time the order was sent [s].
        kind: ``"velocity"`` or ``"position"``.
        requested: (6,) the order as given [m/s or m].
        sent: (6,) the order as transmitted after quantisation and
            saturation [m/s or m].
        saturated: (6,) True where the order was clipped to a limit (the
            jacks' speed, or the stroke).
        dropped: True when the order will find the robot controller's queue
            full and is lost (it is never executed); see
            :attr:`Robot.lost_orders`. A robot that cannot tell reports False.
    """

    t: float
    kind: str
    requested: np.ndarray
    sent: np.ndarray
    saturated: np.ndarray
    dropped: bool = False

    @property
    def any_saturated(self) -> bool:
        """Whether any leg's order was clipped."""
        return bool(np.any(self.saturated))


class Robot(abc.ABC):
    """A main-gauche-like robot seen from the workstation (RR-1003 §2.3).

    Units: lengths [m], speeds [m/s], forces [N] (tension positive), time [s].
    Implementations: :class:`~gauche_pin.hardware.Emulator` (in process),
    :class:`~gauche_pin.hardware.RemoteRobot` (over the wire protocol of
    ``docs/protocol.md``), or a driver of real hardware.

    A subclass implements the abstract members; :meth:`reset`, :meth:`stop`,
    :meth:`close`, the context manager and :meth:`step` are built on them.
    It calls :meth:`_check_open` where a closed robot must refuse, and
    extends :meth:`_release` to free its link.
    """

    _closed: bool = False

    # -- description --------------------------------------------------------------

    @property
    @abc.abstractmethod
    def geometry(self) -> Geometry:
        """The platform's geometry, its legs' hardware in ``geometry.legs``."""

    @property
    @abc.abstractmethod
    def time(self) -> float:
        """The current time [s]."""

    @property
    @abc.abstractmethod
    def link_period(self) -> float:
        """Period of the sensor samples over the link [s]."""

    @property
    def lost_orders(self) -> int:
        """Orders lost so far because the robot controller's queue was full
        (each also reported by its :class:`CommandStatus`). A robot whose
        link cannot lose orders, or cannot tell, keeps this default, 0."""
        return 0

    @property
    def order_latency(self) -> float:
        """How late an order may execute after the reading it answers [s]:
        the link both ways and the robot controller's queue, as far as the
        robot can tell (controllers count the orders in flight over this
        time). A robot that cannot tell keeps this default, 0."""
        return 0.0

    def describe(self) -> dict[str, Any]:
        """JSON-ready metadata of the robot for run logs (an implementation
        adds its own keys, e.g. an emulator's preset and seed)."""
        return {"robot": type(self).__name__}

    # -- sensors and orders -------------------------------------------------------

    @abc.abstractmethod
    def read(self) -> Reading:
        """The most recent sensor sample that has crossed the link."""

    @abc.abstractmethod
    def command_velocity(self, rho_dot: Any) -> CommandStatus:
        """Order the six leg speeds [m/s] (velocity servo mode)."""

    @abc.abstractmethod
    def command_position(self, rho: Any) -> CommandStatus:
        """Order the six leg lengths [m] (position servo mode)."""

    @abc.abstractmethod
    def advance(self, duration: float) -> None:
        """Let ``duration`` [s] pass (simulated time, or the wall clock)."""

    @property
    @abc.abstractmethod
    def force_calibration(self) -> ForceCalibration:
        """The calibration table force counts are converted with."""

    @abc.abstractmethod
    def set_force_calibration(self, calibration: ForceCalibration) -> None:
        """Convert force counts with ``calibration`` from now on (§2.4.2)."""

    # -- built on the above -------------------------------------------------------

    def stop(self) -> CommandStatus:
        """Order every leg to stand still (zero speeds), until the robot takes
        the order: a stop that finds the robot controller's queue full is
        lost (:attr:`CommandStatus.dropped`), so after a lost one the robot's
        time runs one link period (:meth:`advance`) and the stop is sent
        again, at most ⌈order_latency/link_period⌉ + 10 times.

        Returns:
            The status of the stop that was taken.

        Raises:
            UnsafeMoveError: every stop was lost (``reason="stop_lost"``).
        """
        tries = math.ceil(self.order_latency / self.link_period - 1e-9) + 10
        for _ in range(tries):
            status = self.command_velocity(np.zeros(6))
            if not status.dropped:
                return status
            self.advance(self.link_period)
        raise UnsafeMoveError(f"the stop order was lost {tries} times in a row: the robot "
                              "controller's queue never took it", "stop_lost", tries)

    def step(self) -> Reading:
        """Advance one link period and return the newest reading."""
        self.advance(self.link_period)
        return self.read()

    def reset(self, pose: Any = None, *, tolerance: float | None = None,
              force_limit: float | None = None, speed: float | None = None,
              timeout: float = 60.0) -> Reading:
        """Bring the platform to rest at ``pose`` (default the nominal pose) by
        a move under the workstation's joint position control.

        The target leg lengths come from inverse kinematics. The move is
        refused before it starts if they leave the strokes, or if a leg
        already carries more than ``force_limit`` (the platform is then
        loaded or in contact, and moving it is not a reset). The legs then
        move along a straight line in joint space, every leg at its constant
        speed so that all arrive together (one order to start, one to stop:
        a slow link's queue is never flooded), and the move is repeated from
        the measured lengths until every one is within ``tolerance`` of its
        target on two successive samples. Each correction takes at least
        half a second, so that its end is not decided by the link's timing.
        The leg forces are watched at every sample: beyond the limit the
        legs stop.

        Why not a proportional joint servo: on the measured lengths, which
        include the dampers' deflection (§2.3), a proportional loop feeds
        the platform's lightly damped sway back into the jacks, and above a
        gain of the order of c·λ/m (c the dampers' damping, λ the share of
        k a mode sees, m the moving mass) it drives that mode unstable; the
        straight-line moves excite it only at their ends.

        Args:
            pose: the target pose (SE3 or 4×4), default
                ``geometry.nominal_pose``.
            tolerance: largest length error at the end [m]; default two
                potentiometer counts (``2·legs.length_count``).
            force_limit: largest |leg force| accepted [N]; default half the
                force sensors' range.
            speed: the largest leg speed of the move [m/s]; default half the
                jacks' limit (``legs.max_speed / 2``).
            timeout: longest duration of the move [s] (robot time).

        Returns:
            The last reading, at rest at the target.

        Raises:
            StrokeLimitError: the target is outside a leg's stroke.
            ConfigurationError: a tolerance, limit, speed or timeout ≤ 0, or
                a speed beyond the jacks'.
            UnsafeMoveError: a leg force beyond ``force_limit`` before or
                during the move (``reason="force"``), or the target not
                reached within ``timeout`` (``reason="timeout"``); the legs
                are stopped first.
        """
        self._check_open()
        g = self.geometry
        legs = g.legs
        target_pose = g.nominal_pose if pose is None else as_se3(pose)
        rho = g.leg_lengths(target_pose)
        g.check_stroke(rho)  # StrokeLimitError, before anything moves
        tol = as_positive(2.0 * legs.length_count if tolerance is None else tolerance,
                        "tolerance", "m")
        fmax = as_positive(0.5 * legs.sensor_range if force_limit is None else force_limit,
                         "force_limit", "N")
        vmax = as_positive(0.5 * legs.max_speed if speed is None else speed, "speed", "m/s")
        if vmax > legs.max_speed:
            raise ConfigurationError(f"must not exceed the jacks' {legs.max_speed:g} m/s, got "
                                     f"{vmax!r}", key="speed")
        duration = as_positive(timeout, "timeout", "s")
        watch = _ForceWatch(self, fmax)
        period = self.link_period
        settle = max(4.0 * period, self.order_latency + 2.0 * period)  # [s] after each stop
        start = self.time
        self.stop()
        watch.check(self.read(), "before the move")
        reading = watch.wait(settle, "before the move")
        close = 0
        while True:
            error = rho - reading.leg_lengths
            worst = float(np.abs(error).max())
            close = close + 1 if worst <= tol else 0
            if close >= 2:
                return reading
            if self.time - start > duration:
                self.stop()
                raise UnsafeMoveError(
                    f"reset: the legs are still {worst:.3g} m from the target after "
                    f"{duration:g} s (tolerance {tol:.3g} m); stopped", "timeout", worst, tol)
            if close:  # once within tolerance: one more sample to confirm
                reading = watch.wait(period)
                continue
            move = max(worst / vmax, 0.5)  # [s] the straight line's duration
            self.command_velocity(error / move)
            watch.wait(move)
            self.stop()
            reading = watch.wait(settle)

    # -- life cycle ---------------------------------------------------------------

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._closed

    def close(self) -> None:
        """Stop the legs and release the robot; idempotent. A closed robot
        refuses every further order with
        :class:`~gauche_pin.errors.RobotClosedError`."""
        if self._closed:
            return
        try:
            self.stop()
        finally:
            self._closed = True
            self._release()

    def _release(self) -> None:  # noqa: B027 - an optional hook
        """Free the link's resources (called once, by :meth:`close`)."""

    def _check_open(self) -> None:
        """Raise :class:`~gauche_pin.errors.RobotClosedError` once closed."""
        if self._closed:
            raise RobotClosedError(self.describe().get("robot", type(self).__name__))

    def __enter__(self) -> Robot:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: object) -> None:
        """Close; when the block raised, a failure to close (a lost link)
        does not replace that exception: it is chained to it instead."""
        if kind is None:
            self.close()
            return
        try:
            self.close()
        except Exception as failure:  # the block's exception is the one to see
            if value is not None:
                value.add_note(f"and closing the robot failed too: {failure!r}")

