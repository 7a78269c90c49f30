"""Drawing a run live: a task's frames at a bounded rate, and an emulator's truth.

:class:`LiveView` is what :meth:`Task.run <gauche_pin.tasks.Task.run>` draws
a run with (:meth:`Viewer.live <gauche_pin.viz.Viewer.live>`). The task's
loop offers a frame every control cycle (16 ms of robot time on the
shared-memory link, many times faster than real time on the emulator); a
frame is sent to the browser only when at least ``1/rate`` has passed both
in robot time and in wall time since the last one sent, so at most
:data:`LIVE_RATE` frames go per second of either (drawing every cycle made a
run 2.4× slower). The contour points of the frames not sent are kept (the
trace stays complete), and :meth:`LiveView.flush` draws the last frame
offered, so the scene ends on the run's last state.

:class:`Follower` follows an emulator's ground truth as it runs.

:class:`Follower` is the callback a :class:`~gauche_pin.viz.Viewer`
subscribes to :meth:`Emulator.subscribe
<gauche_pin.hardware.Emulator.subscribe>` (see :meth:`Viewer.follow
<gauche_pin.viz.Viewer.follow>`). Each sample of the truth
(:class:`~gauche_pin.hardware.TruthState`):

* adds the tool's point in the platform frame, Rᵀ(tool − p) [m], to the
  contour (every sample, so the trace is complete);
* is drawn, at most ``max_rate`` times per second of wall time (an emulator
  runs faster than real time; a browser need not see every millisecond); a
  sample that was not drawn is kept, and :meth:`Follower.flush` draws it,
  so the scene ends on the last state.

The arrow shows the force the robot exerts on its environment: the opposite
of the contacts' total force on the platform (``ContactInfo.force``), drawn at
the tool, or at the contact point when there is no tool (a crank's handle).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from .._checks import as_scalar
from ..errors import ConfigurationError
from .contour import PointBuffer

if TYPE_CHECKING:  # pragma: no cover
    from ..hardware.truth import TruthState
    from .scene import Viewer

__all__ = ["LIVE_RATE", "Follower", "LiveView"]

LIVE_RATE = 25.0
"""The most frames a live run sends per second of robot time, and per second
of wall time [Hz]."""


class LiveView:
    """Draws a run's frames in ``viewer`` at a bounded rate (module doc).

    Args:
        viewer: the viewer.
        clock: the robot's time [s] (``lambda: robot.time``).
        rate: at most this many frames per second of robot time and of wall
            time [Hz].
        wall_clock: the wall clock [s] (default :func:`time.monotonic`).

    Attributes:
        offered: frames offered (:meth:`draw` calls).
        sent: frames drawn in the viewer.

    Raises:
        ConfigurationError: ``rate`` is not > 0, or ``clock`` not callable.
    """

    def __init__(self, viewer: Viewer, clock: Callable[[], float], rate: float = LIVE_RATE,
                 wall_clock: Callable[[], float] = time.monotonic) -> None:
        r = as_scalar(rate, "rate")
        if not r > 0.0:
            raise ConfigurationError(f"rate must be > 0 Hz, got {rate!r}", key="rate")
        if not callable(clock) or not callable(wall_clock):
            raise ConfigurationError("clock and wall_clock must be callables returning seconds",
                                     key="clock")
        self.viewer = viewer
        self.period = 1.0 / r  # [s], of robot time and of wall time
        self._clock, self._wall = clock, wall_clock
        self._last = (-np.inf, -np.inf)  # (robot, wall) time of the last frame sent [s]
        self._pending: tuple[tuple[Any, ...], Any] | None = None
        self.offered = 0
        self.sent = 0

    def draw(self, pose: Any, leg_forces: Any = None, contact_force: Any = None,
             contour: Any = None, *, force_point: Any = None) -> None:
        """Offer one frame (the arguments of :meth:`Viewer.draw
        <gauche_pin.viz.Viewer.draw>`); it is drawn if the last frame sent is
        ``1/rate`` old in robot time and in wall time, else kept as the
        pending one. A single contour point is added to the trace either way.

        Raises:
            ViewerClosedError: the viewer was closed.
        """
        self.offered += 1
        if contour is not None and np.ndim(contour) == 1:
            self.viewer.add_trace(contour, pose)  # every point, drawn with the next frame
            contour = None
        now = (float(self._clock()), float(self._wall()))
        # A frame is due once a period has passed on both clocks (within a
        # microsecond: the robot's time is a sum of periods).
        due = self.period - 1e-6
        if now[0] - self._last[0] < due or now[1] - self._last[1] < due:
            if self._pending is not None and contour is None:
                contour = self._pending[0][3]  # keep a whole contour offered before
            self._pending = ((pose, leg_forces, contact_force, contour), force_point)
            return
        self._last, self._pending = now, None
        self._send((pose, leg_forces, contact_force, contour), force_point)

    def flush(self) -> None:
        """Draw the last frame offered if it was not drawn (the run's end)."""
        pending, self._pending = self._pending, None
        if pending is not None:
            self._send(*pending)

    def _send(self, frame: tuple[Any, ...], force_point: Any) -> None:
        self.viewer.draw(*frame, force_point=force_point)
        self.sent += 1


class Follower:
    """Draws samples of an emulator's truth in ``viewer`` (module doc).

    Args:
        viewer: the viewer.
        max_rate: at most this many frames per second of wall time [Hz];
            None draws every sample.

    Raises:
        ConfigurationError: ``max_rate`` is not > 0.
    """

    def __init__(self, viewer: Viewer, max_rate: float | None = 30.0) -> None:
        rate = None if max_rate is None else as_scalar(max_rate, "max_rate")
        if rate is not None and not rate > 0.0:
            raise ConfigurationError(f"max_rate must be > 0 Hz or None, got {max_rate!r}",
                                     key="max_rate")
        self.viewer = viewer
        self.period = 0.0 if rate is None else 1.0 / rate  # [s] of wall time
        self.trace = PointBuffer()
        """The tool's points so far, platform frame [m]."""
        self._last = -np.inf
        self._pending: TruthState | None = None

    def __call__(self, truth: TruthState) -> None:
        """Record one sample; draw it unless the last frame is too recent."""
        viewer = self.viewer
        if viewer.closed:
            return
        tool = viewer.tool_position
        if tool is not None:
            self.trace.append(truth.pose.rotation.T @ (tool - truth.pose.translation))
        now = time.monotonic()
        if now - self._last < self.period:
            self._pending = truth
            return
        self._last, self._pending = now, None
        self._draw(truth)

    def flush(self) -> None:
        """Draw the last sample if it was not drawn."""
        pending, self._pending = self._pending, None
        if pending is not None and not self.viewer.closed:
            self._draw(pending)

    def _draw(self, truth: TruthState) -> None:
        force = np.zeros(3)
        point = None
        for info in truth.contacts:
            if info.active:
                force -= info.force  # the contacts' force on the platform, reversed
                point = info.point
        if self.viewer.tool_position is not None:
            point = self.viewer.tool_position
        self.viewer.draw(truth.pose, truth.leg_forces, force if point is not None else None,
                         self.trace.points if len(self.trace) else None, force_point=point)
