"""The force sensors' calibration (RR-1003 §2.4.2) as a task.

"On pose sur le plateau mobile une masse connue dans une position
aléatoire ... On place alors le manipulateur dans cinq positions, réparties
régulièrement sur un cercle horizontal centré à la position nominale du
manipulateur, et on enregistre les forces axiales": the robot visits the
poses of a circle (:meth:`~gauche_pin.hardware.interface.Robot.reset`, a
move under the workstation's joint position control), rests, records the
force counts and the leg lengths, and the 17 unknowns are estimated by
least squares (:func:`gauche_pin.calibration.solve`; its docstring has the
model and why the report's procedure leaves three combinations
unobservable).

**Procedures.** ``procedure = "report"``: the mass on, one circle.
``"two_loads"`` (the default): the circle without the mass, then the operator
puts it on and the circle again; it identifies all 17 unknowns. ``tilt``
[rad] tilts each pose towards its direction on the circle (the report's
are level).

**Each pose's record** is the first window of ``readings`` successive
samples in which every sensor's readings are steady (the platform sways on
its dampers for seconds after a move), combined per sensor by
``average``: ``"mean"`` (spoiled by a glitch, and far more by a saturated
count), ``"median"`` (robust, but whole counts), or
``"trimmed"`` (the mean of the counts within ``trim`` counts of the
median: robust and finer than a count). The pose is the forward
kinematics of the median measured leg lengths.

**The operator** puts the mass on the platform (:class:`Operator`). On an
emulator, :class:`EmulatorOperator` places it at ``mass_position``, the
operator's spot that the procedure does not know (default: drawn from the
seed within 5 cm of C); on another robot, :class:`ConsoleOperator` asks
on the terminal and waits for Enter.

**Outputs**: ``calibration.toml`` (:class:`CalibrationFile`), the log of
every record, ``stats.json`` (the estimates, their standard errors, the
rank and the unobservable combinations, the residuals; with a robot that
knows its truth, the estimates against it, for tests and logging only),
and the figures.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np

from .._config import param
from ..calibration import CalibrationEstimate, Observation, solve
from ..errors import ConfigurationError
from ..hardware.interface import Robot
from ..hardware.truth import SupportsTruth
from .base import Progress, Task, TaskParams, TaskResult, wall_clock
from .log import RunLog

__all__ = ["CalibrationParams", "CalibrationTask", "ConsoleOperator", "EmulatorOperator",
           "Operator", "calibrate", "circle_poses", "records_from_log"]


class Operator(Protocol):
    """Who puts the known mass on the platform and takes it off."""

    def put_mass(self, robot: Robot, mass: float, height: float) -> None:
        """Put ``mass`` [kg] on the platform, its centre ``height`` [m] above C."""

    def remove_mass(self, robot: Robot) -> None:
        """Take the mass off."""


class EmulatorOperator:
    """An emulator's operator: puts the mass at ``position`` (x, y) [m],
    platform frame (the emulator's scene; the procedure does not know it),
    on ``emulator`` (default: the robot the procedure runs on, which must
    then be an emulator)."""

    def __init__(self, position: tuple[float, float], emulator: Any = None) -> None:
        self.position = (float(position[0]), float(position[1]))
        self.emulator = emulator

    def _target(self, robot: Robot) -> Any:
        target = robot if self.emulator is None else self.emulator
        if not hasattr(target, "set_payload"):
            raise ConfigurationError(f"{type(target).__name__} takes no payload: an emulator "
                                     "operator needs an emulator", key="robot")
        return target

    def put_mass(self, robot: Robot, mass: float, height: float) -> None:
        self._target(robot).set_payload(mass, (*self.position, height))

    def remove_mass(self, robot: Robot) -> None:
        self._target(robot).set_payload(0.0, (0.0, 0.0, 0.0))


class ConsoleOperator:
    """A human operator, asked on the terminal (stderr, then Enter on stdin)."""

    def put_mass(self, robot: Robot, mass: float, height: float) -> None:
        self._ask(f"put the {mass:g} kg mass anywhere on the platform (its centre "
                  f"{1e3 * height:g} mm above the plate's centre), then press Enter")

    def remove_mass(self, robot: Robot) -> None:
        self._ask("take the mass off the platform, then press Enter")

    @staticmethod
    def _ask(text: str) -> None:
        print(text, file=sys.stderr, flush=True)
        if not sys.stdin.readline():  # end of input: nobody there to do it
            from ..errors import UnsafeMoveError

            raise UnsafeMoveError(f"no operator answered ({text!r}): the standard input is "
                                  "closed; run the calibration from a terminal, or give the "
                                  "task an operator", "no_operator")


WORKSPACE_XY, WORKSPACE_Z = 0.08, 0.04
"""[m] The report's workspace about the nominal pose (§2.4.3), as the QP's
default (:class:`~gauche_pin.control.leg_qp.LimitParams`)."""


@dataclasses.dataclass(frozen=True)
class CalibrationParams(TaskParams):
    """The ``[task]`` keys of the calibration (SI units).

    Attributes:
        mass: the known mass m [kg] (required, > 0).
        mass_height: P_z, the mass's centre above C [m] (known: the
            mass's own height on the plate).
        mass_position: (x, y) where the emulator's operator puts it [m],
            platform frame; unknown to the procedure. Default drawn from
            the seed within 5 cm of C.
        com_height: G_z of the moving equipment [m] (known, from the
            platform's drawing); default the design's
            (:func:`~gauche_pin.control.cycle.nominal_moving_mass`: the plate
            and the leg tips). It enters through tilts only: the designed
            ones, and the 0.3-0.6 mrad a load gives the level poses on the
            dampers.
        procedure: ``"report"`` or ``"two_loads"`` (see the module docstring).
        radius: the circle's radius [m].
        poses: the poses on it (at least 3).
        height: z of the circle [m]; default the nominal pose's.
        tilt: each pose's tilt towards its direction [rad] (0: level).
        readings: samples recorded per pose.
        average: ``"mean"``, ``"median"`` or ``"trimmed"``.
        trim: ``"trimmed"``'s half-width about the median [counts].
        settle: rest at each pose before recording [s].
        steady: a window is recorded once every sensor's robust spread in
            it is at most this [counts] (the platform sways after a move).
        settle_timeout: the longest wait for a steady window per pose [s].
        loss: the solve's loss, ``"linear"`` or a robust one
            (``"soft_l1"``, ``"huber"``, ``"cauchy"``).

    And those of :class:`~gauche_pin.tasks.base.TaskParams` (``calibration``
    is the table the readings start from; the procedure reads counts).
    """

    mass: float | None = param(None, unit="kg", gt=0.0, le=20.0)
    mass_height: float = param(0.02, unit="m", ge=-0.1, le=0.3)
    mass_position: tuple[float, float] | None = param(None, unit="m")
    com_height: float | None = param(None, unit="m", ge=-0.2, le=0.2)
    procedure: Literal["report", "two_loads"] = "two_loads"
    radius: float = param(0.02, unit="m", ge=0.0, le=0.1)
    poses: int = param(5, ge=3, le=100)
    height: float | None = param(None, unit="m")
    tilt: float = param(0.0, unit="rad", ge=0.0, le=0.5)
    readings: int = param(20, ge=1, le=10_000)
    average: Literal["mean", "median", "trimmed"] = "trimmed"
    trim: float = param(5.0, unit="counts", gt=0.0, le=1000.0)
    settle: float = param(2.0, unit="s", ge=0.0, le=600.0)
    steady: float = param(1.0, unit="counts", gt=0.0, le=100.0)
    settle_timeout: float = param(60.0, unit="s", gt=0.0, le=3600.0)
    loss: Literal["linear", "soft_l1", "huber", "cauchy"] = "linear"
    calibration: str = param("none", nonempty=True)

    def check(self) -> None:
        super().check()
        if self.mass is None:
            raise ConfigurationError("a calibration needs the known mass m: give task.mass "
                                     "[kg], > 0", key="mass")
        if self.mass_position is not None and math.hypot(*self.mass_position) > 0.12:
            raise ConfigurationError(f"must lie on the 12 cm plate, got {self.mass_position!r}",
                                     key="mass_position")
        from ..families import main_gauche

        g = main_gauche()
        if self.radius > WORKSPACE_XY:
            raise ConfigurationError(f"the circle must lie within the report's workspace, "
                                     f"±{WORKSPACE_XY} m about the nominal pose (§2.4.3), got "
                                     f"{self.radius!r}", key="radius")
        z0 = float(g.nominal_pose.translation[2])
        if self.height is not None and abs(self.height - z0) > WORKSPACE_Z:
            raise ConfigurationError(f"the circle must lie within the report's workspace, "
                                     f"{z0:g} ± {WORKSPACE_Z} m (§2.4.3), got {self.height!r}",
                                     key="height")
        for k, pose in enumerate(circle_poses(g, self.radius, self.poses, self.height,
                                              self.tilt)):
            rho = g.leg_lengths(pose)
            lo, hi = g.stroke
            if len(g.out_of_stroke(rho)):
                raise ConfigurationError(
                    f"pose {k + 1} of the circle (radius {self.radius} m, height "
                    f"{self.height}, tilt {self.tilt} rad) needs leg lengths "
                    f"{np.round(rho, 4).tolist()} m, outside the strokes [{lo}, {hi}] m",
                    key="radius")

    def where(self) -> tuple[float, float]:
        """The emulator operator's spot for the mass [m]."""
        if self.mass_position is not None:
            return (float(self.mass_position[0]), float(self.mass_position[1]))
        rng = np.random.default_rng([self.seed, 2042])
        r, t = 0.05 * math.sqrt(rng.random()), 2.0 * math.pi * rng.random()
        return (r * math.cos(t), r * math.sin(t))


def circle_poses(geometry: Any, radius: float, n: int, height: float | None = None,
                 tilt: float = 0.0) -> list[Any]:
    """The ``n`` poses (SE3) evenly on a horizontal circle of ``radius``
    [m] centred under/over the nominal pose at ``height`` [m] (default the
    nominal z), each tilted by ``tilt`` [rad] towards its direction."""
    import pinocchio as pin

    c = geometry.nominal_pose.translation.copy()
    if height is not None:
        c[2] = height
    out = []
    for k in range(n):
        t = 2.0 * math.pi * k / n
        R = pin.rpy.rpyToMatrix(-tilt * math.sin(t), tilt * math.cos(t), 0.0)
        out.append(pin.SE3(R, c + np.array([radius * math.cos(t), radius * math.sin(t), 0.0])))
    return out


class CalibrationTask(Task):
    """The calibration of §2.4.2 (see the module docstring)."""

    kind = "calibration"
    Params = CalibrationParams
    controller_type = None

    operator: Operator | None = None
    """Who puts the mass on; None: an emulator's :class:`EmulatorOperator`
    (at the task's ``mass_position``), else a :class:`ConsoleOperator`."""

    def _operator(self, robot: Robot) -> Operator:
        if self.operator is not None:
            return self.operator
        from ..hardware.double_reading import DoubleReading

        inner = robot.inner if isinstance(robot, DoubleReading) else robot
        if hasattr(inner, "set_payload"):
            return EmulatorOperator(self.params.where(), inner)
        return ConsoleOperator()

    def measure(self, robot: Robot, progress: Progress | None = None
                ) -> tuple[CalibrationEstimate, RunLog, dict[str, Any] | None]:
        """The procedure on ``robot``, through its interface: (the estimate,
        the log of every sample, the robot's truth when it knows it, for
        logging only). The mass is taken off and the platform brought back
        to the nominal pose at the end.

        Raises:
            StrokeLimitError: a pose of the circle leaves a stroke (before
                any move).
            UnsafeMoveError: a pose's readings never settle.
        """
        from ..kinematics import forward_kinematics

        p = self.params
        g = robot.geometry
        poses = circle_poses(g, p.radius, p.poses, p.height, p.tilt)
        for pose in poses:  # refuse before any move
            g.check_stroke(g.leg_lengths(pose))
        operator = self._operator(robot)
        loads = [0.0, float(p.mass)] if p.procedure == "two_loads" else [float(p.mass)]
        rows: list[list[float]] = []
        observations: list[Observation] = []
        steps = len(loads) * len(poses)
        for j, load in enumerate(loads):
            if load > 0.0:
                operator.put_mass(robot, load, p.mass_height)
            for k, pose in enumerate(poses):
                robot.reset(pose)
                robot.advance(p.settle)
                c, lengths = _steady_record(robot, p, k + 1, load)
                mes = _combine(c, p.average, p.trim)
                rho = np.median(np.array(lengths), axis=0)
                fk = forward_kinematics(g, rho, guess=pose)
                observations.append(Observation(fk.pose, mes, load))
                for sample in c:
                    rows.append([robot.time, float(j * len(poses) + k + 1), load,
                                 *sample.tolist(), *mes.tolist(), *rho.tolist()])
                if progress is not None:
                    progress((j * len(poses) + k + 1) / steps,
                             f"{'loaded' if load else 'unloaded'} pose {k + 1}/{len(poses)}")
        truth = _equipment_truth(robot)  # before the mass comes off (logging only)
        operator.remove_mass(robot)  # leave the platform as it was found
        robot.reset()
        g_z = p.com_height
        if g_z is None:
            from ..control.cycle import nominal_moving_mass

            g_z = nominal_moving_mass(g)[1][2]
        estimate = solve(g, observations, g_z=g_z, p_z=p.mass_height, loss=p.loss,
                         design=poses * len(loads))
        names = ["t", "pose", "load", *(f"mes{i}" for i in range(1, 7)),
                 *(f"record{i}" for i in range(1, 7)), *(f"rho{i}" for i in range(1, 7))]
        return estimate, RunLog.from_rows(names, rows), truth

    def execute(self, robot: Robot, *, out: str | Path | None, progress: Progress | None,
                viewer: Any) -> TaskResult:
        from ..hardware.calibration import CalibrationFile

        start, t0 = wall_clock(), robot.time
        estimate, log, truth = self.measure(robot, progress)
        wall, duration = wall_clock() - start, robot.time - t0
        log.metadata.update({"task": self.kind, "name": self.name, "robot": robot.describe(),
                             "link_period": robot.link_period, "duration": duration,
                             "wall_time": wall, "stop": "done", "source": self.source})
        stats = self.statistics(estimate, robot, truth)
        files: tuple[Path, ...] = ()
        if out is not None:
            self._stats = stats  # for figures()
            files = self.write(log, stats, out)
            made = CalibrationFile.from_estimate(estimate, robot.describe(),
                                                 self.params.procedure)
            files = (*files, made.save(Path(out) / "calibration.toml", overwrite=True))
        return TaskResult(log, stats, files, "done", duration, wall)

    def figures(self, log: RunLog, folder: Path) -> list[Path]:
        """``calibration_residuals.png`` (each equation's error) and, with
        the robot's truth, ``calibration_estimates.png`` (the estimated
        gains and offsets against the true ones, with their standard
        errors)."""
        from .post.plots import plot_calibration

        stats = getattr(self, "_stats", None)
        return [] if stats is None else plot_calibration(stats, folder)

    def statistics(self, estimate: CalibrationEstimate, robot: Robot,
                   truth: dict[str, Any] | None = None) -> dict[str, Any]:
        """The estimate; with ``truth`` (an emulator's, for tests and
        logging, never used by the procedure), the errors against it."""
        p = self.params
        stats: dict[str, Any] = {"procedure": p.procedure, "poses": p.poses,
                                 "radius_m": p.radius, "tilt_rad": p.tilt,
                                 "readings_per_pose": p.readings, "average": p.average,
                                 "loss": p.loss, "mass_kg": p.mass,
                                 "estimate": estimate.to_dict()}
        if truth is not None:
            e = estimate
            stats["truth"] = {
                **{k: (v.tolist() if isinstance(v, np.ndarray) else v)
                   for k, v in truth.items()},
                "gain_errors_relative": (e.calibration.gains / truth["gains"] - 1.0).tolist(),
                "offset_errors_counts": ((e.calibration.offsets - truth["offsets"])
                                         / truth["gains"]).tolist()}
            if "moving_mass" in truth:  # a robot whose masses are known (an emulator)
                stats["truth"].update({
                    "moving_mass_error_kg": e.moving_mass - truth["moving_mass"],
                    "com_error_m": (e.com[:2] - truth["com"][:2]).tolist(),
                    "payload_com_error_m": None if e.payload_com is None
                    else (e.payload_com[:2] - truth["payload_com"][:2]).tolist()})
        return stats


    def details(self, result: TaskResult) -> list[str]:
        """The estimates (with their standard errors), the identifiability,
        the residual beside the report's claim, and with the robot's truth
        the errors against it."""
        s = result.stats
        e = s["estimate"]
        se = e["standard_errors"]

        def pm(name: str, value: float, scale: float, spec: str) -> str:
            err = se.get(name)
            return (format(value * scale, spec)
                    + ("" if err is None else " ± " + format(err * scale, spec)))

        lines = [f"  procedure: {s['procedure']}, {s['poses']} poses on a {1e3 * s['radius_m']:g} "
                 f"mm circle, {s['mass_kg']:g} kg; {e['equations']} equations, "
                 f"{e['unknowns']} unknowns, rank {e['rank']}",
                 "  gains a_i [N/count]: " + ", ".join(
                     pm(f"a{i + 1}", a, 1.0, ".5f") for i, a in enumerate(e["gains_N_per_count"])),
                 "  offsets b_i [N]: " + ", ".join(
                     pm(f"b{i + 1}", b, 1.0, ".3f") for i, b in enumerate(e["offsets_N"])),
                 f"  moving mass M: {pm('M', e['moving_mass_kg'], 1.0, '.4f')} kg, G: ("
                 f"{pm('Gx', e['com_m'][0], 1e3, '.2f')}, {pm('Gy', e['com_m'][1], 1e3, '.2f')})"
                 " mm" + ("" if e["payload_com_m"] is None else
                          f", P: ({pm('Px', e['payload_com_m'][0], 1e3, '.2f')}, "
                          f"{pm('Py', e['payload_com_m'][1], 1e3, '.2f')}) mm"),
                 f"  residual (Σ of squared equation errors, N and N·m): {e['residual']:.4g}; "
                 f"over the report's 5 kinds per pose {e['report_residual']:.4g}, "
                 f"{e['report_residual'] * 25 / (5 * len(e['residuals'])):.4g} per 25 "
                 "equations (report, over its 25: 'inférieure à 1/100')"]
        if e["unobservable"]:
            lines.append(f"  NOT IDENTIFIABLE: {len(e['unobservable'])} combinations are free "
                         "(the gains' scale and which mass is where, with one load): these "
                         "estimates are a gauge's (gains nominal on average, G at C); use "
                         "procedure = 'two_loads'")
        t = s.get("truth")
        if t is not None and "moving_mass_error_kg" in t:
            lines.append(
                "  against the emulator's truth (logging only): gains "
                f"{100 * max(abs(v) for v in t['gain_errors_relative']):.2f} % at most, "
                f"offsets {max(abs(v) for v in t['offset_errors_counts']):.2f} counts, M "
                f"{100 * t['moving_mass_error_kg'] / t['moving_mass']:+.2f} %, G "
                f"{1e3 * max(abs(v) for v in t['com_error_m']):.2f} mm"
                + ("" if t["payload_com_error_m"] is None else
                   f", P {1e3 * max(abs(v) for v in t['payload_com_error_m']):.2f} mm"))
        return lines


def _equipment_truth(robot: Robot) -> dict[str, Any] | None:
    """An emulator's true gains, offsets, moving equipment (M, G) and
    payload centre, with the mass on; None for a robot without truth."""
    if not (isinstance(robot, SupportsTruth) and robot.has_truth):
        return None
    from ..hardware.double_reading import DoubleReading

    inner = robot.inner if isinstance(robot, DoubleReading) else robot
    dyn = getattr(inner, "dynamics", None)
    true = robot.true_force_calibration
    out: dict[str, Any] = {"gains": true.gains, "offsets": true.offsets}
    if dyn is not None:
        m, c = float(dyn.payload_mass), np.asarray(dyn.payload_com, dtype=float)
        total, com = float(dyn.moving_mass), np.asarray(dyn.moving_com, dtype=float)
        M = total - m
        out.update(moving_mass=M, com=(total * com - m * c) / M, payload_com=c)
    return out


def _steady_record(robot: Robot, p: CalibrationParams, pose: int, load: float
                   ) -> tuple[np.ndarray, list[np.ndarray]]:
    """(counts (N, 6), leg lengths) of the first window of ``p.readings``
    samples in which every sensor is steady: its robust spread (1.4826 × the
    median absolute deviation) at most ``p.steady`` counts. The platform
    sways on its dampers for seconds after a move (about 2 N at 2 s on the
    idealised presets' 100 N·s/m); an operator waits for the readings to
    settle.

    Raises:
        UnsafeMoveError: still not steady after ``p.settle_timeout`` [s].
    """
    t_end = robot.time + p.settle_timeout
    table = robot.force_calibration
    while True:
        forces, lengths = [], []
        for _ in range(p.readings):
            r = robot.step()
            forces.append(r.leg_forces)
            lengths.append(r.leg_lengths)
        # The counts, from the forces and the table they were converted with:
        # the ADC's integers, or an unquantised robot's unrounded values.
        c = (np.array(forces) - table.offsets) / table.gains
        spread = 1.4826 * np.median(np.abs(c - np.median(c, axis=0)), axis=0)
        if np.all(spread <= p.steady):
            return c, lengths
        if robot.time >= t_end:
            from ..errors import UnsafeMoveError

            raise UnsafeMoveError(
                f"the force readings at calibration pose {pose} ({load:g} kg on) did not "
                f"settle within {p.settle_timeout:g} s: robust spread "
                f"{np.round(spread, 2).tolist()} counts, the limit is {p.steady:g}",
                "not_steady", float(np.max(spread)), p.steady)


def _combine(counts: np.ndarray, how: str, trim: float) -> np.ndarray:
    """(6,) one pose's counts from (N, 6) samples (see the module docstring)."""
    if how == "mean":
        return np.asarray(counts.mean(axis=0))
    median = np.median(counts, axis=0)
    if how == "median":
        return np.asarray(median)
    keep = np.abs(counts - median[None, :]) <= trim
    return np.asarray((counts * keep).sum(axis=0) / keep.sum(axis=0))


def records_from_log(log: RunLog, geometry: Any, average: str = "trimmed", trim: float = 5.0
                     ) -> list[Observation]:
    """The poses' records of a calibration run's log, combined again by
    ``average`` (``"mean"``, ``"median"`` or ``"trimmed"``, half-width
    ``trim`` counts): the same samples, another choice of record, without
    running the robot again (the poses by forward kinematics of each
    record's median leg lengths, as the run did)."""
    from ..kinematics import forward_kinematics

    poses = log["pose"].astype(int)
    counts = log.stack(*(f"mes{i}" for i in range(1, 7)))
    rho = log.stack(*(f"rho{i}" for i in range(1, 7)))
    out = []
    for k in sorted(set(poses.tolist())):
        rows = poses == k
        fk = forward_kinematics(geometry, rho[rows][0])
        out.append(Observation(fk.pose, _combine(counts[rows], average, trim),
                               float(log["load"][rows][0])))
    return out


def calibrate(robot: Robot, task: str | Path = "calibration") -> Any:
    """Calibrate ``robot`` by the calibration task ``task`` (a file or a
    shipped name; default ``controllers/calibration.toml``) and return its
    :class:`~gauche_pin.hardware.calibration.CalibrationFile` (what a task's
    ``calibration = "calibrate"`` does before its run)."""
    from ..hardware.calibration import CalibrationFile
    from .base import load_task

    cal = load_task(task)
    if not isinstance(cal, CalibrationTask):
        raise ConfigurationError(f"{task} is a {cal.kind} task, not a calibration",
                                 key="calibration")
    estimate, _, _ = cal.measure(robot)
    return CalibrationFile.from_estimate(estimate, robot.describe(), cal.params.procedure)
