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
from ..simulation.surface import Surface, SurfaceParams
from ..simulation.tooling import Tooling, tooling
from .base import Task
from .following import FollowingParams, FollowingTask, tool_on_object
from .hooks.linefit import LineFit
from .log import RunLog
from .post.report import ReportFigure, ReportRun, link_of

__all__ = ["REPORT_FIGURES", "ContourParams", "ContourTask", "report_figure_numbers"]

_COIL_SERIAL_SPEED = ("La vitesse de déplacement sur le contour est de 0.03 cm/s et la force "
                      "de consigne est 4.5N.")
_COIL_SERIAL_ALL = "La moyenne des forces est de 5.54 N, avec un écart-type de 4.67 N^2 ."
_COIL_SERIAL_CONTACT = "une moyenne de 7.74N et un écart-type de 4.12 N^2 ."
_COIL_SHARED_SPEED = "Dans ce cas la vitesse est de 0.04cm/s, la force de consigne 5N."
_COIL_SHARED_ALL = "La moyenne des forces est de 5.64 N, avec un écart-type de 3.96 N^2 ."
_COIL_SHARED_CONTACT = ("Si on exclut les points où le contact a été perdu on obtient une moyenne "
                        "de 6.68N et un écart-type de 3.68 N^2 .")
_COIL_EXCESS = ("Ainsi l'écart entre la force moyenne lors du contact et la force de consigne "
                "est de 33 % en place des 72 % dans le cas précédent.")
_COIL_BANDS = ("Pour ce qui concerne la bobine 49.4% du contour est suivi avec une force "
               "comprise entre 2.5N et 7.5N (figure 2.22) alors que 12.1% est suivie avec une "
               "force comprise entre 4.5N et 5.5N.")
_WOOD_LINK = "Nous présentons ici seulement les résultats avec la liaison bus à bus."
_WOOD_SPEED = "La force de consigne est 5N, la vitesse sur le contour de 0.04cm/s."
_SPANNER_LINK = "Nous présentons ici seulement les résultats avec la liaison série."
_SPANNER_SPEED = _SPANNER_LINK + " " + _WOOD_SPEED
_WOOD_SPEED = _WOOD_LINK + " " + _WOOD_SPEED
_COIL_SERIAL_LINK = ("La figure 2.16 montre le contour obtenu lorsque le mode de communication "
                     "entre le SUN et le contrôleur est la liaison série.")
_COIL_SHARED_LINK = "Examinons maintenant le résultat obtenue en utilisant la liaison bus à bus."
_WOOD_ALL = ("La moyenne de la force en prenant en compte tous les points vaut 4.67N avec un "
             "écart-type de $2.5 N^2$.")
_WOOD_CONTACT = ("Si l'on tient compte seulement des points de contact on obtient 5.8N avec un "
                 "écart-type de $1.71 N^2$.")
_WOOD_BANDS = ("Dans le cas de nos expériences on obtient que pour la pièce en bois 70 % du "
               "contour est suivi avec une force comprise entre 2.5N et 7.5N (figure 2.26) "
               "alors que 26% du contour est suivi avec une force comprise entre 4.5N et 5.5N.")
_SPANNER_ALL = ("La moyenne de la force en prenant en compte tous les points vaut 6.41N avec un "
                "écart-type de $3.7 N^2$.")
_SPANNER_CONTACT = ("Si l'on tient compte seulement des points de contact on obtient 7.62N avec "
                    "un écart-type de $3.13 N^2$.")
_F = ReportFigure

