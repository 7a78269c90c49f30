"""A meshcat server of our own, on 127.0.0.1 only (RR-1003 §4.6; SPEC §8).

The stock meshcat server listens on every interface (0.0.0.0 and [::]) in a
detached subprocess that outlives a killed parent. :class:`ViewerServer`
instead runs a small tornado application (:mod:`gauche_pin.viz.handlers`)
in a daemon thread of this process, which ends with it at the latest:

* it binds ``127.0.0.1`` only, on ``port`` (default 0: the OS picks a free
  port), and never another address;
* every URL starts with a per-session random token,
  ``http://127.0.0.1:PORT/TOKEN/``; any other path gets **403**;
* the ``Host`` header must be ``127.0.0.1:PORT`` or ``localhost:PORT``
  (against DNS rebinding), and a websocket's ``Origin``, when a browser
  sends one, must be one of these too; otherwise **403**;
* it serves meshcat's bundled viewer (``main.min.js``) from an index page
  of its own that connects to the websocket ``/TOKEN/ws``, which pushes the
  msgpack'd meshcat commands (exactly what meshcat's own server forwards);
* it keeps a :class:`~gauche_pin.viz.cache.SceneCache`, so a browser that
  joins late receives the whole current scene;
* :meth:`ViewerServer.stop` closes the connections, stops the loop, joins
  the thread and frees the port; the server is a context manager.

It is a meshcat "window": ``meshcat.Visualizer(window=server)`` sends its
commands through :meth:`ViewerServer.send`, from any thread. Commands are
packed in the caller's thread and written by the server's loop; when the
caller draws faster than the loop writes, only the latest command per path,
kind and property is sent (the browser ends in the same scene).
"""

from __future__ import annotations

import asyncio
import hmac
import importlib.util
import logging
import secrets
import socket
import threading
import urllib.parse
from pathlib import Path
from types import TracebackType

from ..errors import ConfigurationError
from .cache import MeshcatCommand, SceneCache
from .dependencies import MESHCAT_REQUIREMENT, MissingOptionalDependencyError, import_umsgpack

try:  # this module is imported only when a server is made
    import tornado.httpserver
    import tornado.ioloop
    import tornado.netutil
except ImportError as _exc:  # pragma: no cover - tornado comes with meshcat
    raise MissingOptionalDependencyError("tornado", "tornado>=6") from _exc

from .handlers import ViewerSocket, application

__all__ = ["HOST", "ViewerServer"]

HOST = "127.0.0.1"
"""The only address the server binds."""

_LOG = logging.getLogger(__name__)


def _viewer_script() -> Path:
    """meshcat's bundled viewer script, found without importing meshcat."""
    spec = importlib.util.find_spec("meshcat")
    if spec is None or not spec.submodule_search_locations:
        raise MissingOptionalDependencyError("meshcat", MESHCAT_REQUIREMENT)
    path = Path(next(iter(spec.submodule_search_locations))) / "viewer" / "dist" / "main.min.js"
    if not path.is_file():
        raise MissingOptionalDependencyError("meshcat", MESHCAT_REQUIREMENT)
    return path


