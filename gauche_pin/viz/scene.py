"""The browser viewer of the main gauche (RR-1003 §4.6; SPEC §8).

A :class:`Viewer` draws with meshcat, in world (base) axes and SI units, the
base, the platform moved by its pose (a :class:`pinocchio.SE3`), the six
legs coloured by force (:mod:`gauche_pin.viz.colours`: blue 0 N → red
300 N, thicker in compression), the fixed tool, the object on the platform,
the contour traced so far, the contact-force arrow (1 cm per N) and a crank
(:mod:`gauche_pin.viz.solids` lists the solids and their scene paths, which
are re-exported here).

``Viewer(open_server=False)`` records the scene headless
(:attr:`Viewer.scene`), for tests and CI; with a server (the default) it is
served on 127.0.0.1 only (:mod:`gauche_pin.viz.server`).
"""

from __future__ import annotations

import logging
import webbrowser
from collections.abc import Callable, Iterable
from types import TracebackType
from typing import TYPE_CHECKING, Any

import numpy as np

from .._checks import as_array, as_scalar, split_pose
from ..errors import ConfigurationError, ViewerClosedError
from .cache import RecordingWindow, SceneCache
from .colours import ARROW_SCALE, check_force_range, force_colours, leg_radius_scales
from .contour import ContourLine, PointBuffer
from .dependencies import import_meshcat
from .live import LIVE_RATE, Follower, LiveView
from .placement import along_y, segments, y_to
from .solids import (
    BASE,
    CAMERA,
    CONTOUR,
    CRANK,
    FORCE,
    LEGS,
    OBJECT,
    PLATFORM,
    ROOT,
    TOOL,
    build_crank,
    build_outline,
    build_robot,
    build_tool,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry import Geometry
    from ..hardware.emulator import Emulator
    from ..simulation.crank import Crank
    from ..simulation.outline import Outline

__all__ = ["BASE", "CAMERA", "CONTOUR", "CRANK", "FORCE", "LEGS", "OBJECT", "PLATFORM", "ROOT",
           "TOOL", "Viewer", "ViewerClosedError"]

_LOG = logging.getLogger(__name__)
_LEG_RADIUS = 0.004  # [m], in tension
_ARROW_HEAD = 0.01  # [m], at most 40 % of the arrow


class Viewer:
    """The platform, legs, tool, object, contour and force, in the browser.

    Args:
        geometry: the platform (default :func:`~gauche_pin.main_gauche`).
        open_server: serve the scene on 127.0.0.1 (default), or record it
            headless (False: no server, no browser).
        port: the server's port; 0 (default) lets the OS choose.
        force_range: leg force [N] drawn in full red; default the force
            sensors' range, ``geometry.legs.sensor_range`` (300 N).
        arrow_scale: contact-force arrow length per force [m/N] (1 cm per N).

    Raises:
        MissingOptionalDependencyError: meshcat (or tornado) is not installed.
        ConfigurationError: a bad argument, or a port that cannot be bound
            (key ``"port"``).
    """

    def __init__(self, geometry: Geometry | None = None, *, open_server: bool = True,
                 port: int = 0, force_range: float | None = None,
                 arrow_scale: float = ARROW_SCALE) -> None:
        from ..geometry import Geometry

        if geometry is None:
            from ..families import main_gauche
            geometry = main_gauche()
        if not isinstance(geometry, Geometry):
            raise ConfigurationError(f"geometry must be a Geometry, got {geometry!r}",
                                     key="geometry")
        self.geometry = geometry
        self.force_range = check_force_range(
            geometry.legs.sensor_range if force_range is None else force_range)
        self.arrow_scale = as_scalar(arrow_scale, "arrow_scale")
        if not self.arrow_scale > 0.0:
            raise ConfigurationError(f"arrow_scale must be > 0 m/N, got {arrow_scale!r}",
                                     key="arrow_scale")
        self._mc = import_meshcat()
        self.server: Any = None
        if open_server:
            from .server import ViewerServer
            self.server = ViewerServer(port)
            self.window: Any = self.server
        else:
            self.window = RecordingWindow()
        self._vis = self._mc.Visualizer(window=self.window)
        self._nodes: dict[str, Any] = {}
        self._closed = False
        self._unsubscribers: list[Callable[[], None]] = []
        self._colours: list[tuple[float, ...] | None] = [None] * 6
        self._arrow_visible: bool | None = None
        self.frames = 0
        """Number of frames drawn."""
        self.tool_position: np.ndarray | None = None
        self.r_tool = 2e-3
        self.outline: Outline | None = None
        self.crank: Crank | None = None
        self._trace = PointBuffer()  # points added one by one, platform frame [m]
        self._trace_drawn = True  # whether the drawn contour shows every point of _trace
        try:
            self._contour = ContourLine(self._node(CONTOUR), self._mc)
            build_robot(self._node, self._mc.geometry, geometry)
            self.draw(geometry.nominal_pose, np.zeros(6))
        except BaseException:
            self.close()  # never leave a server behind
            raise

    @classmethod
    def for_task(cls, task: Any, geometry: Geometry | None = None, **kwargs: Any) -> Viewer:
        """A viewer of a task's scene (a :class:`gauche_pin.tasks.Task`): the
        platform and the environment its :meth:`~gauche_pin.tasks.Task.scene`
        describes (object and tool, or crank), before the run. ``kwargs`` go
        to the constructor.

        Raises:
            ConfigurationError: ``task`` has no ``scene(geometry)``.
        """
        if not callable(getattr(task, "scene", None)):
            raise ConfigurationError(f"not a task (no scene(geometry)): {task!r}", key="task")
        viewer = cls(geometry, **kwargs)
        try:
            scene = task.scene(viewer.geometry)
            if scene is not None:
                viewer.show_scene(scene)
        except BaseException:
            viewer.close()
            raise
        return viewer

    def show_scene(self, scene: Any) -> None:
        """Draw a :class:`~gauche_pin.simulation.scene.Scene`: its contacts on
        this viewer's platform (see :meth:`show_contacts`)."""
        self.show_contacts(scene.contacts(self.geometry))

    # -- scene construction ------------------------------------------------------------

    def _node(self, path: str) -> Any:
        node = self._nodes.get(path)
        if node is None:
            node = self._nodes[path] = self._vis[path]
        return node

    def show_objects(self, outline: Outline | None = None, tool_position: Any = None,
                     r_tool: float | None = None, crank: Crank | None = None) -> None:
        """Draw the environment; each argument given replaces what was shown.

        Args:
            outline: the object on the platform (platform frame).
            tool_position: (3,) world position of the tool-sphere centre [m].
            r_tool: the tool's radius [m] (default 2 mm).
            crank: a crank: its circle, centre and arm, and its handle.
        """
        from ..simulation.crank import Crank
        from ..simulation.outline import Outline

        g = self._mc.geometry
        if outline is not None:
            if not isinstance(outline, Outline):
                raise ConfigurationError(f"outline must be an Outline, got {outline!r}",
                                         key="outline")
            build_outline(self._node, g, outline)
            self.outline = outline
        if r_tool is not None:
            r = as_scalar(r_tool, "r_tool")
            if not r > 0.0:
                raise ConfigurationError(f"r_tool must be > 0 m, got {r_tool!r}", key="r_tool")
            self.r_tool = r
        if tool_position is not None:
            self.tool_position = np.array(as_array(tool_position, "tool_position", (3,)))
        if self.tool_position is not None and (tool_position is not None or r_tool is not None):
            build_tool(self._node, g, self.tool_position, self.r_tool)
        if crank is not None:
            if not isinstance(crank, Crank):
                raise ConfigurationError(f"crank must be a Crank, got {crank!r}", key="crank")
            build_crank(self._node, g, crank)
            self.crank = crank

    def show_contacts(self, contacts: Iterable[Any]) -> None:
        """Draw the emulator's contacts: a
        :class:`~gauche_pin.simulation.PlanarObjectContact` (object, tool) and
        a :class:`~gauche_pin.simulation.Crank`; others are not drawn."""
        from ..simulation.crank import Crank
        from ..simulation.objects import PlanarObjectContact

        for contact in contacts:
            if isinstance(contact, PlanarObjectContact):
                self.show_objects(contact.outline, contact.tool_position, contact.r_tool)
            elif isinstance(contact, Crank):
                self.show_objects(crank=contact)
            else:
                _LOG.debug("viewer: %s is not drawn", type(contact).__name__)

    # -- frames ------------------------------------------------------------------------

    def draw(self, pose: Any, leg_forces: Any = None, contact_force: Any = None,
             contour: Any = None, *, force_point: Any = None) -> None:
        """Draw one frame.

        Args:
            pose: the platform pose, a :class:`pinocchio.SE3` (or 4×4 matrix).
            leg_forces: (6,) axial leg forces, tension positive [N]; None: 0.
            contact_force: (3,) the force the robot exerts on its environment,
                world axes [N] (the log's fx, fy, fz); None hides the arrow.
            contour: the contour traced so far in the platform frame [m]:
                (n, 3) points, or (n, 2) points (u, v) drawn at the tool's
                height; or one point, (3,) or (2,), added to the viewer's own
                trace (:meth:`add_trace`); None leaves the drawn contour as it
                is, but for the points :meth:`add_trace` added since.
            force_point: (3,) world point of the arrow's tail [m]; default the
                tool's position, else the crank's handle.

        Raises:
            ViewerClosedError: the viewer was closed.
            InputShapeError, NonFiniteError, NotARotationError, InvalidPoseError:
                malformed input (a NaN pose, wrong shapes, ...).
            ConfigurationError: a contact force with no tool nor crank shown,
                nor ``force_point``.
        """
        if self._closed:
            raise ViewerClosedError("the viewer is closed")
        p, R = split_pose(pose)
        f = np.zeros(6) if leg_forces is None else as_array(leg_forces, "leg_forces", (6,))
        F = None if contact_force is None else as_array(contact_force, "contact_force", (3,))
        point = None if force_point is None else as_array(force_point, "force_point", (3,))
        if F is not None and point is None:
            if self.tool_position is not None:
                point = self.tool_position
            elif self.crank is not None:
                point = p + R @ self.crank.handle
            else:
                raise ConfigurationError("a contact force is drawn at the tool: show the tool "
                                         "first (show_objects(tool_position=...)) or pass "
                                         "force_point", key="contact_force")
        pts = None if contour is None else self._contour_points(contour, p, R)
        if pts is None and not self._trace_drawn:
            pts = (self._trace.points, self._trace.points)
        H = np.eye(4)
        H[:3, :3], H[:3, 3] = R, p
        self._node(PLATFORM).set_transform(H)
        self._draw_legs(p + self.geometry.platform_points @ R.T, f)
        self._draw_arrow(point, F)
        if pts is not None:
            self._contour.draw(*pts)
            self._trace_drawn = True
        if self.crank is not None:
            handle = p + R @ self.crank.handle
            self._node(f"{CRANK}/arm").set_transform(segments(
                self.crank.centre[None], handle[None], np.array([0.002]))[0])
        self.frames += 1

    def add_trace(self, point: Any, pose: Any) -> None:
        """Add one point to the viewer's traced contour, without drawing: the
        next :meth:`draw` shows it.

        Args:
            point: (u, v) in the platform frame [m], drawn at the tool's
                height at ``pose``; or (3,), the point in the platform frame.
            pose: the platform's pose when the point was traced
                (:class:`pinocchio.SE3` or 4×4 matrix).

        Raises:
            ViewerClosedError: the viewer was closed.
            InputShapeError, NonFiniteError: a malformed point or pose.
        """
        if self._closed:
            raise ViewerClosedError("the viewer is closed")
        p, R = split_pose(pose)
        self._add_trace(point, p, R)

    def _add_trace(self, point: Any, p: np.ndarray, R: np.ndarray) -> None:
        q = as_array(point, "contour", (2,) if np.shape(point) == (2,) else (3,))
        self._trace.append(q if len(q) == 3 else (*q, self._tool_height(p, R)))
        self._trace_drawn = False

    def _contour_points(self, contour: Any, p: np.ndarray,
                        R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = np.asarray(contour, dtype=float)
        if c.ndim == 1:  # one point, added to the viewer's trace
            self._add_trace(c, p, R)
            points = self._trace.points
            return points, points
        self._trace.clear()
        if c.ndim == 2 and c.shape[1] == 2:
            key = as_array(c, "contour", (None, 2))
            return key, np.column_stack([key, np.full(len(key), self._tool_height(p, R))])
        key = as_array(c, "contour", (None, 3))
        return key, key

    def _tool_height(self, p: np.ndarray, R: np.ndarray) -> float:
        """z of the tool in the platform frame [m] (the object's mid-height
        when no tool is shown, else 0)."""
        if self.tool_position is not None:
            return float(R[:, 2] @ (self.tool_position - p))
        if self.outline is not None:
            return 0.5 * (self.outline.z_min + self.outline.z_max)
        return 0.0

    def _draw_legs(self, B: np.ndarray, f: np.ndarray) -> None:
        A = self.geometry.base_points
        H = segments(A, B, _LEG_RADIUS * leg_radius_scales(f))
        colours = np.round(force_colours(f, self.force_range) * 255.0) / 255.0
        for i in range(6):
            path = f"{LEGS}/leg{i + 1}"
            node = self._node(path)
            node.set_transform(H[i])
            colour = (*colours[i].tolist(), 1.0)
            if colour != self._colours[i]:
                node.set_property("color", list(colour))
                self._colours[i] = colour

    def _draw_arrow(self, point: np.ndarray | None, F: np.ndarray | None) -> None:
        length = 0.0 if F is None else float(np.linalg.norm(F)) * self.arrow_scale
        visible = point is not None and F is not None and length > 1e-4
        if visible != self._arrow_visible:
            self._node(FORCE).set_property("visible", visible)
            self._arrow_visible = visible
        if not visible or F is None or point is None:
            return
        head = min(_ARROW_HEAD, 0.4 * length)
        shaft = length - head
        H = np.eye(4)
        H[:3, :3] = y_to((F / np.linalg.norm(F))[None])[0]
        H[:3, 3] = point
        self._node(FORCE).set_transform(H)
        self._node(f"{FORCE}/shaft").set_transform(along_y(shaft, 0.5 * shaft))
        self._node(f"{FORCE}/head").set_transform(along_y(head, shaft + 0.5 * head))

    def clear_contour(self) -> None:
        """Remove the traced contour (and forget the points added one by one)."""
        self._contour.clear()
        self._trace.clear()
        self._trace_drawn = True

    # -- live --------------------------------------------------------------------------

    def live(self, clock: Callable[[], float], rate: float = LIVE_RATE) -> LiveView:
        """A drawer of one run at a bounded rate (:class:`~gauche_pin.viz.live.LiveView`):
        its ``draw`` takes this viewer's arguments, and sends at most ``rate``
        frames per second of robot time (read from ``clock`` [s]) and of wall
        time [Hz]; ``flush()`` draws the last frame. :meth:`Task.run
        <gauche_pin.tasks.Task.run>` draws with it."""
        return LiveView(self, clock, rate)

    def follow(self, emulator: Emulator, every: float | None = None,
               max_rate: float | None = 30.0) -> Callable[[], None]:
        """Draw the emulator's true state live, as it runs
        (:mod:`gauche_pin.viz.live`).

        Shows the emulator's contacts (:meth:`show_contacts`), then subscribes
        to its truth every ``every`` seconds of simulated time (default: every
        link period). Each sample adds the tool's point (platform frame) to the
        contour; a frame is drawn at most ``max_rate`` times per second of wall
        time (None: every sample).

        Returns:
            A function that stops following; it draws the last sample first.
        """
        follower = Follower(self, max_rate)
        self.show_contacts(emulator.contacts)
        unsubscribe = emulator.subscribe(follower, every)

        def stop() -> None:
            unsubscribe()
            follower.flush()
            if stop in self._unsubscribers:
                self._unsubscribers.remove(stop)

        self._unsubscribers.append(stop)
        return stop

    # -- serving -----------------------------------------------------------------------

    @property
    def url(self) -> str | None:
        """The viewer page with its token, ``http://127.0.0.1:PORT/TOKEN/``
        (None when headless)."""
        return None if self.server is None else str(self.server.url)

    @property
    def scene(self) -> SceneCache:
        """The scene as a browser would hold it now."""
        cache: SceneCache = self.window.scene
        return cache

    def open(self) -> bool:
        """Open the viewer page in the user's web browser (True when one opened)."""
        if self.url is None:
            raise ConfigurationError("a headless viewer (open_server=False) has no page",
                                     key="open_server")
        return webbrowser.open(self.url, new=2)

    def close(self) -> None:
        """Stop following, stop the server and free its port (idempotent)."""
        for stop in list(self._unsubscribers):
            stop()
        self._closed = True
        if self.server is not None:
            self.server.stop()

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._closed

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()

    def __repr__(self) -> str:
        where = self.url if self.url is not None else "headless"
        return f"<Viewer {self.geometry.name!r} {where}, {self.frames} frame(s)>"
