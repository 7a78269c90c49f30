"""The force-following loop shared by contour following and the crank (§2.5, §2.8).

:class:`FollowingTask` runs a task whose robot follows a surface with the
hybrid force controller: it builds the controller for the robot's link, sets
the lost-contact recovery of Figs 2.13-2.14, runs :func:`follow` until the
path length, and writes the log, ``stats.json`` and the figures.
Subclasses say what the scene is, which point is traced, and which
statistics and figures the report gives.

Everything here goes through the :class:`~gauche_pin.hardware.Robot`
interface. When the robot offers ground truth
(:class:`~gauche_pin.hardware.truth.SupportsTruth`, an emulator), the log
records the true contact forces beside the robot's estimates; otherwise
those columns are NaN.
"""

from __future__ import annotations

import abc
import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .._config import param
from ..control import HybridForceController, Mode, Status
from ..errors import ConfigurationError, ContactNotFoundError
from ..hardware.interface import Robot
from ..hardware.truth import SupportsTruth
from .base import Progress, Task, TaskParams, TaskResult, wall_clock
from .hooks.recovery import ContactRecovery
from .log import CONTOUR_COLUMNS, MODE_CODES, RunLog
from .post.report import ReportRun

__all__ = ["CLOSURE_LEAVE", "TRACE_STEP", "FollowingParams", "FollowingTask", "follow",
           "tool_on_object"]

TRACE_STEP = 5e-4
"""Spacing of the polyline that measures the path length followed [m]."""

CLOSURE_LEAVE = 10.0
"""A trace closes once it has gone this many closure tolerances away from
where contact began, then come back within one (see :func:`follow`)."""


@dataclasses.dataclass(frozen=True)
class FollowingParams(TaskParams):
    """The ``[task]`` keys every following task has (SI units).

    Attributes:
        recovery_angle: θ of Figs 2.13-2.14 [rad], the turn of each search leg.
        recovery_length: L of Fig. 2.14 [m], the longest search leg.
        statistics_threshold: the force [N] over which a sample counts as
            contact in the run's statistics (§2.5.1.2: the points without
            contact are removed "par un simple seuillage"). It is the
            analysis's, not the controller's: the same for every controller,
            so that the report's law, whose own thresholds sit above the
            force it reads off contact, and the QP controller are measured
            alike.

    And those of :class:`~gauche_pin.tasks.base.TaskParams`.
    """

    recovery_angle: float = param(0.5, unit="rad", gt=0.0, lt=math.pi)
    recovery_length: float = param(0.004, unit="m", gt=0.0, le=0.05)
    statistics_threshold: float = param(1.0, unit="N", gt=0.0, le=100.0)


