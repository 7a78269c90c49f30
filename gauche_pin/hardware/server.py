"""A robot served over the wire protocol, on this machine only.

:class:`RobotServer` serves one :class:`~gauche_pin.hardware.interface.Robot`
(an :class:`~gauche_pin.hardware.emulator.Emulator`, or any robot; its
ground truth only if it offers it) over the protocol of
:mod:`~gauche_pin.hardware.protocol` (``docs/protocol.md``) to a
:class:`~gauche_pin.hardware.remote.RemoteRobot`.

* **Security.** It listens on 127.0.0.1 only (any other bind address is
  refused) and admits a client whose HELLO carries the server's token, a
  random secret (``secrets``) compared in constant time
  (``hmac.compare_digest``).
* **Sessions.** Each connection has its own thread; one session controls
  the robot at a time: a second HELLO meanwhile gets ERROR ``"busy"``. When
  a session ends or breaks, the legs are stopped (a stop order that finds
  the robot controller's queue full is sent again a link period later,
  the robot's clock advanced by the server in lock-step, until one is
  taken).
* **Bad input** (a truncated or corrupted frame, a wrong token, an unknown or
  unexpected message, an order or an ADVANCE beyond its limit) gets an ERROR
  frame naming the value and the limit, and that connection is closed; the
  server goes on serving.
* **Modes.** ``"lockstep"``: the robot advances only on ADVANCE, whose reply
  is the newest sample, so a remote run repeats an in-process run with the
  same seed bit for bit. ``"free"``: a clock thread advances the robot one
  link period per link period of the wall clock (``time.monotonic``) and
  pushes a SAMPLE to the session each time; orders apply when they arrive.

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

from ..errors import ConfigurationError, GauchePinError, ProtocolError
from .interface import Robot
from .protocol import VERSION, Frame, Msg, decode_json, encode_frame, encode_json
from .served import ServedRobot
from .session import Session
from .streams import read_frame

__all__ = ["MODES", "RobotServer"]

MODES = ("lockstep", "free")
"""The server's modes (see the module docstring)."""

_LOG = logging.getLogger(__name__)
_MAX_CONNECTIONS = 16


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
        max_advance: the longest ADVANCE accepted [s] (announced; a client
            splits longer ones).

    Attributes:
        served: the robot side (:class:`~gauche_pin.hardware.served.ServedRobot`).
        sessions: sessions opened so far.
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
                 max_advance: float = 60.0) -> None:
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
        for key, value in (("frame_timeout", frame_timeout), ("hello_timeout", hello_timeout),
                           ("max_advance", max_advance)):
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not 0.0 < value < float("inf"):
                raise ConfigurationError(f"must be > 0 s, got {value!r}", key=key)
        self.served = ServedRobot(robot, mode, tick_period, truth, max_advance)
        self.robot = robot
        self.mode = mode
        self.token = secrets.token_hex(16) if token is None else token
        self.frame_timeout = float(frame_timeout)
        self.hello_timeout = float(hello_timeout)
        self.overruns = 0
        self.sessions = 0
        self._lock = threading.Lock()
        self._session: Session | None = None
        self._connections = 0
        self._live: set[Session] = set()  # every connection's, in session or not
        self._failure: str | None = None
        self._stopping = threading.Event()
        self._threads: list[threading.Thread] = []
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
        if not self._started:
            self._started = True
            self._spawn(self._accept, "accept")
            if self.mode == "free":
                self._spawn(self._run_clock, "clock")
        return self

    def close(self) -> None:
        """Stop serving: end the session (its legs stopped), close the port."""
        self._stopping.set()
        with self._lock:
            live = list(self._live)
        for session in live:
            session.end()
        for thread in list(self._threads):
            thread.join(timeout=5.0)
        self._listener.close()

    def __enter__(self) -> RobotServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _spawn(self, target: Callable[..., None], name: str, *args: object) -> None:
        thread = threading.Thread(target=target, args=args, name=f"robot-server-{name}",
                                  daemon=True)
        with self._lock:
            self._threads = [t for t in self._threads if t.is_alive()]
            self._threads.append(thread)
        thread.start()

    def _accept(self) -> None:
        while not self._stopping.is_set():
            try:
                if not select.select([self._listener], [], [], 0.2)[0]:
                    continue
                sock, peer = self._listener.accept()
            except OSError:
                return
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with self._lock:
                self._connections += 1
                crowded = self._connections > _MAX_CONNECTIONS
            self._spawn(self._serve_connection, f"{peer[0]}:{peer[1]}", sock, crowded)

    # -- one connection --------------------------------------------------------------

    def _serve_connection(self, sock: socket.socket, crowded: bool) -> None:
        session = Session(sock)
        with self._lock:
            self._live.add(session)
        if self._stopping.is_set():
            session.end()
        opened = False
        try:
            if crowded:
                raise ProtocolError("busy", f"more than {_MAX_CONNECTIONS} connections")
            try:
                frame = read_frame(session.stream, idle_timeout=self.hello_timeout,
                                   frame_timeout=self.frame_timeout)
            except TimeoutError:
                raise ProtocolError("timeout", f"no HELLO within {self.hello_timeout:g} s"
                                    ) from None
            if frame is None:
                return
            session.seq = frame.seq
            self._check_hello(frame)
            self._open(session)
            opened = True
            session.send(Msg.WELCOME, frame.seq, encode_json(self.served.welcome()))
            if self.mode == "free":
                session.start_pushing()
            self._serve_session(session)
        except ProtocolError as exc:
            _LOG.info("closing a connection: %s", exc)
            session.refuse(exc.code, exc.detail)
        except GauchePinError as exc:  # the robot refused or failed
            _LOG.warning("the robot failed: %s", exc)
            session.refuse("robot", f"{type(exc).__name__}: {exc}")
        except OSError as exc:
            _LOG.info("a connection broke: %s", exc)
        finally:
            if opened:
                self._close_session(session)
            session.close()
            with self._lock:
                self._connections -= 1
                self._live.discard(session)

    def _check_hello(self, frame: Frame) -> None:
        if frame.kind != Msg.HELLO:
            raise ProtocolError("unexpected", f"expected HELLO first, got {frame.kind.name}")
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
            if self.served.stop_legs(self._stopping.wait):
                _LOG.info("session ended; the legs are stopped")
            else:
                _LOG.warning("session ended, but every stop order found the robot's queue "
                             "full")
        except GauchePinError as exc:
            _LOG.warning("could not stop the legs after a session: %s", exc)
        finally:
            with self._lock:
                if self._session is session:
                    self._session = None

    def _serve_session(self, session: Session) -> None:
        served = self.served
        while True:
            session.seq = 0
            frame = read_frame(session.stream, frame_timeout=self.frame_timeout)
            if frame is None:
                return  # the client went away without BYE
            session.seq, kind = frame.seq, frame.kind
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
        period = self.served.period
        due = time.monotonic()
        while not self._stopping.is_set():
            try:
                payload = self.served.run_one_period()
            except GauchePinError as exc:
                _LOG.error("the robot failed; its clock stops: %s", exc)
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
