"""The workstation's end of the robot link: requests, replies and samples.

A :class:`ClientLink` runs one receiver thread on a
:class:`~gauche_pin.hardware.streams.ByteStream`. Requests carry sequence
numbers 1, 2, ... (0 is never used by a request) and wait for the reply
that echoes theirs; frames with sequence number 0 are the server's own (the
SAMPLEs it pushes in free-running mode). Every SAMPLE, reply or pushed, is
handed to a callback as it arrives, in arrival order.

A failure (the stream ended, broke, or carried a malformed frame, or the
server sent ERROR) is kept: every waiting and later request raises it as a
:class:`~gauche_pin.errors.LinkError` whose ``reason`` is the server's ERROR
code, ``"closed"``, ``"lost"``, ``"protocol"`` or ``"timeout"``. A reply
that does not come within its timeout raises
:class:`~gauche_pin.errors.LinkTimeoutError` and **fails the link** (reason
``"timeout"``, the stream shut down, so that the server ends the session and
stops the legs): after a lost reply the robot's state is unknown, and a late
reply must not be taken for the answer to a later request. Every write has
a timeout too (the link's); past it the link fails the same way.

**Keep-alive** (free-running, :meth:`ClientLink.watch`): the server stops
the legs of a client silent for its watchdog time, while a workstation's
``read`` and ``advance`` send nothing free-running. So the receiver thread
sends READ (its reply dropped) whenever nothing was sent for a quarter of
the watchdog time -- except while the legs may move under a velocity or
position order (:attr:`ClientLink.moving`) and the workstation's code has
not called its robot (:meth:`ClientLink.touch`, or a request or a wait in
progress) for a whole watchdog time: a workstation hung with its legs
moving is then stopped by the server, while a slow but healthy one, or one
whose legs stand still, keeps its session.

:class:`LatencyStats` keeps the latencies measured on the link, on the
system-wide monotonic clock (``time.monotonic_ns``); :func:`open_address`
opens the stream of a ``"tcp://HOST:PORT"`` or ``"serial:PATH"`` address.
"""

from __future__ import annotations

import collections
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import ConfigurationError, LinkError, LinkTimeoutError, ProtocolError
from .protocol import Frame, Msg, Sample, decode_error, decode_sample, encode_frame
from .streams import ByteStream, SocketStream, open_serial, read_frame

__all__ = ["ClientLink", "LatencyStats", "check_address", "connect_tcp", "open_address",
           "parse_address"]

SampleCallback = Callable[[Sample, int, int], None]
"""Called with (sample, arrival time [ns, monotonic], the frame's sequence number)."""

_MAX_ORPHANS = 8  # keep-alives awaiting their (dropped) reply, at most


class LatencyStats:
    """The last ``size`` latencies of one kind [ns], summarised in ms."""

    def __init__(self, size: int = 10000) -> None:
        self.values: collections.deque[int] = collections.deque(maxlen=size)

    def add(self, ns: int) -> None:
        self.values.append(ns)

    def summary(self) -> dict[str, float | int]:
        """``{"median_ms", "p95_ms", "n"}`` (NaN medians when nothing was measured)."""
        if not self.values:
            return {"median_ms": float("nan"), "p95_ms": float("nan"), "n": 0}
        ms = np.asarray(self.values, dtype=float) * 1e-6
        return {"median_ms": float(np.median(ms)), "p95_ms": float(np.percentile(ms, 95.0)),
                "n": len(ms)}


class _Slot:
    """A request waiting for its reply."""

    def __init__(self) -> None:
        self.done = threading.Event()
        self.frame: Frame | None = None
        self.arrival = 0


