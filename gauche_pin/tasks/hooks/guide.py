"""A polygon model as the reference of a second pass (RR-1003 §2.6, end).

"Such a polygonal approximation can then be given as the reference
trajectory of the main gauche, the force feedback only making position
corrections around this trajectory for a better control of the contact
forces." :class:`PolygonGuide` is a contact-direction hook for
:class:`~gauche_pin.control.HybridForceController`: at each contact cycle
it gives the normal of the model's edge nearest to the traced point, so
that the controller moves along the model's tangent at V_d and corrects
the force along its normal (V_n), instead of taking both directions from the
measured force, which friction tilts by atan μ.

As for the line fit, the model's normal is only used while the measured
force stays within ``max_angle`` of it: in a re-entrant corner the tool
stops at a vertex, where the nearest edge may be the one just left, and the
measured force (between both faces' normals) is what gets it round.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...control.hybrid import ContactState
from ...errors import ConfigurationError
from ..post.polygon import ReferencePath

__all__ = ["PolygonGuide"]


class PolygonGuide:
    """The reference path's normal as the force direction.

    Args:
        path: the model as a reference path (object frame), e.g.
            ``reference_trajectory(fit_polygon(points), offset=0.0)`` of the
            first pass's contact points (the tool's centre path).
        tool_position: (3,) world position of the fixed tool [m].
        max_distance: farther than this from the path [m] the measured
            force's direction is kept (the model does not describe there).
        max_angle: largest angle between the measured force and the model's
            normal for the normal to be used [rad].

    Attributes:
        active: whether the last call returned the model's normal.
    """

    def __init__(self, path: ReferencePath, tool_position: Any, max_distance: float = 1e-3,
                 max_angle: float = 0.5) -> None:
        if not isinstance(path, ReferencePath):
            raise ConfigurationError(f"path must be a ReferencePath, got {type(path).__name__}",
                                     key="path")
        tool = np.asarray(tool_position, dtype=float)
        if tool.shape != (3,) or not np.all(np.isfinite(tool)):
            raise ConfigurationError(f"tool_position must be a finite 3-vector, got "
                                     f"{tool_position!r}", key="tool_position")
        if not (isinstance(max_distance, int | float) and 0.0 < max_distance < 0.05):
            raise ConfigurationError(f"max_distance must be in (0, 0.05) m, got "
                                     f"{max_distance!r}", key="max_distance")
        if not (isinstance(max_angle, int | float) and 0.0 < max_angle < math.pi / 2):
            raise ConfigurationError(f"max_angle must be in (0, π/2) rad, got {max_angle!r}",
                                     key="max_angle")
        self._cos_max = math.cos(max_angle)
        self.path = path
        self.tool = tool
        self.max_distance = float(max_distance)
        self.active = False

    def __call__(self, state: ContactState) -> np.ndarray | None:
        """The model's normal at the traced point (unit, world axes), or None."""
        R = state.pose.rotation
        point = (R.T @ (self.tool - state.pose.translation))[:2]
        gaps = np.hypot(*(self.path.points - point).T)
        k = int(np.argmin(gaps))
        self.active = False
        if gaps[k] > self.max_distance:
            return None
        nx, ny = self.path.normals[k].tolist()
        normal = R @ np.array([nx, ny, 0.0])
        along = float(normal @ state.force)
        if along < 0.0:
            normal, along = -normal, -along
        if along < self._cos_max * float(np.linalg.norm(state.force)):
            return None  # another face pushes too: the measured direction
        self.active = True
        return normal
