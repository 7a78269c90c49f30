"""One connection to a :class:`~gauche_pin.hardware.server.RobotServer`.

A :class:`Session` owns a connected socket: it serialises the frames written
to it (replies from the connection's thread, pushed samples from the
free-running clock), pushes samples without ever blocking the robot's clock
(the newest one waits in a one-frame mailbox: a client slower than the link
gets the newest sample, not a backlog), and closes politely after an ERROR
(the ERROR is sent, the write side shut, what the client still sends read
and dropped for a moment, so that the ERROR is not lost to a TCP reset).
"""

from __future__ import annotations

import socket
import threading
import time

from .protocol import Msg, encode_error, encode_frame
from .streams import SocketStream

__all__ = ["Session"]

_DRAIN_TIME = 0.5  # [s] how long a refused connection's input is drained
_DRAIN_BYTES = 1 << 16


class Session:
    """A connection's socket, its writes and its pushes.

    Args:
        sock: the connected socket (closed by :meth:`close`).

    Attributes:
        stream: the socket as a :class:`~gauche_pin.hardware.protocol.ByteStream`.
        seq: the sequence number of the request being served (0 when none
            decoded), echoed by an ERROR.
    """

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.stream = SocketStream(sock)
        self.seq = 0
        self._write = threading.Lock()
        self._ended = threading.Event()
        self._mail: bytes | None = None
        self._mail_ready = threading.Condition()
        self._pusher: threading.Thread | None = None
        self._refused = False

    def start_pushing(self) -> None:
        """Start writing the frames :meth:`offer` is given (free-running
        mode; called once the WELCOME is sent, so that no SAMPLE precedes
        it)."""
        if self._pusher is None:
            self._pusher = threading.Thread(target=self._push, name="robot-server-push",
                                            daemon=True)
            self._pusher.start()

    @property
    def ended(self) -> bool:
        """Whether :meth:`end` was called."""
        return self._ended.is_set()

    def send(self, kind: Msg, seq: int, payload: bytes = b"") -> None:
        """Write one frame (OSError if the connection broke)."""
        data = encode_frame(kind, seq, payload)
        with self._write:
            self.stream.write(data)

    def offer(self, frame: bytes) -> None:
        """Push ``frame`` (a whole encoded frame) as soon as the connection
        takes it, replacing any frame still waiting; never blocks."""
        with self._mail_ready:
            self._mail = frame
            self._mail_ready.notify()

    def _push(self) -> None:
        while True:
            with self._mail_ready:
                while self._mail is None and not self._ended.is_set():
                    self._mail_ready.wait()
                if self._ended.is_set():
                    return
                frame, self._mail = self._mail, None
            try:
                with self._write:
                    self.stream.write(frame)  # type: ignore[arg-type]
            except OSError:
                self.end()
                return

    def refuse(self, code: str, detail: str) -> None:
        """Send ERROR ``code`` with ``detail``; :meth:`close` then closes the
        connection politely."""
        if self.ended or self._refused:
            return
        self._refused = True
        try:
            self.send(Msg.ERROR, self.seq, encode_error(code, detail))
        except OSError:
            pass

    def _linger(self) -> None:
        """After an ERROR: shut the write side, read and drop what the client
        still sends for a moment (so that the ERROR is not lost to a TCP
        reset)."""
        try:
            self.sock.shutdown(socket.SHUT_WR)
            deadline, drained = time.monotonic() + _DRAIN_TIME, 0
            while drained < _DRAIN_BYTES:
                left = deadline - time.monotonic()
                if left <= 0.0:
                    break
                chunk = self.stream.read(4096, left)
                if not chunk:
                    break
                drained += len(chunk)
        except (OSError, TimeoutError):
            pass

    def end(self) -> None:
        """Shut the connection down (from any thread); idempotent."""
        if self._ended.is_set():
            return
        self._ended.set()
        with self._mail_ready:
            self._mail_ready.notify_all()
        try:
            self.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass

    def close(self) -> None:
        """End the connection (politely after an ERROR) and free its socket
        (by its owner thread)."""
        if self._refused and not self.ended:
            self._linger()
        self.end()
        if self._pusher is not None and self._pusher is not threading.current_thread():
            self._pusher.join(timeout=1.0)
        self.sock.close()
