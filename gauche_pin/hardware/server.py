"""A robot served over the wire protocol, on this machine only.

:class:`RobotServer` serves one :class:`~gauche_pin.hardware.interface.Robot`
(an :class:`~gauche_pin.hardware.emulator.Emulator`, or any robot; its
ground truth only if it offers it) over the protocol of
:mod:`~gauche_pin.hardware.protocol` (``docs/protocol.md``) to a
:class:`~gauche_pin.hardware.remote.RemoteRobot`: on TCP, and on any byte
stream handed to :meth:`RobotServer.serve_stream` (a serial line, a pty).

* **Security.** It listens on 127.0.0.1 only (any other bind address is
  refused) and admits a client whose HELLO (at most 1 KiB) carries the
  server's token, a random secret (``secrets``) compared in constant time
  (``hmac.compare_digest``).
* **Sessions.** Each admitted connection has its own thread; one session
  controls the robot at a time: a second HELLO meanwhile gets ERROR
  ``"busy"``. At most 8 connections may be waiting for their HELLO and 16
  served at once; a connection beyond either limit gets ERROR ``"busy"``
  from the accepting thread and is closed, without a thread of its own.
  When a session ends or breaks, the legs are stopped (a stop order that
  finds the robot controller's queue full is sent again a link period
  later on the robot's clock, up to ⌈order_latency/link_period⌉ + 10
  times), before any ERROR is sent.
* **Bad input** (a truncated or corrupted frame, a wrong token, an unknown or
  unexpected message, an order or an ADVANCE beyond its limit) gets an ERROR
  frame naming the value and the limit, and that connection is closed; the
  server goes on serving. A failure of the server's own code on one
  connection is logged once (no traceback) and answered ERROR
  ``"internal"``; it, too, closes only that connection.
* **Timeouts.** Every write to a client must complete within
  ``send_timeout``; past it (a client that stops reading) the connection is
  broken: its legs are stopped and its session ends.
* **Modes.** ``"lockstep"``: the robot advances only on ADVANCE, whose reply
  is the newest sample, so a remote run repeats an in-process run with the
  same seed bit for bit; a client may think as long as it likes between
  frames. ``"free"``: a clock thread advances the robot one link period per
  link period of the wall clock (``time.monotonic``) and pushes a SAMPLE to
  the session each time; orders apply when they arrive. A **watchdog**
  stops the legs when no frame has come from the session's client for
  ``watchdog_periods`` link periods of the wall clock (announced in the
  WELCOME as ``watchdog_ticks``), then answers ERROR ``"watchdog"`` and
  closes the connection (the robot is free for the next session).
* **Closing** (:meth:`RobotServer.close`): new connections are refused, a
  long ADVANCE stops at its next link period, the sessions end (their legs
  stopped while the free-running clock still runs), the clock stops, and,
  when the server owns the robot (``owns_robot``), the robot is closed under
  its lock once no session uses it.

The server converts nothing to SI: the robot side,
:class:`~gauche_pin.hardware.served.ServedRobot`, sends the robot's counts
and hands it the orders received in DAC units and potentiometer counts.
"""

from __future__ import annotations

import hmac
import logging
import secrets
import select
import socket
import threading
import time
from collections.abc import Callable
from typing import Literal

from .._checks import as_positive
from ..errors import ConfigurationError, GauchePinError, ProtocolError
from .interface import Robot
from .protocol import (
    VERSION,
    Frame,
    Msg,
    decode_json,
    encode_error,
    encode_frame,
    encode_json,
)
from .served import ServedRobot
from .session import Session
from .streams import ByteStream, SocketStream, read_frame

__all__ = ["MAX_CONNECTIONS", "MAX_HELLO", "MAX_PENDING", "MODES", "RobotServer"]

MODES = ("lockstep", "free")
"""The server's modes (see the module docstring)."""
MAX_CONNECTIONS = 16
"""The most connections served at once."""
MAX_PENDING = 8
"""The most connections served at once that have not yet said their HELLO."""
MAX_HELLO = 1024
"""The longest HELLO payload accepted [bytes]."""

