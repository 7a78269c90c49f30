"""A robot over the wire protocol: :class:`RemoteRobot`.

:class:`RemoteRobot` implements :class:`~gauche_pin.hardware.interface.Robot`
and the ground-truth protocol :class:`~gauche_pin.hardware.truth.SupportsTruth`
(its truth is there when its server offers it: :attr:`RemoteRobot.has_truth`,
:func:`~gauche_pin.hardware.truth.truth_of`) over the protocol of
``docs/protocol.md``, e.g. against ``gauche-pin serve``
(:class:`~gauche_pin.hardware.server.RobotServer`), on a TCP connection
(``"tcp://HOST:PORT"``), a serial line or a pty (``"serial:PATH"``), or any
open :class:`~gauche_pin.hardware.streams.ByteStream`. The wire carries
integers; the workstation converts them, as the report's did (§2.3-2.4):

* lengths: ``legs.lengths_from_counts(counts)`` [m];
* forces: the workstation's own calibration table (:class:`ForceCalibration`,
  nominal until :meth:`RemoteRobot.set_force_calibration` loads one; the
  table is local, nothing is sent), f = gains·counts + offsets [N]. A
  sample is converted with the table loaded when it is read, as the
  emulator converts its samples;
* force saturation: a count at an ADC limit (or the robot's own flag);
* time: ticks × the tick period announced in the WELCOME [s];
* velocity orders: ``legs.velocity_units`` (saturated to ±max_speed, then
  rounded to DAC units); position orders: ``legs.length_counts``
  (potentiometer counts, clipped to the stroke).

**Lock-step** (the server's choice): the robot advances only when
:meth:`RemoteRobot.advance` sends ADVANCE, with the same tick arithmetic as
the emulator's ``advance`` (whole ticks, the remainder carried:
:class:`~gauche_pin.hardware.clock.StepClock`), so that a run repeats an
in-process run of an
emulator with the same seed bit for bit -- with the presets that quantise
what the wire carries (``shared_memory``, ``serial_link``). The ``ideal``
preset reports exact lengths and forces and sends exact speeds in process,
while the wire always carries counts and DAC units: there a reading differs
from the emulator's own by up to half a count (30 µm, 0.07 N) and an order
by up to half a DAC unit (4.9 µm/s), so the two runs drift apart.

**Free-running**: the robot's clock runs by itself and a SAMPLE arrives
every link period; :meth:`RemoteRobot.advance` waits until the robot's
clock has passed the duration, and :meth:`RemoteRobot.describe` reports
the measured link latency (order round trips and sample ages at arrival,
median and 95th percentile [ms], on the system-wide monotonic clock: both
ends must be on one machine for the sample ages). The server's watchdog
stops the legs of a client silent for ``watchdog_ticks`` (its WELCOME):
the robot keeps its link alive by itself (:mod:`~gauche_pin.hardware.link`)
as long as the workstation calls it at least once per watchdog time while
its legs may move (a long :meth:`~RemoteRobot.advance` counts as calls
throughout); otherwise the server stops the legs, and every later call
raises ``LinkError(reason="watchdog")``.

A reply that does not come in time (the link's ``timeout``; an ADVANCE's
grows with its ticks) raises :class:`~gauche_pin.errors.LinkTimeoutError`
and ends the link: every later call raises ``LinkError(reason="timeout")``
(the server, seeing the connection end, stops the legs).

A RemoteRobot that is garbage-collected unclosed says BYE (when its link
still works) and closes its connection, so that the server stops its legs
and frees the session; :meth:`RemoteRobot.close` (or ``with``) is the way.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import weakref
from typing import Any

import numpy as np

from .._checks import as_array, as_positive
from ..errors import (
    ConfigurationError,
    LinkError,
    LinkTimeoutError,
    TruthUnavailableError,
)
from ..errors import ProtocolError as _ProtocolError
from ..geometry import Geometry
from .clock import StepClock, seconds
from .descriptions import geometry_fingerprint, geometry_from_dict, truth_from_dict
from .interface import CommandStatus, ForceCalibration, Reading, Robot
from .link import ClientLink, LatencyStats, check_address, open_address
from .protocol import (
    VERSION,
    Msg,
    Sample,
    decode_ack,
    decode_json,
    encode_advance,
    encode_json,
    encode_order,
    encode_truth_request,
)
from .streams import ByteStream
from .truth import SupportsTruth, TruthState

__all__ = ["RemoteRobot"]

_WELCOME_KEYS = frozenset({
    "protocol", "server", "mode", "tick_period", "link_period_ticks", "max_advance_ticks",
    "watchdog_ticks", "order_latency", "lost_orders", "truth", "robot", "geometry",
    "geometry_fingerprint"})


def _weak_sample_callback(robot: RemoteRobot) -> Any:
    """The robot's ``_on_sample`` through a weak reference, so that the
    link's receiver thread does not keep a forgotten robot alive."""
    ref = weakref.ref(robot)

    def on_sample(sample: Sample, arrival_ns: int, seq: int) -> None:
        target = ref()
        if target is not None:
            target._on_sample(sample, arrival_ns, seq)

    return on_sample