class ViewerServer:
    """meshcat's browser viewer served on 127.0.0.1 from a background thread.

    Args:
        port: TCP port; 0 (default) lets the OS pick a free one. Never assume
            a fixed port: read :attr:`port` or :attr:`url`.
        start: start serving now (default); else call :meth:`start`.

    Raises:
        ConfigurationError: a port outside 0..65535, or one that cannot be
            bound (taken, or privileged; key ``"port"``).
        MissingOptionalDependencyError: meshcat or tornado is not installed.
    """

    def __init__(self, port: int = 0, *, start: bool = True) -> None:
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise ConfigurationError(f"port must be an integer in 0..65535, got {port!r}",
                                     key="port")
        self._packb = import_umsgpack().packb
        self.script = _viewer_script().read_bytes()
        """meshcat's bundled viewer, ``main.min.js``."""
        self.token = secrets.token_urlsafe(24)
        """The session's secret, the first segment of every URL."""
        self.scene = SceneCache()
        """The current scene (what a browser joining now receives)."""
        self._requested_port = port
        self._port = 0
        self._lock = threading.Condition()
        self._seq = 0
        self._pending: dict[tuple[str, str, str], tuple[int, bytes]] = {}
        self._flush_scheduled = False
        self._clients: set[ViewerSocket] = set()
        self.n_connections = 0
        """Number of browsers (websockets) that have connected so far."""
        self._address: tuple[str, int] = (HOST, 0)
        self._loop: tornado.ioloop.IOLoop | None = None
        self._thread: threading.Thread | None = None
        self._stopping: asyncio.Event | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        if start:
            self.start()

    # -- life cycle ------------------------------------------------------------------

    def start(self, timeout: float = 10.0) -> None:
        """Bind 127.0.0.1 and serve from a daemon thread; returns once listening.

        Raises:
            ConfigurationError: already started, or the port could not be
                bound (key ``"port"``).
        """
        if self._thread is not None:
            raise ConfigurationError("the viewer server was already started")
        self._thread = threading.Thread(target=self._run, name="gauche-pin-viewer",
                                        daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout):
            raise TimeoutError(f"the viewer server did not start within {timeout} s")
        if self._error is not None:
            self._thread.join(timeout)
            error = self._error
            if isinstance(error, OSError):
                raise ConfigurationError(
                    f"the viewer cannot listen on {HOST}:{self._requested_port}: "
                    f"{error.strerror or error}; choose another --port (0: any free one)",
                    key="port") from error
            raise error

    def stop(self, timeout: float = 5.0) -> None:
        """Close the connections, stop serving and free the port (idempotent)."""
        thread, loop, stopping = self._thread, self._loop, self._stopping
        if thread is None or not thread.is_alive():
            return
        if loop is not None and stopping is not None:
            loop.add_callback(stopping.set)
        thread.join(timeout)
        if thread.is_alive():
            raise TimeoutError(f"the viewer server did not stop within {timeout} s")

    close = stop

    @property
    def running(self) -> bool:
        """Whether the server is serving."""
        return self._thread is not None and self._thread.is_alive() and self._ready.is_set() \
            and self._error is None

    def __enter__(self) -> ViewerServer:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.stop()

    def __repr__(self) -> str:
        state = f"serving {HOST}:{self._port}" if self.running else "stopped"
        return f"<ViewerServer {state}, {self.n_clients} client(s)>"

    # -- addresses -------------------------------------------------------------------

    @property
    def port(self) -> int:
        """The bound port (0 before :meth:`start`)."""
        return self._port

    @property
    def address(self) -> tuple[str, int]:
        """The listening socket's own address, ``("127.0.0.1", port)``."""
        return self._address

    @property
    def url(self) -> str:
        """The viewer page, token included: ``http://127.0.0.1:PORT/TOKEN/``."""
        return f"http://{HOST}:{self._port}/{self.token}/"

    @property
    def allowed_hosts(self) -> frozenset[str]:
        """The ``Host`` header values accepted."""
        return frozenset({f"{HOST}:{self._port}", f"localhost:{self._port}"})

    @property
    def n_clients(self) -> int:
        """Number of browsers (websockets) connected now."""
        with self._lock:
            return len(self._clients)

    def wait_for_clients(self, n: int = 1, timeout: float | None = None) -> bool:
        """Block until at least ``n`` browsers are connected; False on timeout."""
        with self._lock:
            return self._lock.wait_for(lambda: len(self._clients) >= n, timeout)

    # -- the meshcat window --------------------------------------------------------------

    def send(self, command: MeshcatCommand) -> None:
        """Send a meshcat command to every browser and record it in the scene
        (any thread). After :meth:`stop` the scene is still recorded."""
        lowered = command.lower()
        packed = self._packb(lowered)
        key = (str(lowered.get("type")), str(lowered.get("path", "")),
               str(lowered.get("property", "")))
        loop = self._loop
        with self._lock:
            self._seq += 1
            self.scene.apply(lowered, packed)
            self._pending[key] = (self._seq, packed)
            schedule = not self._flush_scheduled and loop is not None and self.running
            if schedule:
                self._flush_scheduled = True
        if schedule and loop is not None:
            loop.add_callback(self._flush)

    # -- loop thread -------------------------------------------------------------------

    def _run(self) -> None:
        try:
            asyncio.run(self._serve())
        except BaseException as exc:  # reported by start()
            if not self._ready.is_set():
                self._error = exc
                self._ready.set()
            else:
                _LOG.exception("the viewer server stopped on an error")

    async def _serve(self) -> None:
        self._loop = tornado.ioloop.IOLoop.current()
        self._stopping = asyncio.Event()
        app = application(self)
        sockets = tornado.netutil.bind_sockets(self._requested_port, address=HOST,
                                               family=socket.AF_INET)
        http = tornado.httpserver.HTTPServer(app)
        http.add_sockets(sockets)
        host, port = sockets[0].getsockname()[:2]
        self._address, self._port = (str(host), int(port)), int(port)
        self._ready.set()
        _LOG.info("viewer serving on %s:%d", HOST, self._port)
        try:
            await self._stopping.wait()
        finally:
            http.stop()  # closes the listening socket: the port is free
            with self._lock:
                clients = list(self._clients)
            for ws in clients:
                ws.close(1001, "server stopping")
            for _ in range(50):  # let the close handshakes finish, 0.5 s at most
                if not self.n_clients:
                    break
                await asyncio.sleep(0.01)
            for ws in clients:
                connection = ws.ws_connection
                if connection is not None and connection.stream is not None:
                    connection.stream.close()
            await http.close_all_connections()
            with self._lock:
                self._clients.clear()
                self._lock.notify_all()
            _LOG.info("viewer on %s:%d stopped", HOST, self._port)

    def _flush(self) -> None:
        with self._lock:
            pending = sorted(self._pending.values())
            self._pending.clear()
            self._flush_scheduled = False
            clients = list(self._clients)
        for ws in clients:
            for seq, packed in pending:
                if seq > ws.synced:
                    _write(ws, packed)

    def join(self, ws: ViewerSocket) -> None:
        """A browser connected: send it the scene (loop thread)."""
        with self._lock:
            entries = self.scene.commands()
            ws.synced = self._seq
            self._clients.add(ws)
            self.n_connections += 1
            self._lock.notify_all()
        for _, packed in entries:
            if packed is not None:
                _write(ws, packed)

    def leave(self, ws: ViewerSocket) -> None:
        """A browser left (loop thread)."""
        with self._lock:
            self._clients.discard(ws)
            self._lock.notify_all()

    def authorised(self, host: str, token: str) -> bool:
        """Whether a request with this ``Host`` header and URL token is allowed."""
        return host.lower() in self.allowed_hosts and hmac.compare_digest(
            token.encode("utf-8", "replace"), self.token.encode("ascii"))

    def same_origin(self, origin: str) -> bool:
        """Whether a websocket's ``Origin`` is this server's page."""
        parsed = urllib.parse.urlparse(origin)
        return parsed.scheme == "http" and parsed.netloc.lower() in self.allowed_hosts


def _write(ws: ViewerSocket, packed: bytes) -> None:
    """Write one message to a browser; a browser that left (a closed tab)
    is dropped quietly, now or when the write fails later."""
    try:
        future = ws.write_message(packed, binary=True)
    except Exception as exc:  # a browser that just left
        _LOG.debug("viewer: dropped a message to a closed websocket (%s)", exc)
        return
    future.add_done_callback(_written)


def _written(future: asyncio.Future[None]) -> None:
    """Retrieve a write's outcome: a tab closed while its messages were in
    flight fails them (WebSocketClosedError), which asyncio would otherwise
    report as a "Task exception was never retrieved" traceback."""
    if not future.cancelled() and future.exception() is not None:
        _LOG.debug("viewer: a browser left with messages in flight (%r)", future.exception())
