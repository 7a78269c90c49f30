"""Contour following (RR-1003 §2.5): a fixed tool traces an object on the platform.

"A point is fixed in space and the manipulator is commanded so that this
point sweeps the contour of an object fixed on the platform." The hybrid
force/position controller (§2.2) presses the object on the tool with F_d
and slides along it at V_d in the operator's sense of rotation; the first
contact is searched with an initial velocity guarded by a distance, a lost
contact is found again by the strategy of Figs 2.13-2.14
(:class:`~gauche_pin.tasks.hooks.recovery.ContactRecovery`), straight parts may
use a fitted line's normal (:class:`~gauche_pin.tasks.hooks.linefit.LineFit`),
and the run stops after a contour length.

The contour is logged as the robot sees it: the tool's point in the
object's frame from the estimated pose, u = Rᵀ(tool − p).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from .._config import param
from ..control import HybridForceController
from ..errors import ConfigurationError
from ..geometry import Geometry
from ..hardware.interface import Robot
from ..simulation.outline import OUTLINES
from ..simulation.scene import ObjectScene, check_object
from .base import TaskParams
from .following import FollowingTask, tool_on_object
from .hooks.linefit import LineFit

__all__ = ["REPORT_FIGURES", "ContourParams", "ContourTask"]

REPORT_FIGURES: dict[str, dict[str, float]] = {
    "contactor_coil": {"band_2.5_7.5": 49.4, "band_4.5_5.5": 12.1, "mean_all": 5.64,
                       "mean_contact": 6.68, "excess": 33.0},
    "wooden_block": {"band_2.5_7.5": 70.0, "band_4.5_5.5": 26.0, "mean_all": 4.67,
                     "mean_contact": 5.8},
    "flat_spanner": {"mean_all": 6.41, "mean_contact": 7.62},
}
"""The report's statistics (§2.5.1): the coil on the bus-to-bus link (the
serial link gave 5.54 N, 7.74 N and a 72 % excess at F_d = 4.5 N), the wood
on the bus-to-bus link, the spanner on the serial link."""


@dataclasses.dataclass(frozen=True)
class ContourParams(TaskParams):
    """The ``[task]`` keys of a contour-following run (SI units).

    Attributes:
        object: ``"contactor_coil"``, ``"wooden_block"`` or ``"flat_spanner"``
            (:data:`~gauche_pin.simulation.outline.OUTLINES`).
        start: (u, v) the tool's start in the object's frame [m], outside
            the outline, e.g. just off a face on the search direction.
        tool_height: the tool's height in the object's frame [m], within
            the object's thickness.
        stop_distance: contour length to follow [m] (the stop criterion).
        recovery_angle: θ of Figs 2.13-2.14 [rad].
        recovery_length: L of Fig. 2.14 [m].
        line_fit: use the line-fit strategy of §2.5.
        line_fit_tolerance: distance to the fitted line under which its
            normal is used [m].
        line_fit_points: points the line needs first.
        r_tool: radius of the tool's tip [m] (a grinder's, §2.5.1).
        tool_stiffness: normal stiffness of the tool and its holder [N/m]
            (§2.5.1: the holder is compliant; 2e4 N/m is 0.25 mm at 5 N).

    And those of :class:`~gauche_pin.tasks.base.TaskParams` (name,
    preset, seed, max_time, calibration).
    """

    object: str = "wooden_block"
    start: tuple[float, float] = param((0.0, -0.0225), unit="m")
    tool_height: float = param(0.015, unit="m")
    stop_distance: float = param(0.2, unit="m", gt=0.0, le=10.0)
    recovery_angle: float = param(0.5, unit="rad", gt=0.0, lt=math.pi)
    recovery_length: float = param(0.004, unit="m", gt=0.0, le=0.05)
    line_fit: bool = False
    line_fit_tolerance: float = param(3e-4, unit="m", gt=0.0, le=0.01)
    line_fit_points: int = param(25, ge=3)
    r_tool: float = param(2e-3, unit="m", gt=0.0, le=0.02)
    tool_stiffness: float = param(2e4, unit="N/m", ge=1e2, le=1e7)

    def check(self) -> None:
        super().check()
        check_object(self.object)
        outline = OUTLINES[self.object]()
        if not outline.z_min <= self.tool_height <= outline.z_max:
            raise ConfigurationError(
                f"must lie within the object's thickness [{outline.z_min}, {outline.z_max}] m, "
                f"got {self.tool_height!r}", key="tool_height")
        inside = float(outline.signed_distance(np.array([self.start]))[0][0])
        if not inside > self.r_tool:
            raise ConfigurationError(
                f"must be outside the {self.object} by more than the tool's radius "
                f"{self.r_tool} m (it is {inside:.4g} m from the outline), got {self.start!r}",
                key="start")


class ContourTask(FollowingTask):
    """Contour following of §2.5 (see the module docstring)."""

    kind = "contour"
    Params = ContourParams

    def scene(self, geometry: Geometry) -> ObjectScene:
        """The object on the platform and the tool fixed at the start point of
        the object's frame, the platform at its nominal pose."""
        p = self.params
        tool = geometry.nominal_pose.act(np.array([*p.start, p.tool_height]))
        return ObjectScene(p.object, tuple(tool.tolist()), p.r_tool, p.tool_stiffness)

    def tool_position(self, robot: Robot) -> np.ndarray:
        """Where the operator put the tool, base frame [m] (the scene's)."""
        return np.array(self.scene(robot.geometry).tool_position)

    def traced_point(self, robot: Robot) -> Callable[[pin.SE3], np.ndarray]:
        return tool_on_object(self.tool_position(robot))

    def configure(self, controller: HybridForceController, robot: Robot) -> None:
        """The recovery, and the line fit of §2.5 when asked."""
        super().configure(controller, robot)
        p = self.params
        if p.line_fit:
            controller.contact_direction = LineFit(self.tool_position(robot),
                                                   p.line_fit_tolerance, p.line_fit_points)

    def metadata(self, robot: Robot) -> dict[str, Any]:
        p = self.params
        return {"object": p.object, "tool_position": self.tool_position(robot).tolist(),
                "r_tool": p.r_tool, "tool_height": p.tool_height}

    def report_figures(self) -> dict[str, float]:
        return REPORT_FIGURES.get(self.params.object, {})
