"""The Robot interface fit for a driver: reset as a move, close, calibration,
ground truth as an optional protocol, tasks on any Robot, cheap imports."""

from __future__ import annotations

import ast
import dataclasses
import json
import math
import pickle
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import InterfaceOnly

import gauche_pin as gp
from gauche_pin import errors
from gauche_pin.hardware import (
    Emulator,
    ForceCalibration,
    Robot,
    SupportsTruth,
    truth_of,
)
from gauche_pin.simulation import CrankScene, ObjectScene, Scene
from gauche_pin.tasks import load_task

ROOT = Path(__file__).resolve().parents[1]
G = gp.main_gauche()
Z0 = float(G.nominal_pose.translation[2])


# -- reset is a move; restart teleports ---------------------------------------------


def test_reset_moves_under_position_control_to_the_pose() -> None:
    emu = Emulator.from_preset("shared_memory", seed=2)
    target = gp.report_pose(1.0, -0.5, 50.5, 3, 2, -4)
    t0 = emu.time
    reading = emu.reset(target)
    rho = G.leg_lengths(target)
    tol = 2 * G.legs.length_count
    assert np.abs(reading.leg_lengths - rho).max() <= tol
    assert np.abs(emu.truth().leg_lengths - rho).max() <= tol + G.legs.length_count
    # It took time (a move at ≤ 2 cm/s, not a teleport), and the jacks stayed within limits.
    distance = np.abs(rho - G.nominal_leg_lengths).max()
    assert emu.time - t0 >= distance / G.legs.max_speed
    assert emu.time - t0 < 10.0
    # restart() is the emulator's teleport, back to t = 0 at the nominal pose.
    emu.restart()
    assert emu.time == 0.0
    np.testing.assert_allclose(emu.truth().leg_lengths, G.nominal_leg_lengths, atol=1e-9)


def test_reset_refuses_an_unsafe_move() -> None:
    emu = Emulator.from_preset("ideal")
    far = gp.report_pose(0, 0, 70, 0, 0, 0)  # beyond the strokes
    with pytest.raises(gp.StrokeLimitError):
        emu.reset(far)
    assert emu.time == 0.0  # nothing moved
    # In contact: the tool presses the block's face 5 mm deep, the platform is loaded.
    scene = ObjectScene("wooden_block", (0.0, -0.0225 + 0.005, Z0 + 0.015))
    pressed = Emulator.from_preset("ideal", scene=scene, calibration="exact")
    pressed.advance(0.3)
    with pytest.raises(errors.UnsafeMoveError) as info:
        pressed.reset(force_limit=20.0)
    assert info.value.reason == "force" and abs(info.value.value) > 20.0
    assert isinstance(info.value, RuntimeError)
    # A target that cannot be reached in time stops the legs.
    slow = Emulator.from_preset("ideal")
    with pytest.raises(errors.UnsafeMoveError) as info:
        slow.reset(gp.report_pose(0, 0, 53, 0, 0, 0), timeout=0.05)
    assert info.value.reason == "timeout"
    slow.advance(2 * slow.link_period)
    assert np.abs(slow.truth().jack_speeds).max() == 0.0
    # In contact, the legs were stopped too before the error.
    pressed.advance(2 * pressed.link_period)
    assert np.abs(pressed.truth().jack_speeds).max() == 0.0
    with pytest.raises(gp.ConfigurationError):
        emu.reset(tolerance=0.0)


def test_close_stops_the_legs_and_refuses_what_follows() -> None:
    with Emulator.from_preset("ideal") as emu:
        emu.command_velocity(np.full(6, 0.01))
        emu.advance(0.1)
        assert np.abs(emu.truth().jack_speeds).max() > 0.009
    assert emu.closed
    for call in (emu.read, lambda: emu.advance(0.01), lambda: emu.command_velocity(np.zeros(6)),
                 lambda: emu.command_position(G.nominal_leg_lengths), emu.reset):
        with pytest.raises(errors.RobotClosedError) as info:
            call()
        assert isinstance(info.value, errors.LinkError) and isinstance(info.value,
                                                                        ConnectionError)
    emu.close()  # idempotent
    # The stop was the last order sent before closing.
    last = emu.orders.in_flight[-1][1] if emu.orders.in_flight else emu.orders.active
    assert last.kind == "velocity" and not last.value.any()