REPORT_FIGURES: dict[str, tuple[ReportRun, ...]] = {
    "contactor_coil": (
        ReportRun("2.5.1.1", "serial_link", _COIL_SERIAL_LINK, (
            _F("setpoint", 4.5, "N", _COIL_SERIAL_SPEED),
            _F("speed", 0.03, "cm/s", _COIL_SERIAL_SPEED),
            _F("mean_all", 5.54, "N", _COIL_SERIAL_ALL),
            _F("std_all", 4.67, "N^2", _COIL_SERIAL_ALL),
            _F("mean_contact", 7.74, "N", _COIL_SERIAL_CONTACT),
            _F("std_contact", 4.12, "N^2", _COIL_SERIAL_CONTACT),
            _F("excess", 72.0, "%", _COIL_EXCESS)),
            plots=(("contour", "2.16"), ("force", "2.17"), ("filtered", "2.18"),
                   ("band", "2.22"))),
        ReportRun("2.5.1.1", "shared_memory", _COIL_SHARED_LINK, (
            _F("setpoint", 5.0, "N", _COIL_SHARED_SPEED),
            _F("speed", 0.04, "cm/s", _COIL_SHARED_SPEED),
            _F("mean_all", 5.64, "N", _COIL_SHARED_ALL),
            _F("std_all", 3.96, "N^2", _COIL_SHARED_ALL),
            _F("mean_contact", 6.68, "N", _COIL_SHARED_CONTACT),
            _F("std_contact", 3.68, "N^2", _COIL_SHARED_CONTACT),
            _F("excess", 33.0, "%", _COIL_EXCESS),
            _F("band_2.5_7.5", 49.4, "%", _COIL_BANDS),
            _F("band_4.5_5.5", 12.1, "%", _COIL_BANDS)),
            note="the report does not say which link its coil's band shares are of; they "
                 "follow its bus-to-bus run (Figs 2.19-2.21)",
            plots=(("contour", "2.19"), ("force", "2.20"), ("filtered", "2.21"),
                   ("band", "2.22"))),
    ),
    "wooden_block": (
        ReportRun("2.5.1.2", "shared_memory", _WOOD_LINK, (
            _F("setpoint", 5.0, "N", _WOOD_SPEED),
            _F("speed", 0.04, "cm/s", _WOOD_SPEED),
            _F("mean_all", 4.67, "N", _WOOD_ALL),
            _F("std_all", 2.5, "N^2", _WOOD_ALL),
            _F("mean_contact", 5.8, "N", _WOOD_CONTACT),
            _F("std_contact", 1.71, "N^2", _WOOD_CONTACT),
            _F("band_2.5_7.5", 70.0, "%", _WOOD_BANDS),
            _F("band_4.5_5.5", 26.0, "%", _WOOD_BANDS)),
            plots=(("contour", "2.23"), ("filtered", "2.24"), ("force", "2.25"),
                   ("band", "2.26"))),
    ),
    "flat_spanner": (
        ReportRun("2.5.1.3", "serial_link", _SPANNER_LINK, (
            _F("setpoint", 5.0, "N", _SPANNER_SPEED),
            _F("speed", 0.04, "cm/s", _SPANNER_SPEED),
            _F("mean_all", 6.41, "N", _SPANNER_ALL),
            _F("std_all", 3.7, "N^2", _SPANNER_ALL),
            _F("mean_contact", 7.62, "N", _SPANNER_CONTACT),
            _F("std_contact", 3.13, "N^2", _SPANNER_CONTACT)),
            plots=(("contour", "2.27"), ("force", "2.28"), ("filtered", "2.29"),
                   ("band", "2.30"))),
    ),
}
"""The report's statistics of its contour runs (§2.5.1), by object, one
:class:`~gauche_pin.tasks.post.report.ReportRun` per link it ran on: the
coil on both links (§2.5.1.1: the serial link at F_d 4.5 N and 0.03 cm/s,
the bus-to-bus link at 5 N and 0.04 cm/s), the wood on the bus-to-bus link
only (§2.5.1.2), the spanner on the serial link only (§2.5.1.3). Each number
carries the report's sentence it is printed in, each run the numbers of its
figures: the coil's 2.16-2.18 (serial) and 2.19-2.21 (bus-to-bus) with its
force band 2.22, the wood's 2.23-2.26, the spanner's 2.27-2.30."""


def report_figure_numbers(object_: str, link: str) -> dict[str, str]:
    """The report's figure numbers of a contour run of ``object_`` on the
    ``link`` preset, by plot kind (:attr:`ReportRun.plots`): those of the
    report's run on that link, or of its first run of the object when it has
    none on that link (the figures' titles name the run's own link); none for
    an object the report does not show."""
    runs = REPORT_FIGURES.get(object_, ())
    run = next((r for r in runs if r.link == link), runs[0] if runs else None)
    return dict(run.plots) if run is not None else {}


