"""Following the emulator live: its ground truth, drawn as it runs.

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
from typing import TYPE_CHECKING

import numpy as np

from .._checks import as_scalar
from ..errors import ConfigurationError
from .contour import PointBuffer

if TYPE_CHECKING:  # pragma: no cover
    from ..hardware.truth import TruthState
    from .scene import Viewer

__all__ = ["Follower"]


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
