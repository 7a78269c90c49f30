"""Task definitions: the declarative TOML of an experiment, and its run on any robot.

A task file holds up to three tables::

    [task]
    type = "contour"          # the registry name of the task class
    object = "wooden_block"   # the task's own keys (its Params dataclass)
    preset = "shared_memory"  # the emulator's link preset (when the task
    seed = 0                  # builds its own emulator)

    [controller]              # the controller's keys (HybridForceParams, ...);
    force_setpoint = 5.0      # the task fills in limits.period and
                              # limits.latency from the robot unless given

    [emulator]                # optional overrides of the preset's parameters
    force_noise = 0.3

:func:`load_task` validates the whole file when it is loaded: an unknown
table or key, a wrong type or an out-of-range value raises a
:class:`~gauche_pin.errors.ConfigurationError` naming the file and the key.

**Any robot.** :meth:`Task.run` runs the experiment on the robot it is
given, through the :class:`~gauche_pin.hardware.interface.Robot` interface
only, or on an emulator it builds from its ``preset``, ``seed``,
``[emulator]`` table and :meth:`Task.scene` (:meth:`Task.make_robot`). The
scene (the object and the tool, the crank) is the emulator's setup; on
another robot the operator installs it as the task describes it.

**Shipped tasks.** The package ships the report's task files
(``controllers/*.toml``, installed as ``gauche_pin.controllers``):
``load_task("contour_wood")`` finds one by name from any directory
(:func:`shipped_tasks`, :func:`task_file`); a path to a file is read first.

**Outputs.** :meth:`Task.run` checks its output folder before the run: it
refuses a non-empty one unless ``overwrite``, and writes a manifest of the
files the run wrote, so that a folder holds one run's files
(:mod:`gauche_pin._outputs`; ``gauche-pin run`` gives each run a fresh
numbered folder ``runs/<name>/NNN``, :func:`run_folder`).
"""

from __future__ import annotations

import abc
import dataclasses
import json
import math
import time
import typing
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

from .._config import Params, build, load_toml, param
from .._outputs import output_folder, record_run, run_folder
from .._shipped import resolve, shipped
from ..control.base import controller_from_table, for_object, link_limits
from ..control.cycle import QPController
from ..errors import ConfigurationError
from ..geometry import Geometry
from ..hardware.interface import Robot
from ..hardware.params import DEFAULT_PRESET, PRESETS, EmulatorParams, from_mapping
from ..hardware.truth import SupportsTruth
from .log import RunLog

if TYPE_CHECKING:  # pragma: no cover
    from ..simulation.scene import Scene

__all__ = ["TASKS", "LiveDrawer", "LiveViewer", "Progress", "Task", "TaskParams", "TaskResult",
           "load_task", "run_folder", "shipped_tasks", "task_file"]

TASKS: dict[str, type[Task]] = {}
"""Task classes by registry name."""

Progress = Callable[[float, str], None]
"""A progress callback: (fraction done in [0, 1], a short status text)."""


class LiveDrawer(Protocol):
    """What a task's loop draws a run with: ``draw`` a frame (see
    :meth:`gauche_pin.viz.Viewer.draw`), and ``flush`` the last one."""

    def draw(self, pose: Any, leg_forces: Any = None, contact_force: Any = None,
             contour: Any = None, *, force_point: Any = None) -> None: ...

    def flush(self) -> None: ...


@typing.runtime_checkable
class LiveViewer(Protocol):
    """A viewer that draws a run at a bounded rate (a
    :class:`gauche_pin.viz.Viewer`): ``live(clock)`` gives the drawer of one
    run, ``clock`` reading the robot's time [s]."""

    def live(self, clock: Callable[[], float]) -> LiveDrawer: ...


