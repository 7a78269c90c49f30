"""Byte streams of the robot link, and reading whole frames from them.

The wire protocol (:mod:`~gauche_pin.hardware.protocol`) needs of its
transport only a reliable byte stream that can be read with a timeout and
written: a :class:`ByteStream`. :class:`SocketStream` is a TCP connection,
:class:`FdStream` a file descriptor (a serial line, a pty, a pipe).
:func:`read_frame` reads one frame, with a timeout on a frame once started:
a frame that stays incomplete past it is ``ProtocolError("truncated")``.
"""

from __future__ import annotations

import os
import select
import socket
import time
from typing import Any, Protocol

from ..errors import ProtocolError
from .protocol import CRC_SIZE, HEADER, Frame, decode_frame, parse_header

__all__ = ["ByteStream", "FdStream", "SocketStream", "read_frame"]

class ByteStream(Protocol):
    """A reliable byte stream (a TCP socket, a serial line, a pty)."""

    def read(self, n: int, timeout: float | None) -> bytes:
        """Up to ``n`` bytes; b"" at the end of the stream; TimeoutError when
        nothing arrives within ``timeout`` [s] (None: wait)."""
        ...  # pragma: no cover

    def write(self, data: bytes) -> None:
        """Send all of ``data``."""
        ...  # pragma: no cover


def _wait_readable(fd: Any, timeout: float | None) -> None:
    if timeout is not None and not select.select([fd], [], [], max(timeout, 0.0))[0]:
        raise TimeoutError(f"nothing to read within {timeout:g} s")


class SocketStream:
    """A :class:`ByteStream` over a connected, blocking socket (waits with
    ``select``, so one thread may read while another writes)."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock

    def read(self, n: int, timeout: float | None) -> bytes:
        _wait_readable(self.sock, timeout)
        return self.sock.recv(n)

    def write(self, data: bytes) -> None:
        self.sock.sendall(data)


class FdStream:
    """A :class:`ByteStream` over a file descriptor: a serial line or a pty
    (opened and configured raw by the caller)."""

    def __init__(self, fd: int) -> None:
        self.fd = fd

    def read(self, n: int, timeout: float | None) -> bytes:
        _wait_readable(self.fd, timeout)
        return os.read(self.fd, n)

    def write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            view = view[os.write(self.fd, view):]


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
               frame_timeout: float = 2.0) -> Frame | None:
    """The next frame of ``stream``, or None when the stream ends between
    frames.

    Args:
        idle_timeout: how long to wait for a frame to start [s] (None: wait);
            past it, TimeoutError.
        frame_timeout: how long a started frame may take to arrive whole
            [s]; past it, or at the end of the stream, ``ProtocolError``
            ``"truncated"``.
    """
    first = stream.read(HEADER.size, idle_timeout)
    if not first:
        return None
    deadline = time.monotonic() + frame_timeout
    header = first + _read_exact(stream, HEADER.size - len(first), deadline, len(first),
                                 frame_timeout)
    _, _, length = parse_header(header)
    rest = _read_exact(stream, length + CRC_SIZE, deadline, HEADER.size, frame_timeout)
    return decode_frame(header + rest)