class FollowingTask(Task):
    """A task run by :func:`follow` (see the module docstring).

    Subclasses implement :meth:`scene` and :meth:`traced_point`, and may
    extend :meth:`configure`, :meth:`metadata`, :meth:`statistics`,
    :meth:`figures` and :meth:`details`. Their ``Params`` are
    :class:`FollowingParams` with a ``stop_distance``.
    """

    draw_trace: bool = True
    """Whether the traced point is in the platform frame (the viewer draws it)."""

    guide: Any = None
    """An optional contact-direction hook given to the controller (e.g. a
    :class:`~gauche_pin.tasks.hooks.guide.PolygonGuide` for a second pass,
    §2.6); it takes precedence over the task's own (the line fit)."""

    @abc.abstractmethod
    def traced_point(self, robot: Robot) -> Callable[[pin.SE3], np.ndarray]:
        """The (u, v) point logged and measured along, from the estimated pose."""

    def configure(self, controller: HybridForceController, robot: Robot) -> None:
        """Set the controller's hooks: the recovery of Figs 2.13-2.14."""
        p = self.params
        controller.on_lost_contact = ContactRecovery(
            p.recovery_angle, p.recovery_length, controller.params.speed,
            controller.plane_normal, controller.params.rotation_sense)

    def execute(self, robot: Robot, *, out: str | Path | None = None,
                progress: Progress | None = None, viewer: Any = None) -> TaskResult:
        controller = self.make_controller(robot.link_period, robot.order_latency,
                                          robot.geometry)
        if not isinstance(controller, HybridForceController):
            raise ConfigurationError(f"a {self.kind} task needs the hybrid force controller",
                                     self.source, "controller.type")
        self.configure(controller, robot)
        if self.guide is not None:
            controller.contact_direction = self.guide
        p = self.params
        start, t0 = wall_clock(), robot.time
        log, stop = follow(robot, controller, self.traced_point(robot), p.stop_distance,
                           p.max_time, progress, viewer, self.draw_trace, self.closure())
        wall, duration = wall_clock() - start, robot.time - t0
        c = controller.params
        log.metadata.update({
            "task": self.kind, "name": self.name, "robot": robot.describe(),
            "controller": controller.kind, "controller_file": self.controller_file,
            "force_setpoint": c.force_setpoint, "speed": c.speed,
            "contact_threshold": p.statistics_threshold,
            "link_period": robot.link_period,
            "duration": duration,
            "wall_time": wall, "stop": stop, "source": self.source,
            "saturated_readings": controller.glitch_filter.saturated_count.tolist(),
            "rejected_readings": controller.glitch_filter.rejected_count.tolist(),
            **self.metadata(robot)})
        self.check_contact(log, stop, controller)
        stats = self.statistics(log)
        files = self.write(log, stats, out) if out is not None else ()
        return TaskResult(log, stats, files, stop, duration, wall)

    def metadata(self, robot: Robot) -> dict[str, Any]:
        """The task's own metadata of a run (beside the common keys)."""
        return {}

    def closure(self) -> float | None:
        """The tolerance [m] of the "once round" stop (see :func:`follow`), or
        None to follow the stop distance only."""
        return None

    min_contact_samples: int = 2
    """Contact samples a run needs for its statistics and figures."""

    search_keys: tuple[str, ...] = ("controller.search_velocity", "controller.search_distance")
    """The task file's keys that aim the first contact's search."""

    def check_contact(self, log: RunLog, stop: str, controller: HybridForceController) -> None:
        """Refuse a run that made too little contact to analyse, saying what
        happened and what to change (a search that never touched the object
        has no force statistics, and no figure to draw).

        A run with a contact gets its statistics, whatever the stop.

        Raises:
            ContactNotFoundError: fewer than :attr:`min_contact_samples`
                samples in contact (``force ≥ contact_threshold`` and the
                controller in contact mode); ``log`` on it is the run's.
        """
        from .post.stats import contact_mask

        n = min(int(contact_mask(log).sum()), int((log["mode"] == MODE_CODES["contact"]).sum()))
        if n >= self.min_contact_samples:
            return
        c = controller.params
        origin = controller.search_origin
        searched = 0.0 if origin is None else float(
            np.linalg.norm(controller.pose_estimator.pose.translation - origin))
        velocity = [float(f"{x:.6g}") for x in controller.search_velocity]
        keys = self.search_keys
        where = self.source if self.source is not None else "the task's parameters"
        change = f"change {', '.join(keys[:-1])} or {keys[-1]} in {where}"
        along = f"along search_velocity {velocity} m/s"
        if stop.startswith("search exhausted"):
            reason = "search exhausted"
            what = (f"no contact: the contact search went {1e3 * searched:.1f} mm {along}, its "
                    f"whole search_distance {1e3 * controller.search_distance:.1f} mm, without "
                    f"the contact force reaching contact_threshold {c.contact_threshold:g} N "
                    "(search exhausted)")
        elif n == 0:
            reason = stop
            what = (f"no contact: the run reached its {stop} (max_time {self.params.max_time:g} "
                    f"s) {1e3 * searched:.1f} mm into the contact search (search_distance "
                    f"{1e3 * controller.search_distance:.1f} mm {along}), before any contact")
            change = f"raise task.max_time, or {change}"
        else:
            reason = stop
            what = (f"{n} contact sample(s) when the run stopped on its {stop}: too few for "
                    f"the statistics and figures (at least {self.min_contact_samples})")
            change = f"raise task.max_time or task.stop_distance, or {change}"
        hint = self.search_hint(log, controller)
        raise ContactNotFoundError(f"{what}; {hint + '; ' if hint else ''}{change}", reason,
                                   searched, controller.search_distance, keys, self.source,
                                   log)

    def search_hint(self, log: RunLog, controller: HybridForceController) -> str:
        """Where the search went wrong, in words, for :meth:`check_contact`
        (empty when the task cannot say)."""
        return ""

    def statistics(self, log: RunLog) -> dict[str, Any]:
        """The report's statistics of the run (§2.5.1)."""
        from .post.stats import contour_stats

        return contour_stats(log).as_dict()

    def figures(self, log: RunLog, folder: Path) -> list[Path]:
        """The report's figures of the run, written into ``folder``."""
        from .post.plots import plot_all_contour

        return list(plot_all_contour(log, folder))

    def details(self, result: TaskResult) -> list[str]:
        """The force statistics of §2.5.1, beside the report's on the same
        link (:meth:`report_runs`), and the readings left out of them."""
        return self.force_lines(result.stats, result.log.metadata, show_value)

    def force_lines(self, s: dict[str, Any], metadata: dict[str, Any],
                    show: Callable[..., str]) -> list[str]:
        """The lines of :meth:`details` for the statistics ``s`` of one run
        (numbers), or of several (each number a list over the runs, shown by
        ``show(values, unit, spec)`` as a median and a spread; see
        :mod:`gauche_pin.tasks.batch`)."""
        if "mean_force_N" not in s:
            return []
        from ..simulation.tooling import FITTED_PRESETS
        from .post.report import LINK_WORDS, compared_preset, link_of

        link = link_of(metadata)
        runs = self.report_runs()
        report = next((r for r in runs if r.link == link), None)
        length = show(_scaled(s["contour_length_m"], 1e3), "mm", ".1f")
        lines = [f"  contour length followed: {length}, "
                 f"{show(s['n_losses'], 'contact losses', 'g')}"]
        compared, preset = compared_preset(metadata)
        if report is not None and not compared:
            fitted = next((f for f, lk in FITTED_PRESETS.items() if lk == report.link), None)
            lines.append(f"  the report's figures (§{report.section}, {LINK_WORDS[report.link]}) "
                         f"are compared on the hardware fitted to them only: --preset {fitted}"
                         f" (this run's {preset!r} is an idealised main gauche)")
            report = None
        elif report is not None:
            lines.append(f"  the report's figures: {report.conditions()}"
                         + _differs(report, metadata) + (f" ({report.note})" if report.note
                                                         else ""))
        elif runs:
            where = "; ".join(f"§{r.section}, {LINK_WORDS[r.link]}" for r in runs)
            lines.append(f"  the report's figures are for another link ({where}): none "
                         "beside this run's")

        def beside(key: str, value: Any, unit: str) -> str:
            ours = show(value, unit, ".2f")
            ref = None if report is None else report.get(key)
            return ours + (f" (report: {ref.text})" if ref is not None else "")

        lines += [
            f"  force, all points: mean {beside('mean_all', s['mean_force_N'], 'N')}, "
            f"std {beside('std_all', s['std_force_N'], 'N')}",
            "  force, contact points: mean "
            f"{beside('mean_contact', s['mean_contact_force_N'], 'N')}, "
            f"std {beside('std_contact', s['std_contact_force_N'], 'N')}",
            "  mean contact force above the set-point: "
            f"{beside('excess', s['contact_force_excess_percent'], '%')}"]
        for band in s["bands"]:
            key = f"band_{band['low_N']:g}_{band['high_N']:g}"
            lines.append(f"  contour length with the force in {band['low_N']:g}-"
                         f"{band['high_N']:g} N: {beside(key, band['percent'], '%')}")
        if report is not None and not isinstance(s["mean_force_N"], list | tuple):
            lines.append("  one episode: its statistics vary from seed to seed; --seeds 10 "
                         "gives their median and spread")
        held = s.get("n_held", 0)
        if np.any(np.asarray(held, dtype=float) > 0):
            lines.append(f"  left out of the force statistics: {show(held, 'samples', 'g')} "
                         f"with a held leg force ({show(s.get('n_saturated', 0), '', 'g')}"
                         " of them saturated counts)")
        return lines

    def report_runs(self) -> tuple[ReportRun, ...]:
        """The report's own runs of this experiment, one per link, whose
        statistics the summary prints beside a run's on the same link."""
        return ()