def test_an_error_in_a_with_block_survives_a_failing_close() -> None:
    class Lost(InterfaceOnly):
        def _release(self) -> None:
            raise errors.LinkError("the link went down", "test", "lost")

    with pytest.raises(ZeroDivisionError) as info, Lost(Emulator.from_preset("ideal")):
        1 / 0  # noqa: B018
    assert "closing the robot failed too" in "".join(getattr(info.value, "__notes__", []))
    with pytest.raises(errors.LinkError):  # without an error in the block, it is raised
        with Lost(Emulator.from_preset("ideal")):
            pass


def test_describe_and_latency_of_the_emulator() -> None:
    emu = Emulator.from_preset("serial_link", seed=4, scene=CrankScene((0.0, 0.03, Z0)))
    d = emu.describe()
    assert d["robot"] == "emulator" and d["preset"] == "serial_link" and d["seed"] == 4
    assert d["scene"]["kind"] == "crank"
    json.dumps(d)
    p = emu.params
    assert emu.order_latency == pytest.approx(2 * p.link_latency
                                              + p.queue_capacity * p.queue_service_period)
    assert InterfaceOnly(emu).describe() == {"robot": "InterfaceOnly"}
    assert InterfaceOnly(emu).order_latency == 0.0 and InterfaceOnly(emu).lost_orders == 0


# -- calibration through the interface ----------------------------------------------------


def test_force_calibration_tables(tmp_path: Path) -> None:
    emu = Emulator.from_preset("shared_memory", seed=1, **{"force_noise": 0.0})
    nominal = ForceCalibration.nominal(G.legs)
    assert emu.force_calibration == nominal
    np.testing.assert_array_equal(nominal.gains, np.full(6, G.legs.force_count))
    true = emu.true_force_calibration
    assert true != nominal
    emu.set_force_calibration(true)
    emu.advance(emu.link_period * 3)
    r = emu.read()
    np.testing.assert_allclose(r.leg_forces, true.convert(r.leg_force_counts.astype(float)))
    path = true.save(tmp_path / "calibration.json")
    assert ForceCalibration.load(path) == true
    for text, what in (("{", "not JSON"), ('{"gains_N_per_count": [1, 1, 1, 1, 1, 1]}', "keys"),
                       ('{"gains_N_per_count": [1, 1, 1, 1, 1, 0], "offsets_N": [0, 0, 0, 0, 0, '
                        '0]}', "> 0")):
        path.write_text(text)
        with pytest.raises(gp.ConfigurationError, match=what) as info:
            ForceCalibration.load(path)
        assert str(path) in str(info.value)
    with pytest.raises(gp.MissingFileError):
        ForceCalibration.load(tmp_path / "none.json")
    with pytest.raises(gp.NonFiniteError):
        ForceCalibration([np.nan] * 6, [0] * 6)
    with pytest.raises(gp.InputShapeError):
        ForceCalibration([1.0] * 5, [0] * 6)
    assert ForceCalibration(true.gains, true.offsets).gains.flags.writeable is False


# -- ground truth is optional -------------------------------------------------------------


def test_ground_truth_is_an_optional_protocol() -> None:
    emu = Emulator.from_preset("ideal", scene=ObjectScene("wooden_block",
                                                          (0.0, -0.0225, Z0 + 0.015)))
    assert isinstance(emu, SupportsTruth) and emu.has_truth
    truth = truth_of(emu)
    assert truth is not None and len(truth.contacts) == 1
    only = InterfaceOnly(emu)
    assert not isinstance(only, SupportsTruth) and truth_of(only) is None