class ClientLink:
    """Requests and replies over ``stream`` (see the module docstring).

    Args:
        stream: the connected stream (the link shuts it down and closes it).
        name: the robot's name in errors (its address).
        timeout: how long a reply may take, a started frame, and a write [s].
        on_sample: called by the receiver thread with each SAMPLE.

    Attributes:
        moving: whether the legs may move under the workstation's orders
            (set by the robot: False after a zero velocity was taken).
    """

    def __init__(self, stream: ByteStream, name: str, timeout: float,
                 on_sample: SampleCallback) -> None:
        self.stream = stream
        self.name = name
        self.timeout = timeout
        self.moving = False
        self._on_sample = on_sample
        self._lock = threading.Lock()
        self._write = threading.Lock()
        self._samples = threading.Condition()
        self._pending: dict[int, _Slot] = {}
        self._orphans: set[int] = set()  # requests whose replies are dropped
        self._seq = 0
        self._failure: tuple[str, str, BaseException | None] | None = None
        self._closing = False
        self._watchdog = 0.0  # [s] the server's; 0: no keep-alive
        self._last_sent = time.monotonic()
        self._active_at = time.monotonic()
        self._calls = 0  # the workstation's requests and waits in progress
        self._receiver = threading.Thread(target=self._receive, name="robot-link-receiver",
                                          daemon=True)
        self._receiver.start()

    # -- failures -------------------------------------------------------------------

    @property
    def failed(self) -> bool:
        """Whether the link has failed (or was closed)."""
        return self._failure is not None

    def raise_failure(self) -> None:
        """Raise the link's failure, if any, as a LinkError."""
        failure = self._failure
        if failure is not None:
            message, reason, cause = failure
            raise LinkError(message, self.name, reason) from cause

    def _fail(self, message: str, reason: str, cause: BaseException | None = None) -> None:
        with self._lock:
            if self._failure is None:
                self._failure = (message, reason, cause)
            slots = list(self._pending.values())
        for slot in slots:
            slot.done.set()
        with self._samples:
            self._samples.notify_all()

    def _time_out(self, message: str, cause: BaseException | None = None) -> None:
        """Fail the link for a reply or a write that timed out, and shut the
        stream down (the server then ends the session, the legs stopped)."""
        self._fail(message, "timeout", cause)
        self.stream.shutdown()

    # -- liveness -------------------------------------------------------------------

    def watch(self, watchdog: float) -> None:
        """Keep the link alive against the server's watchdog of ``watchdog``
        [s] (see the module docstring)."""
        self._watchdog = float(watchdog)

    def touch(self) -> None:
        """Note that the workstation's code called its robot now."""
        self._active_at = time.monotonic()

    def _keep_alive(self) -> None:
        """(The receiver thread, at each pushed sample.) Send READ when the
        link has been quiet for a quarter of the watchdog time, unless the
        workstation is silent with its legs moving."""
        now = time.monotonic()
        if not self._watchdog or now - self._last_sent < 0.25 * self._watchdog:
            return
        if self.moving and not self._calls and now - self._active_at > self._watchdog:
            return  # hung with its legs moving: let the server's watchdog stop them
        if len(self._orphans) < _MAX_ORPHANS:
            self.send_nowait(Msg.READ)

    # -- the receiver ---------------------------------------------------------------

    def _receive(self) -> None:
        try:
            while True:
                frame = read_frame(self.stream, frame_timeout=self.timeout)
                arrival = time.monotonic_ns()
                if frame is None:
                    self._fail("the robot closed the link", "closed")
                    return
                if frame.kind == Msg.ERROR:
                    code, text = decode_error(frame.payload)
                    self._fail(f"the robot refused ({code}): {text}", code)
                    return
                if frame.kind == Msg.SAMPLE:
                    self._on_sample(decode_sample(frame.payload), arrival, frame.seq)
                    with self._samples:
                        self._samples.notify_all()
                    if frame.seq == 0:
                        self._keep_alive()
                        continue
                with self._lock:
                    slot = self._pending.get(frame.seq) if frame.seq else None
                    orphan = frame.seq in self._orphans
                    self._orphans.discard(frame.seq)
                if orphan:
                    continue
                if slot is None:
                    raise ProtocolError("unexpected", f"{frame.kind.name} with sequence number "
                                        f"{frame.seq} answers no request")
                slot.frame, slot.arrival = frame, arrival
                slot.done.set()
        except ProtocolError as exc:
            self._fail(f"a bad frame from the robot: {exc}", "protocol", exc)
        except OSError as exc:
            if self._closing:
                self._fail("the link is closed", "closed")
            else:
                self._fail(f"the link broke: {exc}", "lost", exc)
        except Exception as exc:  # a sample that cannot be converted: fail, never hang
            self._fail(f"the link's receiver failed: {exc!r}", "protocol", exc)

    # -- requests -------------------------------------------------------------------

    def _next_seq(self) -> int:
        self._seq = self._seq % 0xFFFFFFFF + 1
        return self._seq

    def _send(self, data: bytes, what: str) -> None:
        """Write one frame within the timeout (failing the link otherwise)."""
        try:
            with self._write:
                self.stream.write(data, self.timeout)
            self._last_sent = time.monotonic()
        except TimeoutError as exc:
            self._time_out(f"could not send {what} within {self.timeout:g} s; the link is "
                           "dropped", exc)
        except OSError as exc:
            self._fail(f"the link broke: {exc}", "lost", exc)

    def send_nowait(self, kind: Msg, payload: bytes = b"") -> None:
        """Send a request whose reply is dropped (a keep-alive, a last BYE);
        a failure fails the link, and is not raised."""
        with self._lock:
            if self._failure is not None:
                return
            seq = self._next_seq()
            self._orphans.add(seq)
        self._send(encode_frame(kind, seq, payload), kind.name)

    def request(self, kind: Msg, payload: bytes, reply: Msg, timeout: float | None = None
                ) -> tuple[Frame, int]:
        """Send a request and wait for its reply, of type ``reply``.

        Returns:
            (the reply, its round trip [ns]).

        Raises:
            LinkError: the link failed (before or while waiting), or the reply
                is not a ``reply``; LinkTimeoutError: no reply within
                ``timeout`` [s] (default the link's): the link then fails
                (see the module docstring).
        """
        slot = _Slot()
        with self._lock:
            self.raise_failure()
            seq = self._next_seq()
            self._pending[seq] = slot
            self._calls += 1
        try:
            data = encode_frame(kind, seq, payload)
            sent = time.monotonic_ns()
            self._send(data, kind.name)
            wait = self.timeout if timeout is None else timeout
            if not slot.done.wait(wait):
                self._time_out(f"no reply to {kind.name} within {wait:g} s; the link is "
                               "dropped")
                raise LinkTimeoutError(f"no reply to {kind.name}", self.name, wait)
        finally:
            with self._lock:
                self._pending.pop(seq, None)
                self._calls -= 1
            self.touch()
        if slot.frame is None:
            self.raise_failure()
            raise LinkError(f"no reply to {kind.name}", self.name, "lost")  # pragma: no cover
        if slot.frame.kind != reply:
            detail = f"{kind.name} answered by {slot.frame.kind.name}, expected {reply.name}"
            self._fail(f"a bad reply from the robot: {detail}", "protocol")
            self.raise_failure()
        return slot.frame, slot.arrival - sent

    def wait_until(self, condition: Callable[[], bool], timeout: float) -> bool:
        """Wait for ``condition()`` (checked after each SAMPLE) at most
        ``timeout`` [s]; whether it holds. Raises the link's failure. (The
        workstation counts as active while it waits.)"""
        deadline = time.monotonic() + timeout
        with self._lock:
            self._calls += 1
        try:
            with self._samples:
                while not condition():
                    self.raise_failure()
                    left = deadline - time.monotonic()
                    if left <= 0.0:
                        return False
                    self._samples.wait(left)
            return True
        finally:
            with self._lock:
                self._calls -= 1
            self.touch()

    def close(self, bye: bool = False) -> None:
        """End the stream and the receiver thread, and close the stream;
        idempotent. ``bye``: first send BYE without waiting for its reply,
        if the link still works."""
        if bye:
            self.send_nowait(Msg.BYE)
        self._closing = True
        self._fail("the link is closed", "closed")
        self.stream.shutdown()
        if self._receiver is not threading.current_thread():
            self._receiver.join(timeout=2.0)
        self.stream.close()


