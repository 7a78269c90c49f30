"""One connection to a :class:`~gauche_pin.hardware.server.RobotServer`.

A :class:`Session` owns a connection's byte stream (a TCP socket, or any
:class:`~gauche_pin.hardware.streams.ByteStream`): it serialises the frames
written to it (replies from the connection's thread, pushed samples from the
free-running clock), each write within the send timeout (a client that
stops reading makes a write time out: an OSError, the connection treated as
broken), pushes samples without ever blocking the robot's clock (the newest
one waits in a one-frame mailbox: a client slower than the link gets the
newest sample, not a backlog), and closes politely after an ERROR (the ERROR
is sent, the write side shut, what the client still sends read and dropped
for a moment, so that the ERROR is not lost to a TCP reset).
"""

from __future__ import annotations

import threading
import time

from .protocol import Msg, encode_error, encode_frame
from .streams import ByteStream

__all__ = ["Session"]

_DRAIN_TIME = 0.5  # [s] how long a refused connection's input is drained
_DRAIN_BYTES = 1 << 16


class Session:
    """A connection's stream, its writes and its pushes.

    Args:
        stream: the connected stream (closed by :meth:`close`).
        send_timeout: how long one frame may take to be written [s].

    Attributes:
        stream: the stream.
        seq: the sequence number of the request being served (0 when none
            decoded), echoed by an ERROR.
        authenticated: whether the connection's HELLO was accepted (set by
            the server).
    """

    def __init__(self, stream: ByteStream, send_timeout: float = 2.0) -> None:
        self.stream = stream
        self.send_timeout = send_timeout
        self.seq = 0
        self.authenticated = False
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
        """Write one frame (OSError if the connection broke, TimeoutError, an
        OSError too, if it is not written within the send timeout)."""
        data = encode_frame(kind, seq, payload)
        with self._write:
            self.stream.write(data, self.send_timeout)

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
                    self.stream.write(frame, self.send_timeout)  # type: ignore[arg-type]
            except OSError:  # broken, or the client stopped reading: end the session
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
            self.stream.shutdown(write_only=True)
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
        self.stream.shutdown()

    def close(self) -> None:
        """End the connection (politely after an ERROR) and free its stream
        (by its owner thread)."""
        if self._refused and not self.ended:
            self._linger()
        self.end()
        if self._pusher is not None and self._pusher is not threading.current_thread():
            self._pusher.join(timeout=self.send_timeout + 1.0)
        self.stream.close()