@dataclasses.dataclass(frozen=True)
class TaskParams(Params):
    """Keys every task has (the ``[task]`` table).

    Attributes:
        name: a label for the outputs (default: the file's stem).
        preset: the link preset of the emulator the task builds when it is
            given no robot: ``"ideal"``, ``"shared_memory"`` (16 ms) or
            ``"serial_link"`` (72 ms), §2.3.
        seed: seed of that emulator's random generator.
        max_time: the longest run [s] (robot time), a safety stop.
        calibration: the force calibration the robot converts counts with
            (§2.4.2):

            * a calibration file (``*.toml``, written by the calibration
              task, :class:`~gauche_pin.hardware.calibration.CalibrationFile`;
              a relative path is looked up from the working directory, then
              beside the task file): its gains and offsets, and its M and G
              for the controller's gravity compensation (the tare), on the
              robot it was measured on only;
            * ``"calibrate"``: run the calibration task
              (``controllers/calibration.toml``'s procedure) on the robot
              first, in free space (an emulator's twin without the scene:
              the same sensors before the object is installed), and use its
              result (written as ``calibration.toml`` into the run's
              folder);
            * ``"true"`` (or ``"exact"``): the sensors' true gains and
              offsets, as a perfect calibration would leave them, only on a
              robot that knows them (an emulator): for tests;
            * ``"none"``: the robot's current table (an emulator's is
              nominal: errors of a few N).
        double_reading: read every force sample twice and check them
            (§2.4.1, :class:`~gauche_pin.hardware.double_reading.DoubleReading`):
            a reading then takes two link periods or more.
        double_reading_threshold: the largest difference of two consistent
            counts [counts].
        double_reading_retries: the extra samples taken while legs disagree.
    """

    name: str = ""
    preset: str = DEFAULT_PRESET
    seed: int = param(0, ge=0, lt=2**63)
    max_time: float = param(1800.0, unit="s", gt=0.0, le=86400.0)
    calibration: str = param("exact", nonempty=True)
    double_reading: bool = False
    double_reading_threshold: int = param(20, unit="counts", ge=1, le=4095)
    double_reading_retries: int = param(1, ge=0, le=10)

    def check(self) -> None:
        if self.preset not in PRESETS:
            raise ConfigurationError(f"must be one of {', '.join(PRESETS)}, got {self.preset!r}",
                                     key="preset")
        if self.calibration not in CALIBRATIONS and not self.calibration.endswith(".toml"):
            raise ConfigurationError(f"must be one of {', '.join(map(repr, CALIBRATIONS))} or a "
                                     f"calibration file (.toml), got {self.calibration!r}",
                                     key="calibration")


CALIBRATIONS = ("true", "exact", "calibrate", "none")
"""The ``calibration`` key's words (else a calibration file's path)."""


@dataclasses.dataclass(frozen=True)
class TaskResult:
    """What a run produced.

    Attributes:
        log: the run log (one row per control cycle).
        stats: the task's statistics (JSON-serialisable).
        files: the files written (empty without an output folder).
        stop: why the run ended.
        sim_time: duration of the run in robot time [s].
        wall_time: wall-clock time of the run [s].
    """

    log: RunLog
    stats: dict[str, Any]
    files: tuple[Path, ...]
    stop: str
    sim_time: float
    wall_time: float

    @property
    def real_time_factor(self) -> float:
        """Robot seconds per wall-clock second."""
        return self.sim_time / self.wall_time if self.wall_time > 0.0 else math.inf