def test_scenes_are_data_the_emulator_turns_into_contacts() -> None:
    for scene in (ObjectScene("contactor_coil", (0.01, -0.03, Z0 + 0.01), r_tool=1e-3),
                  CrankScene((0.0, 0.02, Z0), radius=0.02)):
        again = Scene.from_description(json.loads(json.dumps(scene.describe())))
        assert again == scene
        emu = Emulator.from_preset("ideal", scene=scene)
        assert emu.scene is scene and len(emu.contacts) == 1
    with pytest.raises(gp.ConfigurationError, match=r"scene\.kind"):
        Scene.from_description({"kind": "teapot"})
    with pytest.raises(gp.ConfigurationError, match="contactor_coil, wooden_block") as info:
        ObjectScene("teapot", (0.0, 0.0, Z0))
    assert info.value.key == "object"
    with pytest.raises(gp.ConfigurationError) as info:
        ObjectScene("wooden_block", (0.0, 0.0, Z0), r_tool=-1.0)
    assert info.value.key == "r_tool" and "in (0, 0.02] m, got -1.0" in str(info.value)
    with pytest.raises(gp.ConfigurationError):
        Emulator.from_preset("ideal", scene="wood")  # type: ignore[arg-type]


# -- tasks on any Robot -------------------------------------------------------------------


def test_a_task_runs_on_a_robot_that_has_only_the_interface() -> None:
    """The contour task on a robot stub that offers the Robot interface and
    nothing else: the procedure needs nothing emulator-only, the log's truth
    columns are NaN, and the robot's own estimates are as on the emulator."""
    task = load_task(ROOT / "controllers" / "contour_wood.toml").replace(
        stop_distance=0.002, max_time=15.0, calibration="none")
    emu = task.make_robot()
    emu.set_force_calibration(emu.true_force_calibration)  # the operator calibrated it
    result = task.run(robot=InterfaceOnly(emu))
    assert len(result.log) > 100 and result.stop in ("stop distance", "time limit")
    assert np.isnan(result.log["true_normal"]).all()
    assert result.log.metadata["robot"] == {"robot": "InterfaceOnly"}
    # The same run on the emulator itself: the same estimates, and the truth beside them.
    direct = task.run(robot=_calibrated(task))
    np.testing.assert_array_equal(direct.log["force"], result.log["force"])
    assert np.isfinite(direct.log["true_normal"]).all()
    assert direct.log.metadata["robot"]["preset"] == "shared_memory"
    # "exact" calibration needs a robot that knows its sensors.
    with pytest.raises(gp.ConfigurationError, match="calibration") as info:
        task.replace(calibration="exact").run(robot=InterfaceOnly(task.make_robot()))
    assert info.value.key == "task.calibration"


def _calibrated(task: Any) -> Robot:
    robot = task.make_robot()
    robot.set_force_calibration(robot.true_force_calibration)
    return robot


