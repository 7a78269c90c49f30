"""The line-fit strategy of contour following (RR-1003 §2.5).

"At each point the line that best fits the contour points already found is
computed. If the current point lies at a small distance from this line, the
force-controlled direction is given by the line's normal instead of the
force measurement. Otherwise the estimation of the line starts again with
the current point as first point."

One guard is added: the line's normal is used only while the measured
force stays within ``max_angle`` of it. In a re-entrant corner the tool
stops at the end of the line, so the point stays on it, but the force turns
towards the new face; following the old normal there would push into that
face for ever (observed on the coil's notches without the guard).

:class:`LineFit` is a contact-direction hook for
:class:`~gauche_pin.control.HybridForceController`. It works in the
object's frame (the platform frame), on the contour traced by the fixed tool
u = Rᵀ(tool − p): a total-least-squares line through the points since the
last restart, kept as running sums so each cycle costs O(1).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...control.hybrid import ContactState
from ...errors import ConfigurationError

__all__ = ["LineFit"]


class LineFit:
    """Use a fitted line's normal on straight parts of the contour.

    Args:
        tool_position: (3,) world position of the fixed tool [m].
        tolerance: largest distance of the current point to the line for
            the line's normal to be used [m] (and for the point to join it).
        min_points: points the line needs before it is used.
        min_length: extent along the line the points need [m].
        max_angle: largest angle between the measured force and the line's
            normal for the normal to be used [rad].

    Attributes:
        active: whether the last call returned the line's normal.
        restarts: times the estimation started again.
    """

    def __init__(self, tool_position: Any, tolerance: float = 2e-4, min_points: int = 20,
                 min_length: float = 2e-3, max_angle: float = 0.5) -> None:
        tool = np.asarray(tool_position, dtype=float)
        if tool.shape != (3,) or not np.all(np.isfinite(tool)):
            raise ConfigurationError(f"tool_position must be a finite 3-vector, got "
                                     f"{tool_position!r}", key="tool_position")
        for key, value in (("tolerance", tolerance), ("min_length", min_length),
                           ("max_angle", max_angle)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise ConfigurationError(f"must be a number > 0, got {value!r}", key=key)
        if max_angle >= math.pi / 2:
            raise ConfigurationError(f"must be below π/2 rad, got {max_angle!r}",
                                     key="max_angle")
        if isinstance(min_points, bool) or not isinstance(min_points, int) or min_points < 2:
            raise ConfigurationError(f"must be an integer ≥ 2, got {min_points!r}",
                                     key="min_points")
        self.tool = tool
        self.tolerance = float(tolerance)
        self.min_points = min_points
        self.min_length = float(min_length)
        self._cos_max = math.cos(max_angle)
        self.active = False
        self.restarts = 0
        self._reset()

    def _reset(self) -> None:
        self._n = 0
        self._sum = np.zeros(2)
        self._outer = np.zeros((2, 2))

    def line(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(centroid, unit direction) of the current line in the object's
        frame [m], or None while it has too few points or too little extent."""
        if self._n < self.min_points:
            return None
        mean = self._sum / self._n
        cov = self._outer / self._n - np.outer(mean, mean)
        w, V = np.linalg.eigh(cov)
        direction = V[:, 1]
        extent = 2.0 * math.sqrt(max(w[1], 0.0)) * math.sqrt(3.0)  # uniform points: √12·σ
        if extent < self.min_length:
            return None
        return mean, direction

    def __call__(self, state: ContactState) -> np.ndarray | None:
        """The force direction to use (unit, world axes), or None for the
        measured one."""
        R = state.pose.rotation
        point = (R.T @ (self.tool - state.pose.translation))[:2]  # the contour point (u, v)
        fitted = self.line()
        self.active = False
        result = None
        if fitted is not None:
            mean, direction = fitted
            offset = point - mean
            distance = abs(offset[0] * direction[1] - offset[1] * direction[0])
            normal = R @ np.array([-direction[1], direction[0], 0.0])
            along = float(normal @ state.force)
            if along < 0.0:  # the measured force's side
                normal, along = -normal, -along
            magnitude = float(np.linalg.norm(state.force))
            if distance > self.tolerance or along < self._cos_max * magnitude:
                self._reset()  # off the line, or another face: start again from here
                self.restarts += 1
            else:
                self.active = True
                result = normal
        self._n += 1
        self._sum += point
        self._outer += np.outer(point, point)
        return result