@dataclasses.dataclass(frozen=True)
class ContourParams(FollowingParams):
    """The ``[task]`` keys of a contour-following run (SI units).

    Attributes:
        object: ``"contactor_coil"``, ``"wooden_block"`` or ``"flat_spanner"``
            (:data:`~gauche_pin.simulation.outline.OUTLINES`).
        start: (u, v) the tool's start in the object's frame [m], outside
            the outline, e.g. just off a face on the search direction.
        tool_height: the tool's height in the object's frame [m], within
            the object's thickness.
        stop_distance: contour length to follow [m] (the stop criterion; with
            ``close_contour``, the longest).
        close_contour: stop once round, when the tool comes back within
            ``closure_tolerance`` of where contact began ("contour closed").
        closure_tolerance: that distance [m].
        line_fit: use the line-fit strategy of §2.5.
        line_fit_tolerance: distance to the fitted line under which its
            normal is used [m].
        line_fit_points: points the line needs first.
        r_tool: radius of the tool's tip [m] (a grinder's, §2.5.1).
        tool_stiffness: normal stiffness of the tool's holder [N/m]
            (§2.5.1: the holder is compliant; 2e4 N/m is 0.25 mm at 5 N).
        holder_damping, holder_lateral_stiffness, holder_lateral_damping:
            the rest of the holder (see
            :class:`~gauche_pin.simulation.scene.ObjectScene`).
        surface: the object's imperfections, TOML table ``[task.surface]``
            (:class:`~gauche_pin.simulation.surface.SurfaceParams`); its
            ``seed`` defaults to the run's.

        Those six not given (None) are the preset's
        (:func:`~gauche_pin.simulation.tooling.tooling`): a 2 mm tip, a
        20 N/mm holder and ideal surfaces on the idealised presets, the
        fitted hardware on ``hardware_1989`` and ``hardware_1989_serial``;
        :meth:`tooling` resolves them. A ``[task.surface]`` table replaces
        the preset's surface as a whole.

    And those of :class:`~gauche_pin.tasks.following.FollowingParams` (the
    search of Figs 2.13-2.14, the statistics' contact threshold) and of
    :class:`~gauche_pin.tasks.base.TaskParams` (name, preset, seed,
    max_time, calibration).
    """

    object: str = "wooden_block"
    start: tuple[float, float] = param((0.0, -0.0225), unit="m")
    tool_height: float = param(0.015, unit="m")
    stop_distance: float = param(0.2, unit="m", gt=0.0, le=10.0)
    close_contour: bool = False
    closure_tolerance: float = param(1e-3, unit="m", gt=0.0, le=0.01)
    line_fit: bool = False
    line_fit_tolerance: float = param(3e-4, unit="m", gt=0.0, le=0.01)
    line_fit_points: int = param(25, ge=3)
    r_tool: float | None = param(None, unit="m", gt=0.0, le=0.02)
    tool_stiffness: float | None = param(None, unit="N/m", ge=1e2, le=1e7)
    holder_damping: float | None = param(None, unit="N·s/m", ge=0.0, le=1e4)
    holder_lateral_stiffness: float | None = param(None, unit="N/m", ge=1e2, le=1e7)
    holder_lateral_damping: float | None = param(None, unit="N·s/m", ge=0.0, le=1e4)
    surface: SurfaceParams | None = None

    def tooling(self) -> Tooling:
        """The run's tool, holder and surface: the keys given, the others the
        preset's (:func:`~gauche_pin.simulation.tooling.tooling`)."""
        base = tooling(self.preset, self.object)
        given = {f.name: getattr(self, f.name) for f in dataclasses.fields(Tooling)
                 if getattr(self, f.name) is not None}
        return dataclasses.replace(base, **given) if given else base

    def check(self) -> None:
        super().check()
        check_object(self.object)
        hardware = self.tooling()
        try:  # the holder's passivity bound and the magnet edges, named as task keys
            Surface(OUTLINES[self.object](), hardware.surface)
            self._scene((0.0, 0.0, 0.0))
        except ConfigurationError as exc:
            key = exc.key if exc.key is None or exc.key.startswith("holder") \
                else f"surface.{exc.key}"
            raise ConfigurationError(exc.message, key=key) from exc
        outline = OUTLINES[self.object]()
        if not outline.z_min <= self.tool_height <= outline.z_max:
            raise ConfigurationError(
                f"must lie within the object's thickness [{outline.z_min}, {outline.z_max}] m, "
                f"got {self.tool_height!r}", key="tool_height")
        inside = float(outline.signed_distance(np.array([self.start]))[0][0])
        if not inside > hardware.r_tool:
            raise ConfigurationError(
                f"must be outside the {self.object} by more than the tool's radius "
                f"{hardware.r_tool} m (it is {inside:.4g} m from the outline), got {self.start!r}",
                key="start")

    def _scene(self, tool: tuple[float, float, float]) -> ObjectScene:
        """The scene of these keys with the tool at ``tool`` (base frame) [m];
        the surface's realisation is the run's seed unless it gives one."""
        h = self.tooling()
        surface = h.surface
        if surface.seed is None:
            surface = dataclasses.replace(surface, seed=self.seed)
        return ObjectScene(self.object, tool, h.r_tool, h.tool_stiffness, h.holder_damping,
                           h.holder_lateral_stiffness, h.holder_lateral_damping, surface)