_LOG = logging.getLogger(__name__)
_ACCEPT_BACKOFF = 0.1  # [s] after a failed accept (EMFILE, ECONNABORTED, ...)
_JOIN_TIME = 10.0  # [s] how long close() waits for the connections, all together


class RobotServer:
    """Serve ``robot`` on 127.0.0.1 (see the module docstring).

    Args:
        robot: the robot served.
        mode: ``"lockstep"`` or ``"free"``.
        host: must be ``"127.0.0.1"``.
        port: the TCP port; 0 lets the system choose (see :attr:`address`).
        token: the clients' secret; default a random 128-bit hex string.
        tick_period: the robot clock's tick [s]; default an emulator's
            ``physics_dt`` (required for another robot).
        truth: offer the robot's ground truth when it has one.
        frame_timeout: how long a started frame may take to arrive [s].
        hello_timeout: how long a new connection may take to say HELLO [s].
        send_timeout: how long a frame may take to be written to a client
            [s]; past it the connection is broken (its legs stopped).
        max_advance: the longest ADVANCE accepted [s] (announced; a client
            splits longer ones).
        watchdog_periods: free-running, how many link periods a session's
            client may stay silent before the watchdog stops its legs.
        owns_robot: close the robot when the server closes (under its lock,
            once the sessions have ended).

    Attributes:
        served: the robot side (:class:`~gauche_pin.hardware.served.ServedRobot`).
        sessions: sessions opened so far.
        watchdog_stops: sessions whose legs the watchdog stopped.
        overruns: free-running periods the robot's clock fell behind the
            wall clock by more than a period.

    Raises:
        ConfigurationError: a bad argument, or the port cannot be bound
            (key ``"port"``).
    """

    def __init__(self, robot: Robot, *, mode: Literal["lockstep", "free"] = "lockstep",
                 host: str = "127.0.0.1", port: int = 0, token: str | None = None,
                 tick_period: float | None = None, truth: bool = True,
                 frame_timeout: float = 2.0, hello_timeout: float = 5.0,
                 send_timeout: float = 2.0, max_advance: float = 60.0,
                 watchdog_periods: int = 32, owns_robot: bool = False) -> None:
        if mode not in MODES:
            raise ConfigurationError(f"mode must be one of {MODES}, got {mode!r}", key="mode")
        if host != "127.0.0.1":
            raise ConfigurationError(f"the robot is served on this machine only: host must be "
                                     f"'127.0.0.1', got {host!r}", key="host")
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise ConfigurationError(f"port must be an integer in [0, 65535], got {port!r}",
                                     key="port")
        if token is not None and (not isinstance(token, str) or len(token) < 8):
            raise ConfigurationError("token must be a string of at least 8 characters",
                                     key="token")
        self.frame_timeout = as_positive(frame_timeout, "frame_timeout", "s")
        self.hello_timeout = as_positive(hello_timeout, "hello_timeout", "s")
        self.send_timeout = as_positive(send_timeout, "send_timeout", "s")
        self.served = ServedRobot(robot, mode, tick_period, truth,
                                  as_positive(max_advance, "max_advance", "s"), watchdog_periods)
        self.robot = robot
        self.mode = mode
        self.owns_robot = bool(owns_robot)
        self.token = secrets.token_hex(16) if token is None else token
        self.overruns = 0
        self.sessions = 0
        self.watchdog_stops = 0
        self._lock = threading.Lock()
        self._session: Session | None = None
        self._connections = 0
        self._pending = 0  # connections that have not said their HELLO yet
        self._live: set[Session] = set()  # every connection's, in session or not
        self._failure: str | None = None
        self._closing = threading.Event()  # no new connection; sessions end
        self._stopping = threading.Event()  # the free-running clock stops
        self._clock_running = False
        self._closed = False
        self._accepter: threading.Thread | None = None
        self._clock: threading.Thread | None = None
        self._threads: list[threading.Thread] = []  # the connections'
        self._busy_frame = encode_frame(Msg.ERROR, 0, encode_error(
            "busy", f"too many connections (at most {MAX_PENDING} before their HELLO, "
            f"{MAX_CONNECTIONS} in all)"))
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._listener.bind((host, port))
            self._listener.listen(8)
        except OSError as exc:
            self._listener.close()
            raise ConfigurationError(f"cannot listen on {host}:{port}: {exc.strerror or exc}",
                                     key="port") from exc
        self.port = int(self._listener.getsockname()[1])
        self._started = False

    @property
    def address(self) -> str:
        """``"tcp://127.0.0.1:PORT"``, what a RemoteRobot connects to."""
        return f"tcp://127.0.0.1:{self.port}"

    # -- life cycle ----------------------------------------------------------------

    def start(self) -> RobotServer:
        """Start accepting connections (and, free-running, the clock)."""
        if not self._started and not self._closing.is_set():
            self._started = True
            self._accepter = self._thread(self._accept, "accept")
            if self.mode == "free":
                self._clock_running = True
                self._clock = self._thread(self._run_clock, "clock")
        return self

    def close(self) -> None:
        """Stop serving (see the module docstring); idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        self._closing.set()  # from now on, _admit refuses
        self.served.closing.set()
        with self._lock:
            live, threads = list(self._live), list(self._threads)
        for session in live:  # first: their legs stop at once
            session.end()
        if self._accepter is not None:
            self._accepter.join()
        self._listener.close()
        deadline = time.monotonic() + _JOIN_TIME
        for thread in threads:
            thread.join(timeout=max(deadline - time.monotonic(), 0.0))
        stuck = [t.name for t in threads if t.is_alive()]
        if stuck:
            _LOG.error("connections still running after %g s: %s", _JOIN_TIME, stuck)
        self._stopping.set()
        if self._clock is not None:
            self._clock.join()
        if self.owns_robot:
            self._close_robot()

    def _close_robot(self) -> None:
        if not self.served.lock.acquire(timeout=_JOIN_TIME):
            _LOG.error("the robot is still in use after %g s: not closed", _JOIN_TIME)
            return
        try:
            self.robot.close()
        except Exception as exc:  # closing stops the legs: report, never raise from close
            _LOG.error("closing the robot failed: %s: %s", type(exc).__name__, exc)
        finally:
            self.served.lock.release()

    def __enter__(self) -> RobotServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _thread(self, target: Callable[..., None], name: str, *args: object
                ) -> threading.Thread:
        thread = threading.Thread(target=target, args=args, name=f"robot-server-{name}",
                                  daemon=True)
        thread.start()
        return thread

    # -- admitting connections -------------------------------------------------------

    def _accept(self) -> None:
        failure = None
        while not self._closing.is_set():
            try:
                if not select.select([self._listener], [], [], 0.2)[0]:
                    continue
                sock, peer = self._listener.accept()
            except (OSError, ValueError) as exc:  # EMFILE, ECONNABORTED, ...: transient
                if self._closing.is_set():
                    return
                if str(exc) != failure:  # once per kind of failure, not per retry
                    failure = str(exc)
                    _LOG.warning("accepting a connection failed (%s); retrying", exc)
                self._closing.wait(_ACCEPT_BACKOFF)
                continue
            failure = None
            try:
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            except OSError:
                pass  # reset already: the first read will tell
            self._admit(SocketStream(sock, f"tcp://{peer[0]}:{peer[1]}"))

    def serve_stream(self, stream: ByteStream) -> None:
        """Serve one connection over an open byte stream (a serial line or a
        pty, :class:`~gauche_pin.hardware.streams.FdStream`), in a thread of
        its own, as a TCP connection (HELLO with the token first); the
        server closes the stream when the connection ends. Counted against
        the connection limits like any other."""
        if self._closing.is_set():
            stream.close()
            return
        self._admit(stream)

    def _admit(self, stream: ByteStream) -> None:
        """Serve ``stream`` in a new thread, or, beyond the connection limits
        or once closing, refuse it here (ERROR ``"busy"``) without one."""
        with self._lock:
            admitted = (not self._closing.is_set() and self._connections < MAX_CONNECTIONS
                        and self._pending < MAX_PENDING)
            if admitted:
                self._connections += 1
                self._pending += 1
                session = Session(stream, self.send_timeout)
                self._live.add(session)
                self._threads = [t for t in self._threads if t.is_alive()]
                name = getattr(stream, "name", "stream")
                thread = threading.Thread(target=self._serve_connection, args=(session,),
                                          name=f"robot-server-{name}", daemon=True)
                self._threads.append(thread)
        if admitted:
            thread.start()
            return
        _LOG.info("refusing a connection: too many (%d, %d before their HELLO)",
                  self._connections, self._pending)
        try:
            stream.write(self._busy_frame, 0.0)  # fits an empty socket buffer: no wait
            for _ in range(16):  # drop what already came, so that close sends no reset
                if not stream.read(4096, 0.0):
                    break
        except (OSError, TimeoutError):
            pass
        finally:
            stream.shutdown()
            stream.close()

    # -- one connection --------------------------------------------------------------

    def _serve_connection(self, session: Session) -> None:
        error: tuple[str, str] | None = None
        try:
            self._converse(session)
        except ProtocolError as exc:
            _LOG.info("closing a connection: %s", exc)
            error = (exc.code, exc.detail)  # type: ignore[attr-defined]  # set by its data
        except GauchePinError as exc:  # the robot refused or failed
            _LOG.warning("the robot failed: %s", exc)
            error = ("robot", f"{type(exc).__name__}: {exc}")
        except OSError as exc:  # broken, or a write past the send timeout
            _LOG.info("a connection broke: %s", exc or type(exc).__name__)
        except Exception as exc:  # the server's own failure: this connection only
            _LOG.error("internal error on a connection, which is closed: %s: %s",
                       type(exc).__name__, exc)
            _LOG.debug("the internal error's traceback", exc_info=True)
            error = ("internal", f"the server failed ({type(exc).__name__}); the "
                     "connection is closed")
        finally:
            try:
                if self._session is session:
                    self._close_session(session)  # the legs stop before any ERROR
                if error is not None:
                    session.refuse(*error)
                session.close()
            except Exception as exc:  # never a traceback from a connection thread
                _LOG.error("closing a connection failed: %s: %s", type(exc).__name__, exc)
            finally:
                with self._lock:
                    self._connections -= 1
                    if not session.authenticated:
                        self._pending -= 1
                    self._live.discard(session)

    def _converse(self, session: Session) -> None:
        """The handshake, then the session's requests (raises what ends it)."""
        if self._closing.is_set():
            return
        try:
            frame = read_frame(session.stream, idle_timeout=self.hello_timeout,
                               frame_timeout=self.frame_timeout, max_payload=MAX_HELLO)
        except TimeoutError:
            raise ProtocolError("timeout", f"no HELLO within {self.hello_timeout:g} s"
                                ) from None
        if frame is None:
            return
        session.seq = frame.seq
        self._check_hello(frame)
        with self._lock:
            session.authenticated = True
            self._pending -= 1
        self._open(session)
        session.send(Msg.WELCOME, frame.seq, encode_json(self.served.welcome()))
        if self.mode == "free":
            session.start_pushing()
        self._serve_session(session)

    def _check_hello(self, frame: Frame) -> None:
        if frame.kind != Msg.HELLO:
            raise ProtocolError("unexpected", f"expected HELLO first, got {frame.kind.name}")
        _check_seq(frame)
        hello = decode_json(frame.payload)
        version, token = hello.get("protocol"), hello.get("token")
        if version != VERSION:
            raise ProtocolError("version", f"the client speaks protocol {version!r}, the "
                                f"server {VERSION}")
        if not isinstance(token, str) or not hmac.compare_digest(
                token.encode("utf-8"), self.token.encode("utf-8")):
            raise ProtocolError("token", "wrong or missing token")

    def _open(self, session: Session) -> None:
        with self._lock:
            if self._failure is not None:
                raise ProtocolError("robot", f"the robot failed: {self._failure}")
            if self._closing.is_set():
                raise ProtocolError("shutdown", "the server is closing")
            if self._session is not None:
                raise ProtocolError("busy", "another session controls the robot")
            self._session = session
            self.sessions += 1
        _LOG.info("session %d opened (%s mode)", self.sessions, self.mode)

    @property
    def active(self) -> bool:
        """Whether a session controls the robot (False again once a session
        has ended and its legs are stopped)."""
        return self._session is not None

    def _close_session(self, session: Session) -> None:
        """Stop the legs, then end the session's control of the robot."""
        try:
            if self.served.stop_legs(lambda: self._clock_running):
                _LOG.info("session ended; the legs are stopped")
            else:
                _LOG.error("session ended, but every stop order found the robot's queue "
                           "full")
        except Exception as exc:
            _LOG.error("could not stop the legs after a session: %s: %s",
                       type(exc).__name__, exc)
        finally:
            with self._lock:
                if self._session is session:
                    self._session = None

    def _serve_session(self, session: Session) -> None:
        served = self.served
        idle = served.watchdog if self.mode == "free" else None
        while True:
            session.seq = 0
            try:
                frame = read_frame(session.stream, idle_timeout=idle,
                                   frame_timeout=self.frame_timeout)
            except TimeoutError:
                self.watchdog_stops += 1
                _LOG.warning("watchdog: no frame from the client for %g s; stopping the legs",
                             idle)
                raise ProtocolError("watchdog", f"no frame from the client for {idle:g} s "
                                    f"({served.watchdog_ticks // served.period_ticks} link "
                                    "periods): the legs are stopped and the session "
                                    "ends") from None
            if frame is None:
                return  # the client went away without BYE
            session.seq, kind = frame.seq, frame.kind
            _check_seq(frame)
            if kind in (Msg.READ, Msg.BYE) and frame.payload:
                raise ProtocolError("length", f"a {kind.name} payload is empty, got "
                                    f"{len(frame.payload)} bytes")
            if kind == Msg.BYE:
                session.send(Msg.BYE, frame.seq)
                return
            if kind == Msg.READ:
                session.send(Msg.SAMPLE, frame.seq, served.sample())
            elif kind in (Msg.VELOCITY, Msg.POSITION):
                session.send(Msg.ORDER_ACK, frame.seq, served.order(kind, frame.payload))
            elif kind == Msg.ADVANCE:
                session.send(Msg.SAMPLE, frame.seq, served.advance(frame.payload))
            elif kind == Msg.TRUTH:
                session.send(Msg.TRUTH_REPLY, frame.seq, served.truth(frame.payload))
            else:
                raise ProtocolError("unexpected", f"{kind.name} is not a request of a session")

    # -- free-running ----------------------------------------------------------------

    def _run_clock(self) -> None:
        """Advance the robot by one link period per link period of wall time
        (``time.monotonic``) and push the newest sample to the session."""
        try:
            self._tick_wall_clock()
        finally:
            self._clock_running = False

    def _tick_wall_clock(self) -> None:
        period = self.served.period
        due = time.monotonic()
        while not self._stopping.is_set():
            try:
                payload = self.served.run_one_period()
            except Exception as exc:  # the robot failed (or the server's code did)
                _LOG.error("the robot failed; its clock stops: %s: %s",
                           type(exc).__name__, exc)
                with self._lock:
                    self._failure = f"{type(exc).__name__}: {exc}"
                    session = self._session
                if session is not None:
                    session.refuse("robot", self._failure)
                    session.end()
                return
            with self._lock:
                session = self._session
            if session is not None:
                session.offer(encode_frame(Msg.SAMPLE, 0, payload))
            due += period
            late = time.monotonic() - due
            if late > period:  # behind the wall clock: carry on from now, no burst
                self.overruns += 1
                due = time.monotonic()
            elif late < 0.0:
                self._stopping.wait(-late)


def _check_seq(frame: Frame) -> None:
    if frame.seq == 0:
        raise ProtocolError("unexpected", f"{frame.kind.name} with sequence number 0: "
                            "requests are numbered from 1 (0 numbers the server's own "
                            "frames)")