def _abandon(link: ClientLink) -> None:
    """A RemoteRobot collected (or left at exit) unclosed: say BYE if the link
    still works, and close it (the server then stops the legs)."""
    link.close(bye=True)


class RemoteRobot(Robot, SupportsTruth):
    """A robot served over the wire protocol (see the module docstring).

    Args:
        address: ``"tcp://HOST:PORT"``, ``"serial:PATH"`` (a serial device
            or a pty, opened raw), or an open
            :class:`~gauche_pin.hardware.streams.ByteStream` (e.g. an
            :class:`~gauche_pin.hardware.streams.FdStream`), which the robot
            then owns and closes.
        token: the server's secret (``gauche-pin serve`` prints it).
        timeout: how long a reply may take [s] (an ADVANCE's, plus its
            ticks' duration; in free-running mode, a sample beyond the
            duration of an :meth:`advance`), and a write.
        geometry: the workstation's geometry, checked against the robot's;
            None: the robot's own, rebuilt from its WELCOME.

    Raises:
        ConfigurationError: a malformed address, token or timeout.
        NonFiniteError, InputShapeError: a timeout that is not a finite
            number.
        LinkError: the connection is refused (``reason="refused"``), the
            token is wrong (``"token"``), another session controls the robot
            (``"busy"``), the geometries differ (``"geometry"``), or the
            WELCOME is malformed (its protocol code).
        LinkTimeoutError: no answer within ``timeout``.
    """

    def __init__(self, address: str | ByteStream, token: str, timeout: float = 5.0, *,
                 geometry: Geometry | None = None) -> None:
        stream = address if isinstance(address, ByteStream) else None
        if stream is None:
            check_address(address)
        if not isinstance(token, str) or not token:
            raise ConfigurationError("token must be a non-empty string", key="token")
        self._timeout = as_positive(timeout, "timeout", "s")
        self.address: str = (str(getattr(stream, "name", type(stream).__name__))
                             if stream is not None else str(address))
        self._state = threading.Lock()
        self._geometry: Geometry | None = None
        self._table: ForceCalibration | None = None  # the workstation's
        self._reading_table: ForceCalibration | None = None  # the newest reading's
        self._tick = 0
        self._reading: Reading | None = None
        self._lost = 0
        self._round_trips = LatencyStats()
        self._sample_ages = LatencyStats()
        if stream is None:
            stream = open_address(str(address), self._timeout)
        self._link = ClientLink(stream, self.address, self._timeout,
                                _weak_sample_callback(self))
        self._finalizer = weakref.finalize(self, _abandon, self._link)
        try:
            frame, _ = self._link.request(Msg.HELLO, encode_json(
                {"protocol": VERSION, "token": token}), Msg.WELCOME)
            self._welcome(decode_json(frame.payload), geometry)
            self._link.request(Msg.READ, b"", Msg.SAMPLE)
        except _ProtocolError as exc:
            self._drop_link()
            code, detail = exc.code, exc.detail  # type: ignore[attr-defined]  # set by its data
            raise LinkError(f"a bad WELCOME: {detail}", self.address, code) from exc
        except BaseException:
            self._drop_link()
            raise

    def _welcome(self, w: dict[str, Any], geometry: Geometry | None) -> None:
        keys = _WELCOME_KEYS
        if set(w) != keys:
            raise _ProtocolError("json", f"a WELCOME has the keys {sorted(keys)}, got "
                                 f"{sorted(w)}")
        ints = [w[k] for k in ("link_period_ticks", "max_advance_ticks", "lost_orders",
                               "watchdog_ticks")]
        floats = [w["tick_period"], w["order_latency"]]
        if (w["protocol"] != VERSION or w["mode"] not in ("lockstep", "free")
                or not all(isinstance(i, int) and not isinstance(i, bool) and i >= 0
                           for i in ints) or ints[0] < 1 or ints[1] < 1
                or not all(isinstance(x, int | float) and math.isfinite(x) and x >= 0.0
                           for x in floats) or not w["tick_period"] > 0.0
                or not isinstance(w["truth"], bool) or not isinstance(w["robot"], dict)):
            raise _ProtocolError("json", f"a WELCOME with bad values: "
                                 f"{ {k: w[k] for k in sorted(keys - {'geometry'})} }")
        robot_geometry = geometry_from_dict(w["geometry"])
        if geometry_fingerprint(robot_geometry) != w["geometry_fingerprint"]:
            raise _ProtocolError("geometry", "the geometry rebuilt from the WELCOME does not "
                                 "match its fingerprint")
        if geometry is not None and geometry_fingerprint(geometry) != w["geometry_fingerprint"]:
            raise _ProtocolError("geometry", f"the robot's geometry ({robot_geometry!r}) is "
                                 f"not the workstation's ({geometry!r})")
        self.mode: str = w["mode"]
        self._tick_period = float(w["tick_period"])
        self._clock = StepClock(self._tick_period)
        self._period_ticks: int = ints[0]
        self._max_advance: int = ints[1]
        self._lost = ints[2]
        self._watchdog = ints[3] * self._tick_period  # [s] (0: none)
        if self._watchdog > 0.0:
            self._link.watch(self._watchdog)
        self._order_latency = float(w["order_latency"])
        self._has_truth: bool = w["truth"]
        self._server: dict[str, Any] = w["robot"]
        self._table = ForceCalibration.nominal(robot_geometry.legs)
        self._geometry = robot_geometry if geometry is None else geometry

    # -- samples --------------------------------------------------------------------

    def _on_sample(self, s: Sample, arrival_ns: int, seq: int) -> None:
        """Convert a SAMPLE to a Reading (the receiver thread)."""
        if self._geometry is None or self._table is None:
            return  # before the WELCOME: a server would not send one
        legs = self._geometry.legs
        lo, hi = legs.force_count_range
        counts = s.force_counts
        table = self._table
        arrays = (legs.lengths_from_counts(s.length_counts),
                  table.convert(counts.astype(float)), s.length_counts, counts,
                  (counts <= lo) | (counts >= hi) | s.saturated, s.stalled, s.slipped)
        for array in arrays:
            array.flags.writeable = False
        reading = Reading(s.sample_tick * self._tick_period, *arrays)
        with self._state:
            if s.tick >= self._tick or self._reading is None:
                self._tick, self._reading, self._reading_table = s.tick, reading, table
        if seq == 0:
            self._sample_ages.add(arrival_ns - s.sent_ns)

    # -- Robot interface ------------------------------------------------------------

    @property
    def geometry(self) -> Geometry:
        return self._geometry  # type: ignore[return-value]

    @property
    def time(self) -> float:
        """The robot's clock in the newest sample [s]."""
        return self._tick * self._tick_period

    @property
    def link_period(self) -> float:
        return self._period_ticks * self._tick_period

    @property
    def lost_orders(self) -> int:
        return self._lost

    @property
    def order_latency(self) -> float:
        return self._order_latency

    @property
    def watchdog(self) -> float:
        """The server's watchdog time [s] (0: none, lock-step)."""
        return self._watchdog

    def describe(self) -> dict[str, Any]:
        out: dict[str, Any] = {"robot": "remote", "address": self.address, "mode": self.mode,
                               "server": self._server}
        if self.mode == "free":
            out["link_latency_ms"] = {"order_round_trip": self._round_trips.summary(),
                                      "sample_age": self._sample_ages.summary()}
        return out

    def read(self) -> Reading:
        """The newest sample, its force counts converted with the table
        loaded now."""
        self._check_open()
        self._link.touch()
        self._link.raise_failure()
        with self._state:
            reading, table = self._reading, self._table
            if reading is not None and table is not self._reading_table:
                forces = table.convert(reading.leg_force_counts.astype(float))  # type: ignore[union-attr]
                forces.flags.writeable = False
                reading = self._reading = dataclasses.replace(reading, leg_forces=forces)
                self._reading_table = table
        return reading  # type: ignore[return-value]

    def command_velocity(self, rho_dot: Any) -> CommandStatus:
        self._check_open()
        v = as_array(rho_dot, "rho_dot", (6,))
        legs = self.geometry.legs
        units, saturated = legs.velocity_units(v)
        return self._order(Msg.VELOCITY, units, v, legs.velocity_from_units(units), saturated)

    def command_position(self, rho: Any) -> CommandStatus:
        self._check_open()
        r = as_array(rho, "rho", (6,))
        legs = self.geometry.legs
        lo, hi = legs.stroke
        counts = legs.length_counts(r)
        return self._order(Msg.POSITION, counts, r, legs.lengths_from_counts(counts),
                           (r < lo) | (r > hi))

    def _order(self, kind: Msg, values: np.ndarray, requested: np.ndarray, sent: np.ndarray,
               saturated: np.ndarray) -> CommandStatus:
        frame, round_trip = self._link.request(kind, encode_order(values), Msg.ORDER_ACK)
        tick, dropped, self._lost = self._decoded(decode_ack, frame.payload)
        if not dropped:  # the legs will do what this order says (for the keep-alive)
            self._link.moving = kind != Msg.VELOCITY or bool(np.any(values))
        if self.mode == "free":
            self._round_trips.add(round_trip)
        return CommandStatus(t=tick * self._tick_period, kind=kind.name.lower(),
                             requested=requested.copy(), sent=sent, saturated=saturated,
                             dropped=dropped)

    def advance(self, duration: float) -> None:
        """Let ``duration`` [s] pass on the robot: its whole ticks, the
        remainder carried into the next call as an emulator carries it
        (:class:`~.clock.StepClock`); lock-step, by ADVANCE (each at most
        ``max_advance_ticks``, waited for the link's timeout plus its ticks'
        duration: an emulator runs faster than real time); free-running, by
        waiting for a sample at or past that time.

        Raises:
            ConfigurationError: not a number, or negative.
            NonFiniteError: NaN or infinite.
            LinkError: the link failed.
            LinkTimeoutError: no reply to an ADVANCE in time, or no sample
                within the duration plus the timeout (free-running); a lost
                ADVANCE reply ends the link (later calls: ``LinkError``,
                reason ``"timeout"``), since the robot's clock is then
                unknown.
        """
        self._check_open()
        self._link.touch()
        d = seconds(duration)
        dt = self._tick_period
        target = self._tick + self._clock.steps(d)
        if self.mode == "free":
            if not self._link.wait_until(lambda: self._tick >= target, d + self._timeout):
                raise LinkTimeoutError(f"the robot's clock did not reach {target * dt:.6g} s",
                                       self.address, d + self._timeout)
            return
        while self._tick < target:
            before = self._tick
            n = min(target - before, self._max_advance)
            self._link.request(Msg.ADVANCE, encode_advance(n), Msg.SAMPLE,
                               timeout=self._timeout + n * dt)
            if self._tick != before + n:
                raise LinkError(f"ADVANCE of {n} ticks from tick {before} answered at tick "
                                f"{self._tick}", self.address, "protocol")

    @property
    def force_calibration(self) -> ForceCalibration:
        return self._table  # type: ignore[return-value]

    def set_force_calibration(self, calibration: ForceCalibration) -> None:
        """Convert force counts with ``calibration`` from now on, the newest
        sample included (the workstation's table: nothing is sent)."""
        self._check_open()
        if not isinstance(calibration, ForceCalibration):
            raise ConfigurationError(f"calibration must be a ForceCalibration, got "
                                     f"{calibration!r}", key="calibration")
        with self._state:
            self._table = calibration

    # -- ground truth ---------------------------------------------------------------

    @property
    def has_truth(self) -> bool:
        """Whether the server offers the robot's ground truth."""
        return self._has_truth

    def truth(self) -> TruthState:
        """The robot's true state now (over the truth channel).

        Raises:
            TruthUnavailableError: the server offers none.
        """
        return self._decoded(truth_from_dict, self._truth(1, "truth"))

    @property
    def true_force_calibration(self) -> ForceCalibration:
        """The force sensors' true coefficients (over the truth channel).

        Raises:
            TruthUnavailableError: the server offers none (an AttributeError;
                a RemoteRobot is always a SupportsTruth, so check
                :attr:`has_truth`, or use
                :func:`~gauche_pin.hardware.truth.truth_of`).
        """
        return self._decoded(ForceCalibration.from_dict,
                             self._truth(2, "true_force_calibration"))

    def _truth(self, what: int, key: str) -> Any:
        self._check_open()
        self._link.touch()
        if not self._has_truth:
            raise TruthUnavailableError(self.address, key)
        frame, _ = self._link.request(Msg.TRUTH, encode_truth_request(what), Msg.TRUTH_REPLY)
        reply = self._decoded(decode_json, frame.payload)
        if set(reply) != {key}:
            raise LinkError(f"a TRUTH reply has the key {key!r}, got {sorted(reply)}",
                            self.address, "protocol")
        return reply[key]

    def _decoded(self, decode: Any, data: Any) -> Any:
        try:
            return decode(data)
        except (_ProtocolError, ConfigurationError) as exc:
            raise LinkError(f"a bad reply from the robot: {exc}", self.address,
                            "protocol") from exc

    # -- life cycle -----------------------------------------------------------------

    def close(self) -> None:
        """Stop the legs, say BYE and close the connection; idempotent. On a
        link already lost nothing can be sent: the server stops the legs of a
        broken session itself."""
        if self._closed:
            return
        if self._link.failed:
            self._closed = True
            self._release()
            return
        super().close()

    def _release(self) -> None:
        try:
            if not self._link.failed:
                self._link.request(Msg.BYE, b"", Msg.BYE, timeout=min(self._timeout, 2.0))
        except LinkError:
            pass
        finally:
            self._drop_link()

    def _drop_link(self) -> None:
        self._finalizer.detach()
        self._link.close()