def show_value(value: float | None, unit: str, spec: str = ".2f") -> str:
    """One run's statistic with its unit (``"5.17 N"``; ``"n/a"`` for None)."""
    if value is None:
        return "n/a"
    text = format(value, spec)
    return f"{text} {unit}".rstrip()


def _scaled(value: Any, factor: float) -> Any:
    """``value`` × ``factor``, for a number or a list of them."""
    if isinstance(value, list | tuple):
        return [None if v is None else v * factor for v in value]
    return value * factor


def _differs(report: ReportRun, metadata: dict[str, Any]) -> str:
    """``"; this run F_d 5 N, V_d 0.04 cm/s"`` when the run's set-point [N]
    or speed [m/s] is not the report's, else ``""``."""
    fd, vd = metadata.get("force_setpoint"), metadata.get("speed")
    if not isinstance(fd, int | float) or not isinstance(vd, int | float):
        return ""
    if math.isclose(fd, report.setpoint) and math.isclose(vd, report.speed):
        return ""
    return f"; this run F_d {fd:g} N, V_d {vd * 1e2:g} cm/s"


def tool_on_object(tool_position: Any) -> Callable[[pin.SE3], np.ndarray]:
    """The traced point of contour following: the fixed tool in the object's
    (platform) frame, (u, v) = (Rᵀ(tool − p))_xy [m]."""
    tool = np.asarray(tool_position, dtype=float)

    def point(pose: pin.SE3) -> np.ndarray:
        return (pose.rotation.T @ (tool - pose.translation))[:2]

    return point


_LEG_BITS = 2.0 ** np.arange(6)


def _legs(mask: np.ndarray) -> float:
    """A (6,) leg mask as the log's bitmask Σ 2^(i−1) over the legs i set."""
    return float(_LEG_BITS @ mask) if np.count_nonzero(mask) else 0.0


