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
code, ``"closed"``, ``"lost"`` or ``"protocol"``; a reply that does not come
within the timeout raises :class:`~gauche_pin.errors.LinkTimeoutError`.

:class:`LatencyStats` keeps the latencies measured on the link, on the
system-wide monotonic clock (``time.monotonic_ns``); :func:`connect_tcp`
opens the TCP connection of a ``"tcp://HOST:PORT"`` address.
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
from .streams import ByteStream, read_frame

__all__ = ["ClientLink", "LatencyStats", "connect_tcp", "parse_address", "shutdown_socket"]

SampleCallback = Callable[[Sample, int, int], None]
"""Called with (sample, arrival time [ns, monotonic], the frame's sequence number)."""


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
        stream: the connected stream.
        name: the robot's name in errors (its address).
        timeout: how long a reply may take, and a started frame [s].
        on_sample: called by the receiver thread with each SAMPLE.
        shutdown: ends the stream (unblocks the receiver), called by
            :meth:`close`.
    """

    def __init__(self, stream: ByteStream, name: str, timeout: float,
                 on_sample: SampleCallback, shutdown: Callable[[], None]) -> None:
        self.stream = stream
        self.name = name
        self.timeout = timeout
        self._on_sample = on_sample
        self._shutdown = shutdown
        self._lock = threading.Lock()
        self._write = threading.Lock()
        self._samples = threading.Condition()
        self._pending: dict[int, _Slot] = {}
        self._seq = 0
        self._failure: tuple[str, str, BaseException | None] | None = None
        self._closing = False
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
                        continue
                with self._lock:
                    slot = self._pending.get(frame.seq) if frame.seq else None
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

    def request(self, kind: Msg, payload: bytes, reply: Msg, timeout: float | None = None
                ) -> tuple[Frame, int]:
        """Send a request and wait for its reply, of type ``reply``.

        Returns:
            (the reply, its round trip [ns]).

        Raises:
            LinkError: the link failed (before or while waiting), or the reply
                is not a ``reply``; LinkTimeoutError: no reply within
                ``timeout`` [s] (default the link's).
        """
        slot = _Slot()
        with self._lock:
            self.raise_failure()
            self._seq = self._seq % 0xFFFFFFFF + 1
            seq = self._seq
            self._pending[seq] = slot
        try:
            data = encode_frame(kind, seq, payload)
            sent = time.monotonic_ns()
            try:
                with self._write:
                    self.stream.write(data)
            except OSError as exc:
                self._fail(f"the link broke: {exc}", "lost", exc)
            wait = self.timeout if timeout is None else timeout
            if not slot.done.wait(wait):
                raise LinkTimeoutError(f"no reply to {kind.name}", self.name, wait)
        finally:
            with self._lock:
                self._pending.pop(seq, None)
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
        ``timeout`` [s]; whether it holds. Raises the link's failure."""
        deadline = time.monotonic() + timeout
        with self._samples:
            while not condition():
                self.raise_failure()
                left = deadline - time.monotonic()
                if left <= 0.0:
                    return False
                self._samples.wait(left)
        return True

    def close(self) -> None:
        """End the stream and the receiver thread; idempotent."""
        self._closing = True
        self._fail("the link is closed", "closed")
        self._shutdown()
        if self._receiver is not threading.current_thread():
            self._receiver.join(timeout=2.0)


def parse_address(address: Any) -> tuple[str, int]:
    """(host, port) of ``"tcp://HOST:PORT"`` (ConfigurationError, key ``"address"``)."""
    prefix = "tcp://"
    if not isinstance(address, str) or not address.startswith(prefix):
        raise ConfigurationError(f"a robot address is 'tcp://HOST:PORT', got {address!r}",
                                 key="address")
    host, sep, port = address[len(prefix):].rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) <= 65535:
        raise ConfigurationError(f"a robot address is 'tcp://HOST:PORT' with a port in "
                                 f"[1, 65535], got {address!r}", key="address")
    return host.strip("[]"), int(port)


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


def shutdown_socket(sock: socket.socket) -> None:
    """Shut both directions down (unblocks a reader), ignoring a dead socket."""
    try:
        sock.shutdown(socket.SHUT_RDWR)
    except OSError:
        pass
