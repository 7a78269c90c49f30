"""Byte streams of the robot link, and reading whole frames from them.

The wire protocol (:mod:`~gauche_pin.hardware.protocol`) needs of its
transport only a reliable byte stream that can be read and written with
timeouts, and shut down from another thread: a :class:`ByteStream`.
:class:`SocketStream` is a TCP connection, :class:`FdStream` a file
descriptor (a serial line, a pty, a pipe; :func:`open_serial` opens a
device raw). Both ends of the link take any of them
(:class:`~gauche_pin.hardware.remote.RemoteRobot`,
:meth:`~gauche_pin.hardware.server.RobotServer.serve_stream`).
:func:`read_frame` reads one frame, with a timeout on a frame once started:
a frame that stays incomplete past it is ``ProtocolError("truncated")``.
"""

from __future__ import annotations

import errno
import os
import select
import socket
import time
import tty
from typing import Any, Protocol, runtime_checkable

from ..errors import ProtocolError
from .protocol import CRC_SIZE, HEADER, MAX_PAYLOAD, Frame, decode_frame, parse_header

__all__ = ["ByteStream", "FdStream", "SocketStream", "open_serial", "read_frame"]


@runtime_checkable
class ByteStream(Protocol):
    """A reliable byte stream (a TCP socket, a serial line, a pty).

    One thread may read while another writes; :meth:`shutdown` may be called
    from any thread.
    """

    def read(self, n: int, timeout: float | None) -> bytes:
        """Up to ``n`` bytes; b"" at the end of the stream (or once shut
        down); TimeoutError when nothing arrives within ``timeout`` [s]
        (None: wait)."""
        ...  # pragma: no cover

    def write(self, data: bytes, timeout: float | None = None) -> None:
        """Send all of ``data`` within ``timeout`` [s] (None: wait); past it,
        TimeoutError (an OSError: the stream is then unusable)."""
        ...  # pragma: no cover

    def shutdown(self, write_only: bool = False) -> None:
        """End the stream (both ways, or only what this side writes, where
        the transport can): a blocked reader then gets b""; idempotent."""
        ...  # pragma: no cover

    def close(self) -> None:
        """Free the stream's resources (by its owner, once no thread uses it)."""
        ...  # pragma: no cover


def _wait(rlist: list[Any], wlist: list[Any], timeout: float | None, what: str) -> list[Any]:
    """select() the ready objects; TimeoutError when none within ``timeout`` [s]."""
    r, w, _ = select.select(rlist, wlist, [], None if timeout is None else max(timeout, 0.0))
    if not r and not w:
        raise TimeoutError(f"nothing {what} within {timeout:g} s")
    return r + w


def _deadline(timeout: float | None) -> float | None:
    return None if timeout is None else time.monotonic() + timeout


def _left(deadline: float | None, timeout: float | None) -> float | None:
    if deadline is None:
        return None
    left = deadline - time.monotonic()
    if left <= 0.0:
        raise TimeoutError(f"could not write within {timeout:g} s")
    return left


class SocketStream:
    """A :class:`ByteStream` over a connected, blocking socket (waits with
    ``select`` and writes without blocking, so one thread may read while
    another writes, each with its timeout).

    Attributes:
        name: what the stream is, for messages.
    """

    def __init__(self, sock: socket.socket, name: str = "socket") -> None:
        self.sock = sock
        self.name = name

    def read(self, n: int, timeout: float | None) -> bytes:
        if timeout is not None:
            _wait([self.sock], [], timeout, "to read")
        return self.sock.recv(n)

    def write(self, data: bytes, timeout: float | None = None) -> None:
        view, deadline = memoryview(data), _deadline(timeout)
        while view:
            try:
                view = view[self.sock.send(view, socket.MSG_DONTWAIT):]
            except BlockingIOError:
                pass
            if view:
                _wait([], [self.sock], _left(deadline, timeout), "written")

    def shutdown(self, write_only: bool = False) -> None:
        try:
            self.sock.shutdown(socket.SHUT_WR if write_only else socket.SHUT_RDWR)
        except OSError:
            pass  # already shut, or broken

    def close(self) -> None:
        self.sock.close()