class Task(abc.ABC):
    """An experiment: parameters, a controller table and emulator overrides.

    Subclasses set ``kind`` and ``Params``, and implement :meth:`execute`
    (the procedure, on the :class:`~gauche_pin.hardware.interface.Robot`
    interface only) and, when the experiment has an environment,
    :meth:`scene`; they extend :meth:`details` (their lines of :meth:`summary`).

    Args:
        params: the task's parameters (a ``Params`` instance).
        controller: the ``[controller]`` table (``type`` defaults to the
            task's ``controller_type``).
        emulator: overrides of the preset's emulator parameters.
        source: the file the definition came from (for error messages).
    """

    kind: ClassVar[str] = ""
    Params: ClassVar[type]
    controller_type: ClassVar[str | None] = "hybrid_force"
    """The ``[controller]`` table's default ``type``; None for a task that
    runs no controller (its moves are :meth:`Robot.reset
    <gauche_pin.hardware.interface.Robot.reset>`'s, or none): it takes no
    ``[controller]`` table."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.kind:
            TASKS[cls.kind] = cls

    def __init__(self, params: Any, controller: dict[str, Any] | None = None,
                 emulator: dict[str, Any] | None = None, source: str | None = None) -> None:
        if not isinstance(params, self.Params):
            raise ConfigurationError(f"params must be {self.Params.__name__}, got "
                                     f"{type(params).__name__}", source)
        self.params: Any = typing.cast(Any, params)
        self.source = source
        if self.controller_type is None and controller:
            raise ConfigurationError(f"a {self.kind} task runs no controller: it takes no "
                                     "[controller] table", source, "controller")
        self.controller_table = {} if self.controller_type is None else {
            "type": self.controller_type, **(controller or {})}
        self.controller_file: str | None = None  # set by with_controller
        self.emulator_overrides = dict(emulator or {})
        # Validate both tables now, with the preset's link, not at run time.
        if "preset" in self.emulator_overrides:
            raise ConfigurationError("the preset is the task's key (task.preset)", source,
                                     "emulator.preset")
        self.emulator_params: EmulatorParams = from_mapping(
            {"preset": self.params.preset, **self.emulator_overrides}, source, "emulator.")
        self.calibration_file = self._calibration_file()
        self._tare: dict[str, Any] = {}
        self._made_calibration: Any = None
        if self.controller_type is not None:
            self.make_controller(self.emulator_params.link_period,
                                 self.emulator_params.order_latency)

    @classmethod
    def from_params(cls, controller: dict[str, Any] | None = None,
                    emulator: dict[str, Any] | None = None, **params: Any) -> Task:
        """Build from keyword parameters (the fields of ``Params``)."""
        return cls(build(cls.Params, params), controller, emulator)

    def replace(self, **changes: Any) -> Task:
        """The same task with some ``[task]`` keys changed (validated)."""
        return self._rebuilt(params=build(self.params, changes, self.source, "task."))

    def on_preset(self, preset: str) -> Task:
        """The same experiment on another emulator preset (``[task]``
        ``preset``; validated). Here the preset alone changes; a task whose
        set-up depends on the preset's hardware keeps that set-up (the
        contour task keeps its tool's clearance from the object when the
        preset's tip is another size: :meth:`ContourTask.on_preset
        <gauche_pin.tasks.contour.ContourTask.on_preset>`). ``gauche-pin run
        --preset`` runs this."""
        return self.replace(preset=preset)

    def replace_controller(self, **keys: Any) -> Task:
        """The same task with some ``[controller]`` keys changed (validated
        with the task's link), e.g. ``replace_controller(force_setpoint=4.5,
        speed=3e-4)``.

        Raises:
            ConfigurationError: a bad key or value, named as ``controller.<key>``.
        """
        return self._rebuilt(controller={**self.controller_table, **keys})

    def replace_emulator(self, **overrides: Any) -> Task:
        """The same task with some ``[emulator]`` overrides changed (validated
        against the task's preset), e.g. ``replace_emulator(force_noise=0.5)``.

        Raises:
            ConfigurationError: a bad key or value, named as ``emulator.<key>``.
        """
        return self._rebuilt(emulator={**self.emulator_overrides, **overrides})

    def with_controller(self, controller: str | Path) -> Task:
        """The same task with another controller file's ``[controller]``
        table: its keys replace the task's (``type`` included, and the
        ``limits`` table key by key); the task's own keys it does not give
        (the set-point, the speed, the search, the sense of rotation, μ̂)
        stay. ``task.with_controller("report_law")`` runs the task with the
        report's own law (``controllers/report_law.toml``).

        A controller file may give μ̂ per object, in a
        ``[controller.friction_estimate_by_object]`` table
        (:func:`~gauche_pin.control.base.for_object`): the entry of the
        task's :attr:`handled_object`, when there is one, replaces
        ``friction_estimate``, resolved once here; a later
        :meth:`replace_controller` still overrides it.

        Args:
            controller: a controller file, or the name of a shipped one.

        Raises:
            MissingFileError: neither a file nor a shipped controller.
            ConfigurationError: a malformed file, an unknown object or a bad
                μ̂ in the per-object table, or a table the task cannot run
                with (naming both files).
        """
        if self.controller_type is None:
            raise ConfigurationError(f"a {self.kind} task runs no controller: --controller "
                                     "does not apply", self.source, "controller")
        path = resolve(controller, "controller", "controller file",
                       "--controller NAME, with_controller(NAME)")
        data = load_toml(path, "controller file")
        table = data.get("controller")
        if not isinstance(table, dict):
            raise ConfigurationError("missing [controller] table", str(path), "controller")
        table = for_object(table, self.handled_object, str(path))
        merged = {**self.controller_table, **table}
        limits = table.get("limits")
        if isinstance(limits, dict) and isinstance(self.controller_table.get("limits"), dict):
            merged["limits"] = {**self.controller_table["limits"], **limits}
        try:
            return self._rebuilt(controller=merged, controller_file=str(path))
        except ConfigurationError as exc:
            raise ConfigurationError(f"{exc.message} (with the [controller] of {path})",
                                     exc.source, exc.key) from exc

    def _rebuilt(self, *, params: Any = None, controller: dict[str, Any] | None = None,
                 emulator: dict[str, Any] | None = None,
                 controller_file: str | None = None) -> Task:
        """This task with some of its parts replaced, validated again; the
        controller file it was given stays unless another is named."""
        task = type(self)(self.params if params is None else params,
                          self.controller_table if controller is None else controller,
                          self.emulator_overrides if emulator is None else emulator,
                          self.source)
        task.controller_file = self.controller_file if controller_file is None \
            else controller_file
        return task

    @property
    def handled_object(self) -> str | None:
        """The object the task handles (a name of
        :data:`~gauche_pin.simulation.outline.OUTLINES`), against which a
        controller file's per-object table is resolved; None here, the
        contour task's ``object``."""
        return None

    @property
    def name(self) -> str:
        """The run's label."""
        if self.params.name:
            return str(self.params.name)
        return Path(self.source).stem if self.source else self.kind

    # -- the robot and its setup ---------------------------------------------------

    def scene(self, geometry: Geometry) -> Scene | None:
        """The experiment's environment on a platform of ``geometry`` (the
        object and the tool, the crank), or None for free space."""
        return None

    def make_robot(self, geometry: Geometry | None = None) -> Robot:
        """The emulator of the task's preset, overrides, seed and scene (the
        robot :meth:`run` uses when it is given none)."""
        from ..families import main_gauche
        from ..hardware.emulator import Emulator

        g = main_gauche() if geometry is None else geometry
        return Emulator(self.emulator_params, g, seed=self.params.seed, scene=self.scene(g))

    def _calibration_file(self) -> Any:
        """The ``calibration`` key's file, loaded (None for its words).

        Raises:
            MissingFileError: no such file, from the working directory or
                beside the task file.
            ConfigurationError: a malformed file (naming it and the entry).
        """
        name = self.params.calibration
        if name in CALIBRATIONS:
            return None
        from ..hardware.calibration import CalibrationFile

        path = Path(name)
        if not path.is_absolute() and not path.is_file() and self.source:
            beside = Path(self.source).parent / path
            path = beside if beside.is_file() else path
        return CalibrationFile.load(path)

    def prepare(self, robot: Robot) -> None:
        """Set the robot up for the run through its interface: load the force
        calibration the task asks for (its ``calibration`` key), and keep a
        calibration's M and G for the controller's gravity compensation.

        Raises:
            ConfigurationError: ``calibration = "true"`` on a robot that does
                not know its sensors' true coefficients; a calibration file
                measured on another robot, or one that did not determine
                every unknown.
        """
        how = self.params.calibration
        self._tare, self._made_calibration = {}, None
        if how in ("true", "exact"):
            if not (isinstance(robot, SupportsTruth) and robot.has_truth):
                raise ConfigurationError(
                    f"calibration {how!r} needs a robot that knows its sensors' true "
                    f"coefficients (an emulator), not {robot.describe().get('robot')!r}; "
                    "use a calibration file or 'calibrate' on a real robot", self.source,
                    "task.calibration")
            robot.set_force_calibration(robot.true_force_calibration)
        elif how == "calibrate":
            from .calibration import calibrate

            made = calibrate(_free_space(robot))
            made.check_robot(robot.describe(), self.source)
            self._use(robot, made)
            self._made_calibration = made
        elif self.calibration_file is not None:
            self.calibration_file.check_robot(robot.describe(), self.params.calibration)
            self._use(robot, self.calibration_file)

    def _use(self, robot: Robot, made: Any) -> None:
        """Convert with ``made``'s table, and tare with its M and G."""
        robot.set_force_calibration(made.table)
        self._tare = {"moving_mass": made.moving_mass, "moving_com": tuple(made.com)}

    def make_controller(self, period: float, latency: float,
                        geometry: Geometry | None = None) -> QPController:
        """The controller of the ``[controller]`` table for a link of ``period``
        [s] and orders ``latency`` [s] late, which set the limits' period and
        latency unless the table gives them.

        Raises:
            ConfigurationError: a bad table, a period that is not the link's,
                or a task that runs no controller.
        """
        if self.controller_type is None:
            raise ConfigurationError(f"a {self.kind} task runs no controller", self.source,
                                     "controller")
        table = link_limits({**self._tare, **self.controller_table}, period, latency,
                            self.source, "controller.")
        controller = controller_from_table(table, geometry, self.source)
        if not isinstance(controller, QPController):
            raise ConfigurationError(f"a {self.kind} task needs a QP controller",
                                     self.source, "controller.type")
        return controller

    # -- the run ------------------------------------------------------------------

    def run(self, *, robot: Robot | None = None, out: str | Path | None = None,
            progress: Progress | None = None, viewer: Any = None,
            overwrite: bool = False) -> TaskResult:
        """Run the experiment; write the log, figures and statistics into
        ``out`` when given.

        Args:
            robot: the robot to run on (its scene set up as :meth:`scene`
                describes it); default the emulator of :meth:`make_robot`,
                closed after the run.
            out: output folder (created), checked before the run starts. It
                must be empty unless ``overwrite``; the run then writes a
                ``manifest.json`` listing its files.
            progress: called with (fraction, text) as the run goes.
            viewer: a :class:`gauche_pin.viz.Viewer` to draw the run in, at a
                bounded rate (:meth:`~gauche_pin.viz.Viewer.live`: at most
                :data:`~gauche_pin.viz.live.LIVE_RATE` frames per second of
                robot time and of wall time, the last state drawn at the end);
                any other object with ``draw`` is given every cycle.
            overwrite: write into a non-empty ``out``: the files of an earlier
                run there (those its manifest lists) are replaced or removed,
                when this run writes its own; other files stay.

        Raises:
            OutputPathError: ``out`` is empty (``""``), a file, under a file,
                not writable, or non-empty without ``overwrite``; raised
                before the robot is made.
        """
        folder = None if out is None else output_folder(out, overwrite=overwrite)
        owned = robot is None
        bot = self.make_robot() if robot is None else robot
        if not isinstance(bot, Robot):
            raise ConfigurationError(f"robot must be a Robot, got {bot!r}", key="robot")
        p = self.params
        if p.double_reading:  # closing it closes the robot: only when owned
            from ..hardware.double_reading import DoubleReading

            bot = DoubleReading(bot, p.double_reading_threshold, p.double_reading_retries)
        drawer = viewer.live(lambda: bot.time) if isinstance(viewer, LiveViewer) else viewer
        try:
            self.prepare(bot)
            result = self.execute(bot, out=folder, progress=progress, viewer=drawer)
            if drawer is not viewer:
                drawer.flush()  # the run's last state
        finally:
            if owned:
                bot.close()
        if folder is not None and self._made_calibration is not None:  # "calibrate"
            made = self._made_calibration.save(folder / "calibration.toml", overwrite=True)
            result = dataclasses.replace(result, files=(*result.files, made))
        if folder is not None and result.files:
            manifest = record_run(folder, result.files)
            result = dataclasses.replace(result, files=(*result.files, manifest))
        return result

    @abc.abstractmethod
    def execute(self, robot: Robot, *, out: str | Path | None, progress: Progress | None,
                viewer: Any) -> TaskResult:
        """The procedure on a prepared robot (interface only; see :meth:`run`)."""

    def figures(self, log: RunLog, folder: Path) -> list[Path]:
        """The task's figures of a run, written into ``folder`` (none here)."""
        return []

    def write(self, log: RunLog, stats: dict[str, Any], out: str | Path) -> tuple[Path, ...]:
        """The log, ``stats.json`` and the :meth:`figures` in ``out``, which
        then holds this run's files only: those of an earlier run there (the
        files its manifest lists) are removed first, any other file stays.
        :meth:`run` checks ``out`` before the run (refusing a non-empty one
        unless ``overwrite``) and writes the new manifest after; if writing
        fails midway, the files written so far are listed in the manifest (a
        later run there replaces them).

        Raises:
            OutputPathError: ``out`` cannot be written.
        """
        from .._outputs import clear_earlier_run

        folder = output_folder(out, overwrite=True)
        clear_earlier_run(folder)
        before = {e.name for e in folder.iterdir()}
        try:
            files = list(log.save(folder, overwrite=True))
            path = folder / "stats.json"
            path.write_text(json.dumps(stats, indent=2) + "\n", encoding="utf-8")
            files.append(path)
            files.extend(self.figures(log, folder))
        except BaseException:
            written = [folder / e.name for e in folder.iterdir()
                       if e.name not in before and e.is_file()]
            if written:
                record_run(folder, written)
            raise
        return tuple(files)

    def summary(self, result: TaskResult) -> str:
        """The run's summary for a terminal: the robot, why it stopped, the
        times, the task's own :meth:`details`, and the files written."""
        robot = result.log.metadata.get("robot", {})
        robot = robot if isinstance(robot, dict) else {}
        kind = result.log.metadata.get("controller")
        where = result.log.metadata.get("controller_file")
        by = f", {kind} controller" if kind else ""
        by += f" ({Path(where).name})" if where else ""
        how = self.params.calibration
        words = {"true": "the emulator's true table", "exact": "the emulator's true table",
                 "none": "the robot's own table", "calibrate": "calibrated first"}
        lines = [f"{self.name}: {self.kind}, {_robot_words(robot)}{by}",
                 f"  force calibration: {words.get(how, how)}",
                 f"  stopped on: {result.stop}",
                 f"  ran {result.sim_time:.1f} s of robot time in {result.wall_time:.1f} s of "
                 f"wall time ({result.real_time_factor:.1f}× real time)"]
        latency = robot.get("link_latency_ms")
        if isinstance(latency, dict):
            trip, age = latency.get("order_round_trip", {}), latency.get("sample_age", {})
            lines.append(f"  link latency: order round trip {trip.get('median_ms', math.nan):.3g}"
                         f" ms (p95 {trip.get('p95_ms', math.nan):.3g} ms), sample age "
                         f"{age.get('median_ms', math.nan):.3g} ms (p95 "
                         f"{age.get('p95_ms', math.nan):.3g} ms)")
        lines += self.details(result)
        if result.files:
            folder = result.files[0].parent
            lines.append(f"  written to {folder}/: " + ", ".join(p.name for p in result.files))
        return "\n".join(lines)

    def details(self, result: TaskResult) -> list[str]:
        """The task's own summary lines (its statistics, with the report's
        figures beside ours where known)."""
        return []


def _free_space(robot: Robot) -> Robot:
    """The robot to calibrate before a run: ``robot`` itself, in free space
    (on hardware, the operator installs the experiment after), or for an
    emulator with a scene its twin without the scene: the same preset and
    seed, hence the same sensors, as it stands before the object goes on."""
    from ..hardware.double_reading import DoubleReading

    inner = robot.inner if isinstance(robot, DoubleReading) else robot
    twin = getattr(inner, "without_scene", None)  # an emulator's (emulator-only API)
    return robot if twin is None else twin()


def _robot_words(robot: dict[str, Any]) -> str:
    """A robot's :meth:`~gauche_pin.hardware.Robot.describe` in words."""
    if "preset" in robot:
        return f"{robot['preset']} link, seed {robot.get('seed')}"
    if robot.get("robot") == "remote":
        server = robot.get("server")
        behind = f" serving {_robot_words(server)}" if isinstance(server, dict) else ""
        return f"remote robot {robot.get('address')} ({robot.get('mode')}){behind}"
    return str(robot.get("robot", "robot"))


def shipped_tasks() -> dict[str, Path]:
    """The task files shipped with the package, by name (the file's stem,
    ``"contour_wood"``): the ``controllers/*.toml`` that hold a ``[task]``
    table (the others define controllers only)."""
    return shipped("task")


def task_file(task: str | Path) -> Path:
    """The file ``task`` names: a path to an existing file, else the name of
    a shipped task (``"contour_wood"`` or ``"contour_wood.toml"``, see
    :func:`shipped_tasks`), from any working directory.

    Raises:
        MissingFileError: neither a file nor a shipped task's name; the
            message lists the shipped tasks.
    """
    return resolve(task, "task", "task file", "gauche-pin run NAME, load_task(NAME)")


def load_task(path: str | Path) -> Task:
    """The task of a TOML file, or of a shipped task by name
    (``load_task("contour_wood")``; see :func:`task_file` and the module
    docstring).

    Raises:
        MissingFileError: neither a file nor a shipped task (the message
            lists the shipped ones).
        ConfigurationError: a malformed file, naming the file and the key.
    """
    path = task_file(path)
    source = str(path)
    data = load_toml(path, "task file")
    unknown = sorted(set(data) - {"task", "controller", "emulator"})
    if unknown:
        raise ConfigurationError("unknown table; a task file has [task], [controller] and "
                                 "[emulator]", source, unknown[0])
    if "task" not in data or not isinstance(data["task"], dict):
        raise ConfigurationError("missing [task] table", source, "task")
    table = dict(data["task"])
    kind = table.pop("type", None)
    if not isinstance(kind, str) or kind not in TASKS:
        raise ConfigurationError(f"unknown task type {kind!r}; known: {', '.join(sorted(TASKS))}",
                                 source, "task.type")
    for key in ("controller", "emulator"):
        if key in data and not isinstance(data[key], dict):
            raise ConfigurationError("must be a table", source, key)
    cls = TASKS[kind]
    params: Any = build(cls.Params, table, source, "task.")
    return cls(params, data.get("controller"), data.get("emulator"), source)


def wall_clock() -> float:
    """The wall clock of run timings [s]."""
    return time.perf_counter()

