"""Turning a crank whose centre is unknown (RR-1003 §2.8, Figs 2.34-2.35).

"The manipulator must turn a crank whose handle it holds without knowing
where the centre of rotation is. The contour-following program is directly
usable." The platform holds the handle at C; the hybrid force controller
keeps F_d along the crank's radial reaction (the measured force direction)
and moves along its orthogonal, so the handle goes round the circle. The
first force is made by an initial velocity (pulling the handle off its
circle), guarded by a distance. The run stops after a path length.

The log's ``u, v`` columns are the handle's world (x, y) from the estimated
pose; :func:`~gauche_pin.tasks.post.circle.fit_circle` on them estimates the
crank's centre and radius, which the statistics compare with the scene the
operator installed; the angle turned is the estimate's too, the handle's
path unwrapped about the fitted centre.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .._config import param
from ..errors import ConfigurationError
from ..geometry import Geometry
from ..hardware.interface import Robot
from ..simulation.scene import CrankScene
from .base import TaskResult
from .following import FollowingParams, FollowingTask
from .log import RunLog

__all__ = ["CrankParams", "CrankTask"]


@dataclasses.dataclass(frozen=True)
class CrankParams(FollowingParams):
    """The ``[task]`` keys of a crank run (SI units).

    Attributes:
        centre: (x, y) of the crank's axis from C at the nominal pose, world
            axes [m]; its length is the crank's radius. The controller is
            not told it.
        friction_torque: Coulomb friction torque of the crank's bearing [N·m].
        stiffness: stiffness holding the handle on its circle [N/m].
        stop_distance: path length of the handle to follow [m] (2π·r for a
            whole turn).

    And those of :class:`~gauche_pin.tasks.following.FollowingParams` (the
    search of Figs 2.13-2.14 and the statistics' contact threshold).
    """

    centre: tuple[float, float] = param((0.0, 0.03), unit="m")
    friction_torque: float = param(0.02, unit="N·m", ge=0.0, le=1.0)
    stiffness: float = param(1e5, unit="N/m", ge=1e3, le=1e7)
    stop_distance: float = param(0.19, unit="m", gt=0.0, le=2.0)

    def check(self) -> None:
        super().check()
        if not 0.005 <= self.radius <= 0.06:
            raise ConfigurationError(
                f"must be 5 to 60 mm from C (the radius; the workspace is ±8 cm), is "
                f"{self.radius * 1e3:.1f} mm: got {self.centre!r}", key="centre")

    @property
    def radius(self) -> float:
        """The crank's radius [m]."""
        return math.hypot(*self.centre)


class CrankTask(FollowingTask):
    """The crank of §2.8 (see the module docstring)."""

    kind = "crank"
    Params = CrankParams
    draw_trace = False  # the handle's world path, not a contour on the platform

    def scene(self, geometry: Geometry) -> CrankScene:
        """The crank, its handle at C and its centre ``centre`` away."""
        p = self.params
        c0 = geometry.nominal_pose.translation
        centre = c0 + np.array([p.centre[0], p.centre[1], 0.0])
        return CrankScene(tuple(centre.tolist()), p.radius, p.friction_torque, p.stiffness)

    def traced_point(self, robot: Robot) -> Callable[[pin.SE3], np.ndarray]:
        return _handle_xy

    def metadata(self, robot: Robot) -> dict[str, Any]:
        scene = self.scene(robot.geometry)
        return {"centre": list(scene.centre), "radius": scene.radius}

    def statistics(self, log: RunLog) -> dict[str, Any]:
        """The circle fitted to the handle's path, against the installed
        crank, the angle turned, and the force statistics."""
        from .post.circle import fit_circle
        from .post.stats import contour_stats

        contact = log["mode"] == 1
        points = log.stack("u", "v")[contact]
        circle = fit_circle(points)
        centre = np.asarray(log.metadata["centre"][:2])
        radius = float(log.metadata["radius"])
        stats = contour_stats(log).as_dict()
        fitted = np.asarray(circle.center)
        stats.update({
            "centre_estimate": fitted.tolist(),
            "radius_estimate": float(circle.radius), "fit_rms": float(circle.rms),
            "centre_error": float(np.linalg.norm(fitted - centre)),
            "radius_error_percent": 100.0 * abs(float(circle.radius) - radius) / radius,
            "turned": turned_angle(points, fitted)})
        return stats

    def figures(self, log: RunLog, folder: Path) -> list[Path]:
        """Figs 2.34-2.35."""
        from .post.plots import plot_crank

        made = plot_crank(log, folder)
        return list(made) if isinstance(made, list | tuple) else [made]

    def details(self, result: TaskResult) -> list[str]:
        s = result.stats
        return [*super().details(result),
                f"  crank centre found within {1e3 * s['centre_error']:.2f} mm, radius within "
                f"{s['radius_error_percent']:.2f} %, turned {s['turned']:.2f} rad"]


def turned_angle(points: Any, centre: Any) -> float:
    """The angle [rad] a path of (n, 2) points turns about ``centre`` (2,):
    its polar angle unwrapped, last minus first (positive counter-clockwise)."""
    P = np.asarray(points, dtype=float) - np.asarray(centre, dtype=float)
    if len(P) < 2:
        return 0.0
    angle = np.unwrap(np.arctan2(P[:, 1], P[:, 0]))
    return float(angle[-1] - angle[0])


def _handle_xy(pose: pin.SE3) -> np.ndarray:
    """The handle (at C) in world x, y [m]."""
    return pose.translation[:2].copy()