class FdStream:
    """A :class:`ByteStream` over a file descriptor: a serial line or a pty
    (configured raw by the caller, or opened by :func:`open_serial`).

    The descriptor is made non-blocking (writes then honour their timeout);
    :meth:`shutdown` wakes a blocked reader through a pipe of its own, and
    :meth:`close` closes the descriptor. The end of a pty's other side (EIO)
    reads as the end of the stream. A serial line cannot be half-closed:
    ``shutdown(write_only=True)`` does nothing.

    Attributes:
        fd: the descriptor.
        name: what the stream is, for messages.
    """

    def __init__(self, fd: int, name: str | None = None) -> None:
        self.fd = fd
        self.name = f"fd {fd}" if name is None else name
        os.set_blocking(fd, False)
        self._wake_r, self._wake_w = os.pipe()
        self._shut = False
        self._closed = False

    def read(self, n: int, timeout: float | None) -> bytes:
        deadline = _deadline(timeout)
        while not self._shut:
            left = None if deadline is None else max(deadline - time.monotonic(), 0.0)
            ready = _wait([self.fd, self._wake_r], [], left, "to read")
            if self._shut or self._wake_r in ready:
                break
            try:
                return os.read(self.fd, n)
            except BlockingIOError:
                continue  # another reader took it: wait again
            except OSError as exc:
                if exc.errno == errno.EIO:  # a pty whose other side closed
                    return b""
                raise
        return b""

    def write(self, data: bytes, timeout: float | None = None) -> None:
        view, deadline = memoryview(data), _deadline(timeout)
        while view:
            if self._shut:
                raise BrokenPipeError(errno.EPIPE, f"{self.name} is shut down")
            try:
                view = view[os.write(self.fd, view):]
            except BlockingIOError:
                pass
            if view:
                _wait([], [self.fd], _left(deadline, timeout), "written")

    def shutdown(self, write_only: bool = False) -> None:
        if write_only or self._shut:
            return
        self._shut = True
        try:
            os.write(self._wake_w, b"\0")
        except OSError:
            pass

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._shut = True
            for fd in (self.fd, self._wake_r, self._wake_w):
                try:
                    os.close(fd)
                except OSError:
                    pass


def open_serial(path: str) -> FdStream:
    """An :class:`FdStream` on a serial device or a pty's path, opened
    read-write (not as the controlling terminal) and, for a terminal,
    configured raw (8 bits, no parity, no flow control, no line discipline;
    the line speed is left as it is).

    Raises:
        OSError: the device cannot be opened.
    """
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
    try:
        if os.isatty(fd):
            tty.setraw(fd)
    except BaseException:
        os.close(fd)
        raise
    return FdStream(fd, f"serial:{path}")


def _read_exact(stream: ByteStream, n: int, deadline: float, got: int, timeout: float
                ) -> bytes:
    parts: list[bytes] = []
    while n > 0:
        try:
            chunk = stream.read(n, max(deadline - time.monotonic(), 0.0))
        except TimeoutError:
            chunk = None
        if not chunk:
            why = "the stream ended" if chunk == b"" else f"nothing more within {timeout:g} s"
            raise ProtocolError("truncated", f"an incomplete frame: {got} bytes, then {why}")
        parts.append(chunk)
        n -= len(chunk)
        got += len(chunk)
    return b"".join(parts)


def read_frame(stream: ByteStream, *, idle_timeout: float | None = None,
               frame_timeout: float = 2.0, max_payload: int = MAX_PAYLOAD) -> Frame | None:
    """The next frame of ``stream``, or None when the stream ends between
    frames.

    Args:
        idle_timeout: how long to wait for a frame to start [s] (None: wait);
            past it, TimeoutError.
        frame_timeout: how long a started frame may take to arrive whole
            [s]; past it, or at the end of the stream, ``ProtocolError``
            ``"truncated"``.
        max_payload: the longest payload accepted [bytes]; a longer one is
            ``ProtocolError("length")`` as soon as its header is read.
    """
    first = stream.read(HEADER.size, idle_timeout)
    if not first:
        return None
    deadline = time.monotonic() + frame_timeout
    header = first + _read_exact(stream, HEADER.size - len(first), deadline, len(first),
                                 frame_timeout)
    _, _, length = parse_header(header, max_payload)
    rest = _read_exact(stream, length + CRC_SIZE, deadline, HEADER.size, frame_timeout)
    return decode_frame(header + rest)