def parse_address(address: Any) -> tuple[str, int]:
    """(host, port) of ``"tcp://HOST:PORT"`` (ConfigurationError, key ``"address"``)."""
    prefix = "tcp://"
    if not isinstance(address, str) or not address.startswith(prefix):
        raise ConfigurationError(f"a robot address is 'tcp://HOST:PORT' or 'serial:PATH', got "
                                 f"{address!r}", key="address")
    host, sep, port = address[len(prefix):].rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) <= 65535:
        raise ConfigurationError(f"a robot address is 'tcp://HOST:PORT' with a port in "
                                 f"[1, 65535], got {address!r}", key="address")
    return host.strip("[]"), int(port)


def check_address(address: Any) -> None:
    """Raise ConfigurationError (key ``"address"``) unless ``address`` is
    ``"tcp://HOST:PORT"`` or ``"serial:PATH"``."""
    if isinstance(address, str) and address.startswith("serial:"):
        if not address[len("serial:"):]:
            raise ConfigurationError(f"a serial address is 'serial:PATH', got {address!r}",
                                     key="address")
        return
    parse_address(address)


def open_address(address: str, timeout: float) -> ByteStream:
    """The stream of a robot address: a TCP connection to ``"tcp://HOST:PORT"``
    (within ``timeout`` [s]), or the serial device or pty ``"serial:PATH"``
    opened raw (:func:`~gauche_pin.hardware.streams.open_serial`).

    Raises:
        ConfigurationError: a malformed address.
        LinkError: ``"refused"``, the connection refused or the device not
            opened; LinkTimeoutError: no connection within ``timeout``.
    """
    check_address(address)
    if address.startswith("serial:"):
        try:
            return open_serial(address[len("serial:"):])
        except OSError as exc:
            raise LinkError(f"cannot open the serial line: {exc}", address,
                            "refused") from exc
    host, port = parse_address(address)
    return SocketStream(connect_tcp(host, port, timeout, address), address)


def connect_tcp(host: str, port: int, timeout: float, name: str) -> socket.socket:
    """A blocking TCP connection with TCP_NODELAY (LinkError ``"refused"``,
    LinkTimeoutError)."""
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except ConnectionRefusedError as exc:
        raise LinkError(f"connection refused: {exc}", name, "refused") from exc
    except TimeoutError as exc:
        raise LinkTimeoutError("cannot connect", name, timeout) from exc
    except OSError as exc:
        raise LinkError(f"cannot connect: {exc}", name, "refused") from exc
    sock.settimeout(None)  # blocking; the streams wait with select
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return sock