def follow(robot: Robot, controller: HybridForceController,
           traced_point: Callable[[pin.SE3], np.ndarray], stop_distance: float,
           max_time: float, progress: Progress | None = None, viewer: Any = None,
           draw_trace: bool = True, closure: float | None = None) -> tuple[RunLog, str]:
    """Run the control loop until the traced path reaches ``stop_distance``
    [m], it closes (with ``closure``), the run lasts ``max_time`` [s] of
    robot time, or the search is exhausted.

    Args:
        robot: any :class:`~gauche_pin.hardware.Robot`; when it offers ground
            truth, the log's ``true_normal`` and ``true_friction`` are its
            first contact's, else NaN.
        controller: the hybrid force controller, hooks set.
        traced_point: the (u, v) point logged and measured along [m], from
            the estimated pose (:func:`tool_on_object` for contours).
        stop_distance: path length to follow [m], from the first contact.
        max_time: time limit [s] from the start of the loop.
        progress: called about once a second of robot time.
        viewer: optional, drawn every cycle (``draw(pose, leg_forces,
            force, point)``, a :class:`gauche_pin.viz.Viewer`).
        draw_trace: whether the traced point is in the platform frame, as
            the viewer's contour (False: it is not drawn).
        closure: stop once round [m]: when the traced point, having gone
            farther than :data:`CLOSURE_LEAVE` × ``closure`` from where
            contact began, comes back within ``closure`` of it ("contour
            closed"); None follows ``stop_distance`` only.

    Returns the log (columns :data:`~gauche_pin.tasks.log.CONTOUR_COLUMNS`)
    and why it stopped.
    """
    rows: list[list[float]] = []
    traced = 0.0
    last_uv: np.ndarray | None = None
    first_uv: np.ndarray | None = None
    left = False  # whether the trace has gone away from where contact began
    stop = "time limit"
    period = robot.link_period
    report_every = max(1, round(1.0 / period))
    knows_truth = isinstance(robot, SupportsTruth) and robot.has_truth
    true_normal = true_friction = math.nan
    cycles = 0
    end = robot.time + max_time - 1e-9
    while robot.time < end:
        reading = robot.read()
        command = controller.update(reading)
        robot.command_velocity(command.rho_dot)
        d = command.diagnostics
        pose = d.pose if d.pose is not None else controller.pose_estimator.pose
        R, position = pose.rotation, pose.translation
        uv = traced_point(pose)
        f = d.wrench[:3]
        fu, fv = (R.T @ f)[:2].tolist()
        if knows_truth:  # logged only, never acted upon
            contacts = robot.truth().contacts  # type: ignore[attr-defined]
            if contacts:
                true_normal, true_friction = (contacts[0].normal_force,
                                              contacts[0].tangential_force)
        rows.append([
            reading.t, MODE_CODES.get(str(d.mode), 3), 0.0 if command.ok else 1.0,
            *position.tolist(), *pin.log3(R).tolist(), *uv.tolist(), *f.tolist(), fu, fv,
            math.hypot(fu, fv), true_normal, true_friction,
            *reading.leg_lengths.tolist(), *reading.leg_forces.tolist(),
            *command.rho_dot.tolist(), d.cycle_time, _legs(d.glitches), _legs(d.saturated)])
        if viewer is not None:
            viewer.draw(pose, reading.leg_forces, f, uv if draw_trace else None)
        if command.status == Status.SEARCH_EXHAUSTED:
            stop = "search exhausted: no contact within the guard distance"
            break
        # The contour length so far, robust to the estimate's noise (the
        # potentiometers' 61 µm give ~0.1 mm of jitter in u, v): a polyline
        # through points at least STEP apart, from the first contact on.
        if last_uv is None:
            if d.mode == Mode.CONTACT:
                last_uv = first_uv = uv
        else:
            step = float(np.linalg.norm(uv - last_uv))
            if step >= TRACE_STEP:
                traced += step
                last_uv = uv
        if closure is not None and first_uv is not None:
            away = float(np.linalg.norm(uv - first_uv))
            if not left:
                left = away > CLOSURE_LEAVE * closure
            elif away <= closure:
                stop = "contour closed"
                break
        if traced >= stop_distance:
            stop = "stop distance"
            break
        robot.advance(period)
        cycles += 1
        if progress is not None and cycles % report_every == 0:
            progress(min(traced / stop_distance, 1.0),
                     f"{traced * 1e3:6.1f} / {stop_distance * 1e3:.0f} mm, "
                     f"t = {robot.time:.0f} s")
    if progress is not None:
        progress(min(traced / stop_distance, 1.0), stop)
    return RunLog.from_rows(CONTOUR_COLUMNS, rows), stop