def _imports(path: Path, root: Path = ROOT) -> list[tuple[str, tuple[str, ...], str]]:
    """(module, names imported, enclosing function or "") of every import in
    a source file under ``root``, the module resolved against the package."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = ".".join(path.relative_to(root).with_suffix("").parts[:-1])
    where: dict[int, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            for inner in ast.walk(node):
                where.setdefault(id(inner), node.name)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = package.split(".")
            if node.level:
                base = base[: len(base) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            out.append((name, tuple(a.name for a in node.names), where.get(id(node), "")))
        elif isinstance(node, ast.Import):
            out += [(a.name, (), where.get(id(node), "")) for a in node.names]
    return out


EMULATOR_ONLY = ("gauche_pin.hardware.emulator", "gauche_pin.hardware.sensors",
                 "gauche_pin.hardware.actuators", "gauche_pin.hardware.served",
                 "gauche_pin.hardware.server", "gauche_pin.simulation.dynamics",
                 "gauche_pin.simulation.objects", "gauche_pin.simulation.crank",
                 "gauche_pin.simulation.peg", "gauche_pin.simulation.contact",
                 "gauche_pin.model.closed_loop")
EMULATOR_NAMES = {"Emulator", "RobotServer", "PlatformDynamics", "PlanarObjectContact", "Crank",
                  "PegInHole", "Contact", "TruthState"}
# What the experiments and controllers may take from the hardware package: the
# interface, the optional truth protocol, and the emulator's configuration
# (a task file's preset and [emulator] table), never an implementation.
ALLOWED_HARDWARE = {"gauche_pin.hardware.interface", "gauche_pin.hardware.truth",
                    "gauche_pin.hardware.params", "gauche_pin.hardware.calibration",
                    "gauche_pin.hardware.double_reading"}
# (the calibration table and file, and the double reading: a wrapper of any Robot)


@pytest.mark.parametrize("path", sorted((ROOT / "gauche_pin" / "tasks").rglob("*.py"))
                         + sorted((ROOT / "gauche_pin" / "control").rglob("*.py")),
                         ids=lambda p: str(p.relative_to(ROOT / "gauche_pin")))
def test_tasks_and_controllers_import_nothing_emulator_only(path: Path) -> None:
    """A static check: the experiments and controllers import the interface,
    never the emulator, its sensors, the physics or the server; the one
    exception is the default robot factory, ``Task.make_robot`` in
    tasks/base.py, which imports the emulator inside the function."""
    assert _emulator_imports(path) == []


def _emulator_imports(path: Path, root: Path = ROOT) -> list[str]:
    """What ``path`` imports that a task or a controller must not."""
    factory = path == root / "gauche_pin" / "tasks" / "base.py"
    bad = []
    for module, names, function in _imports(path, root):
        if factory and function == "make_robot":
            continue
        hardware = module.startswith("gauche_pin.hardware.") and module not in ALLOWED_HARDWARE
        if module.startswith(EMULATOR_ONLY) or EMULATOR_NAMES & set(names) or hardware:
            bad.append(f"{module}: {', '.join(names)}")
    return bad


def test_the_static_import_check_can_fail(tmp_path: Path) -> None:
    probe = tmp_path / "gauche_pin" / "tasks" / "probe.py"
    probe.parent.mkdir(parents=True)
    for text in ("from ..hardware import Emulator\n",
                 "def f():\n    from ..hardware.emulator import Emulator\n",
                 "from ..simulation.dynamics import PlatformDynamics\n",
                 "from ..hardware.remote import RemoteRobot\n"):
        probe.write_text(text, encoding="utf-8")
        assert _emulator_imports(probe, tmp_path) != [], text
    probe.write_text("from ..hardware.interface import Robot\n", encoding="utf-8")
    assert _emulator_imports(probe, tmp_path) == []


def test_importing_the_interface_and_the_controllers_loads_no_physics() -> None:
    code = ("import sys\n"
            "import gauche_pin.hardware.interface, gauche_pin.control, gauche_pin.tasks\n"
            "import gauche_pin.hardware\n"
            "import json\n"
            "print(json.dumps(sorted(m for m in sys.modules if m.startswith('gauche_pin'))))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    loaded = json.loads(out)
    heavy = [m for m in loaded if m.startswith(EMULATOR_ONLY)]
    assert heavy == [], heavy
    assert "gauche_pin.hardware.interface" in loaded and "gauche_pin.control.cycle" in loaded


# -- one error catalogue ------------------------------------------------------------------


SAMPLES: dict[str, tuple[Any, ...]] = {
    "InputShapeError": ("rho", (5,), "(6,)"),
    "NonFiniteError": ("rho", [math.nan]),
    "InputTypeError": ("rho", ["a"] * 6, "numbers, shape (6,)"),
    "NotARotationError": (np.eye(3) * 2, 3.0, 8.0, 1e-8),
    "NotALineError": (2, 0.3, 1e-4, "|p·q|/(|p|·|q|)"),
    "ConfigurationError": ("must be > 0 m/s, got -1", "task.toml", "task.speed"),
    "MissingFileError": ("/x/y.toml", "task file"),
    "MissingOptionalDependencyError": ("meshcat", "meshcat>=0.3.2,<0.4"),
    "StrokeLimitError": (3, 0.7, (0.35, 0.6)),
    "StrokeLimitFKError": (3, 0.7, (0.35, 0.6)),
    "SingularPoseError": (1e13, 1e12, "statics"),
    "UnsafeMoveError": ("refused", "force", 180.0, 150.0),
    "SimulationDivergedError": (1.5, "leg forces", [math.inf]),
    "ForwardKinematicsError": ("no pose", None, "diverged"),
    "InfeasibleLegLengthsError": ("cannot assemble", None, "infeasible"),
    "LinkError": ("lost", "tcp://127.0.0.1:1", "closed"),
    "LinkTimeoutError": ("read", "tcp://127.0.0.1:1", 2.0),
    "RobotClosedError": ("emulator",),
    "ProtocolError": ("truncated", "12 of 20 bytes"),
    "SubspaceError": (3, 2, 1e-9),
    "OutputPathError": ("runs/wood", "already holds 7 entries"),
    "AssemblyModeError": ("the guess", "below_base", "legs 1-6 point down", (1, 2, 3, 4, 5, 6)),
    "MemoryLimitError": ("an atlas of 5000 × 5000 poses", 1.2e10, 6e9, "half the available "
                         "memory"),
    "ContactNotFoundError": ("no contact", "search exhausted", 0.01, 0.01,
                             ("task.start", "controller.search_distance"), "wood.toml"),
}


def _classes() -> list[type[errors.GauchePinError]]:
    return [getattr(errors, n) for n in errors.__all__
            if isinstance(getattr(errors, n), type)
            and issubclass(getattr(errors, n), errors.GauchePinError)]


@pytest.mark.parametrize("cls", _classes(), ids=lambda c: c.__name__)
def test_every_error_pickles_with_its_data(cls: type) -> None:
    args = SAMPLES.get(cls.__name__, ("something went wrong",))
    error = cls(*args)
    assert isinstance(error, errors.GauchePinError)
    builtin = [b for b in cls.__mro__ if b.__module__ == "builtins" and b not in
               (Exception, BaseException, object)]
    assert builtin or cls is errors.GauchePinError, f"{cls.__name__} mixes in no builtin"
    again = pickle.loads(pickle.dumps(error))
    assert type(again) is cls and str(again) == str(error) and again.args == error.args
    for key, value in vars(error).items():
        other = vars(again)[key]
        if isinstance(value, np.ndarray | list | dict):
            assert repr(other) == repr(value), key
        elif not (isinstance(value, float) and math.isnan(value)):
            assert other == value, key


def test_every_error_class_lives_in_the_catalogue() -> None:
    defined = []
    for path in (ROOT / "gauche_pin").rglob("*.py"):
        if path.name == "errors.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ClassDef) and any(
                    getattr(b, "id", getattr(b, "attr", "")).endswith(("Error", "Exception"))
                    for b in node.bases):
                defined.append(f"{path.relative_to(ROOT)}:{node.name}")
    assert defined == []
    source = (ROOT / "gauche_pin" / "errors.py").read_text(encoding="utf-8")
    assert "Exception.__init__(\n" not in source.split("class GauchePinError")[1].split(
        "class InputShapeError")[1]
    assert "from ." not in source  # no reference up into the package


def test_stop_is_sent_again_until_the_robot_takes_it() -> None:
    """With the shared-memory queue full (an order every link period), a
    single stop order is lost; Robot.stop repeats it until it is taken, and
    the legs then stand still."""
    emu = Emulator.from_preset("shared_memory")
    lost = False
    for _ in range(50):
        lost |= emu.command_velocity(np.full(6, 0.01)).dropped
        emu.advance(emu.link_period)
    assert lost  # the permanent backlog
    status = emu.stop()
    assert not status.dropped and not status.sent.any()
    emu.advance(emu.order_latency + 2 * emu.link_period)
    assert np.abs(emu.truth().jack_speeds).max() == 0.0

    class Deaf(InterfaceOnly):  # a robot whose queue never takes an order
        def command_velocity(self, rho_dot: Any) -> Any:
            return dataclasses.replace(self._robot.command_velocity(rho_dot), dropped=True)

    with pytest.raises(errors.UnsafeMoveError) as info:
        Deaf(Emulator.from_preset("ideal")).stop()
    assert info.value.reason == "stop_lost"