class ContourTask(FollowingTask):
    """Contour following of §2.5 (see the module docstring)."""

    kind = "contour"
    Params = ContourParams

    @property
    def handled_object(self) -> str | None:
        """The object followed (``[task]`` ``object``)."""
        return str(self.params.object)

    def on_preset(self, preset: str) -> Task:
        """The same experiment on ``preset``: when its tool's tip has another
        radius, the start moves along the object's normal so that the tip
        starts as far from the object as it did (the shipped starts are
        0.5 mm off a face; a start kept in place would leave a 0.3 mm tip
        2.2 mm off, and the search would run 1.7 mm longer).

        Raises:
            ConfigurationError: an unknown preset, or one whose tip does not
                fit outside the object at the moved start.
        """
        moved = self.replace(preset=preset)
        r_tool = moved.params.tooling().r_tool
        return moved.replace(start=self.start_for_tip(r_tool))

    def start_for_tip(self, r_tool: float) -> tuple[float, float]:
        """The start (u, v) [m] at which a tip of radius ``r_tool`` [m] is as
        far from the object as this task's own tip is at its start: moved by
        the radii's difference along the outward normal of the nearest
        outline point (a face's normal for the shipped starts). A normal
        within 1e-12 of an axis is taken as that axis, so that a start square
        to a face moves along u or v exactly, not by 1e-18 m across."""
        p = self.params
        old = p.tooling().r_tool
        if r_tool == old:
            return (float(p.start[0]), float(p.start[1]))
        n = OUTLINES[p.object]().closest(np.asarray(p.start, dtype=float)).normal
        n = np.where(np.abs(n) < 1e-12, 0.0, n)
        n = n / np.linalg.norm(n)
        step = old - r_tool
        return (float(p.start[0] - step * n[0]), float(p.start[1] - step * n[1]))

    def scene(self, geometry: Geometry) -> ObjectScene:
        """The object on the platform and the tool fixed at the start point of
        the object's frame, the platform at its nominal pose."""
        p = self.params
        tool = geometry.nominal_pose.act(np.array([*p.start, p.tool_height]))
        x, y, z = tool.tolist()
        return p._scene((x, y, z))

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

    def closure(self) -> float | None:
        p = self.params
        return p.closure_tolerance if p.close_contour else None

    def metadata(self, robot: Robot) -> dict[str, Any]:
        p = self.params
        return {"object": p.object, "tool_position": self.tool_position(robot).tolist(),
                "r_tool": p.tooling().r_tool, "tool_height": p.tool_height}

    def figures(self, log: RunLog, folder: Path) -> list[Path]:
        """The report's figures of the run (§2.5.1), named after their
        numbers in the report for this object and link."""
        from .post.plots import plot_all_contour

        numbers = report_figure_numbers(self.params.object, link_of(log.metadata) or "")
        return list(plot_all_contour(log, folder, numbers=numbers))

    search_keys = ("task.start", "controller.search_velocity", "controller.search_distance")

    def search_hint(self, log: RunLog, controller: HybridForceController) -> str:
        """Where the search's line from ``start`` meets the object, if it does
        (the tool moves by −Rᵀ·v in the object's frame while the platform
        moves at the search velocity v)."""
        p = self.params
        v = np.asarray(controller.search_velocity, dtype=float)
        speed = float(np.linalg.norm(v))
        if speed == 0.0:
            return ""
        d = -(controller.pose_estimator.pose.rotation.T @ v)[:2] / speed
        norm = float(np.linalg.norm(d))
        outline = OUTLINES[p.object]()
        if norm < 1e-9:
            return f"the search velocity does not move the tool in the {p.object}'s plane"
        s = np.arange(0.0, _HINT_REACH, _HINT_STEP)
        line = np.asarray(p.start) + s[:, None] * (d / norm)
        gap = outline.signed_distance(line)[0] - p.tooling().r_tool
        hit = np.flatnonzero(gap <= 0.0)
        if hit.size:
            return (f"the {p.object} is {1e3 * s[hit[0]]:.1f} mm from start {list(p.start)} m "
                    f"along the search ({s[hit[0]] / speed:.1f} s at its speed)")
        return (f"the search's line from start {list(p.start)} m misses the {p.object} (it "
                f"passes {1e3 * float(gap.min()):.1f} mm from it at the nearest within "
                f"{_HINT_REACH:g} m)")

    def report_runs(self) -> tuple[ReportRun, ...]:
        """The report's runs of this task's object (:data:`REPORT_FIGURES`)."""
        return REPORT_FIGURES.get(self.params.object, ())


_HINT_REACH = 1.0  # [m] how far along its line a failed search is looked along
_HINT_STEP = 2.5e-4  # [m]
