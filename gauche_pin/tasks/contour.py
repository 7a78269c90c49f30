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
from pathlib import Path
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
from .log import RunLog

__all__ = ["REPORT_FIGURES", "REPORT_FIGURE_NUMBERS", "ContourParams", "ContourTask",
           "report_figure_numbers"]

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


REPORT_FIGURE_NUMBERS: dict[str, dict[str, dict[str, str]]] = {
    "contactor_coil": {
        "serial_link": {"contour": "2.16", "force": "2.17", "filtered": "2.18", "band": "2.22"},
        "shared_memory": {"contour": "2.19", "force": "2.20", "filtered": "2.21",
                          "band": "2.22"},
    },
    "wooden_block": {
        "shared_memory": {"contour": "2.23", "filtered": "2.24", "force": "2.25", "band": "2.26"},
    },
    "flat_spanner": {
        "serial_link": {"contour": "2.27", "force": "2.28", "filtered": "2.29", "band": "2.30"},
    },
}
"""The report's figures of each contour run (§2.5.1), by object and link:
the coil on both links (Figs 2.16-2.18 serial, 2.19-2.21 bus-to-bus, 2.22
its force band), the wood on the bus-to-bus link (2.23-2.26), the spanner
on the serial link (2.27-2.30). A run on another link is drawn as the
object's figures of the report's link, its title naming its own."""


def report_figure_numbers(object_: str, link: str) -> dict[str, str]:
    """The report's figure numbers of a contour run of ``object_`` on the
    ``link`` preset (the object's on the report's link when the report has
    none for that one; none for an unknown object)."""
    by_link = REPORT_FIGURE_NUMBERS.get(object_, {})
    if link in by_link:
        return dict(by_link[link])
    return dict(next(iter(by_link.values()))) if by_link else {}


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

    def figures(self, log: RunLog, folder: Path) -> list[Path]:
        """The report's figures of the run (§2.5.1), named after their
        numbers in the report for this object and link."""
        from .post.plots import plot_all_contour

        robot = log.metadata.get("robot")
        robot = robot if isinstance(robot, dict) else {}
        server = robot.get("server")
        link = robot.get("preset") or (server.get("preset") if isinstance(server, dict) else "")
        numbers = report_figure_numbers(self.params.object, str(link or "").split("+")[0])
        return list(plot_all_contour(log, folder, numbers=numbers))

    def report_figures(self) -> dict[str, float]:
        return REPORT_FIGURES.get(self.params.object, {})
