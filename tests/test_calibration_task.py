"""The calibration of §2.4.2 as a task, its file, and tasks that run from it.

The procedure runs through the Robot interface only (:class:`InterfaceOnly`
hides the emulator's truth and methods; an :class:`EmulatorOperator` puts
the mass on the emulator behind it, as a person would on hardware)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import InterfaceOnly

from gauche_pin import calibration as cal
from gauche_pin.errors import ConfigurationError, MissingFileError
from gauche_pin.hardware.calibration import CalibrationFile
from gauche_pin.tasks import load_task
from gauche_pin.tasks.calibration import EmulatorOperator, _equipment_truth

ROOT = Path(__file__).resolve().parents[1]
WHERE = (0.031, -0.017)


def _ideal(procedure: str):
    """The calibration on an unquantised, noiseless emulator with spread
    gains and offsets, well damped so that it settles to 1e-6 counts."""
    return load_task("calibration").replace(
        preset="ideal", procedure=procedure, steady=1e-6, settle=1.0,
        mass_position=WHERE).replace_emulator(force_gain_spread=0.03, force_offset_spread=4.0,
                                              damper_damping=800.0)


def _measure(task, **operator):
    emu = task.make_robot()
    task.operator = EmulatorOperator(WHERE, emu)
    try:
        estimate, log, _ = task.measure(InterfaceOnly(emu))  # the interface only
        emu.set_payload(task.params.mass, (*WHERE, task.params.mass_height))
        truth = _equipment_truth(emu)
    finally:
        emu.close()
    return estimate, log, truth


def test_two_loads_on_the_ideal_preset_recover_every_unknown_to_1e_6():
    estimate, log, truth = _measure(_ideal("two_loads"))
    assert estimate.rank == 17 and estimate.identifiable
    assert estimate.calibration.gains == pytest.approx(truth["gains"], rel=1e-6)
    offset_counts = (estimate.calibration.offsets - truth["offsets"]) / truth["gains"]
    assert np.max(np.abs(offset_counts)) < 1e-6
    assert estimate.moving_mass == pytest.approx(truth["moving_mass"], rel=1e-6)
    assert estimate.com == pytest.approx(truth["com"], abs=1e-6)
    assert estimate.payload_com == pytest.approx(truth["payload_com"], abs=1e-6)
    assert estimate.residual < 1e-10
    assert set(np.unique(log["pose"])) == set(range(1, 11)) and set(log["load"]) == {0.0, 2.0}


def test_the_reports_procedure_leaves_which_mass_is_where_unobservable():
    """One mass on five level poses: G and P trade (m·δP = −M·δG) whatever
    the data; the scale is tied only to the few 0.1 mrad the load tilts the
    platform on its dampers, so its standard error is huge on real data.
    The combinations the data determine are recovered to 1e-6."""
    estimate, _, truth = _measure(_ideal("report"))
    assert estimate.rank < 17 and not estimate.identifiable
    assert {n for u in estimate.unobservable for n in u} >= {"Gx", "Gy", "Px", "Py"}
    a, A = estimate.calibration.gains, truth["gains"]
    assert a / a[0] == pytest.approx(A / A[0], rel=1e-6)
    m = 2.0
    s = a[0] / A[0]
    first = (m * estimate.payload_com + estimate.moving_mass * estimate.com)[:2] / s
    assert first == pytest.approx((m * truth["payload_com"] + truth["moving_mass"]
                                   * truth["com"])[:2], abs=1e-6)
    assert estimate.standard_errors["Gx"] == math.inf


@pytest.mark.slow
def test_two_loads_on_the_shared_memory_preset_meet_the_bounds(tmp_path):
    """Quantised, noisy, glitchy readings: gains within 0.5 %, offsets
    within 2 counts, M within 1 %, G and P within 2 mm, and the report's
    residual under 1/100."""
    task = load_task(ROOT / "controllers" / "calibration.toml")
    result = task.run(out=tmp_path / "cal")
    t, e = result.stats["truth"], result.stats["estimate"]
    assert np.max(np.abs(t["gain_errors_relative"])) < 0.005
    assert np.max(np.abs(t["offset_errors_counts"])) < 2.0
    assert abs(t["moving_mass_error_kg"]) < 0.01 * t["moving_mass"]
    assert np.max(np.abs(t["com_error_m"])) < 2e-3
    assert np.max(np.abs(t["payload_com_error_m"])) < 2e-3
    per_25 = e["report_residual"] * 25 / (5 * len(e["residuals"]))  # its 25 equations' worth
    assert per_25 < 0.01 and e["rank"] == 17
    made = CalibrationFile.load(tmp_path / "cal" / "calibration.toml")
    assert made.identifiable and made.robot == {"robot": "emulator", "preset": "shared_memory",
                                                "seed": 0}
    assert made.table.gains == pytest.approx(e["gains_N_per_count"], rel=1e-15)
    assert json.loads((tmp_path / "cal" / "stats.json").read_text())["procedure"] == "two_loads"


def _file(tmp_path, **robot) -> Path:
    rng = np.random.default_rng(5)
    g = load_task("contour_wood").make_robot()
    geometry = g.geometry
    g.close()
    A = geometry.legs.force_count * (1 + rng.uniform(-0.03, 0.03, 6))
    B = rng.uniform(-4, 4, 6)
    obs = []
    from gauche_pin.statics import leg_forces_from_wrench
    from gauche_pin.tasks.calibration import circle_poses

    for load in (0.0, 2.0):
        for T in circle_poses(geometry, 0.02, 5):
            w = cal.equipment_wrench(T, 3.48, (0.0017, -0.0013, -0.0179)) + \
                cal.equipment_wrench(T, load, (0.03, 0.0, 0.02))
            obs.append(cal.Observation(T, (leg_forces_from_wrench(geometry, T, w) - B) / A,
                                       load))
    estimate = cal.solve(geometry, obs, g_z=-0.0179, p_z=0.02)
    made = CalibrationFile.from_estimate(estimate, {"robot": "emulator", "preset":
                                                    "shared_memory", "seed": 0, **robot},
                                         "two_loads", date="2026-12-17T00:00:00+00:00")
    return made.save(tmp_path / "calibration.toml")


def test_a_calibration_file_round_trips_and_refuses_bad_entries(tmp_path):
    path = _file(tmp_path)
    made = CalibrationFile.load(path)
    assert made.moving_mass == pytest.approx(3.48, rel=1e-9) and made.identifiable
    assert made.to_toml() == path.read_text()
    assert made.standard_errors["a1"] is not None and made.date.startswith("2026-12-17")
    text = path.read_text()
    bad = tmp_path / "bad.toml"
    for change, key in ((("moving_mass_kg = ", "moving_mass_kg = -"), "moving_mass"),
                        (("moving_mass_kg = ", "moving_mass_kg = nan #"), "moving_mass"),
                        (("procedure = ", "colour = 1\nprocedure = "), "calibration.colour"),
                        (("rank = 17\n", ""), "calibration.rank")):
        bad.write_text(text.replace(*change, 1))
        with pytest.raises(ConfigurationError, match=key.replace(".", r"\.")):
            CalibrationFile.load(bad)
    bad.write_text(text.replace("gains_N_per_count = [", "gains_N_per_count = [nan, ", 1))
    with pytest.raises(ConfigurationError):
        CalibrationFile.load(bad)
    bad.write_text("not = toml = at all")
    with pytest.raises(ConfigurationError, match="not TOML"):
        CalibrationFile.load(bad)
    with pytest.raises(MissingFileError):
        CalibrationFile.load(tmp_path / "none.toml")


def test_a_task_runs_from_a_calibration_file_on_its_robot_only(tmp_path):
    path = _file(tmp_path)
    task = load_task("contour_wood").replace(calibration=str(path))
    made = CalibrationFile.load(path)
    emu = task.make_robot()
    task.prepare(emu)
    assert emu.force_calibration == made.table  # the readings convert with it
    controller = task.make_controller(emu.link_period, emu.order_latency, emu.geometry)
    assert controller.mass == made.moving_mass and tuple(controller.com) == made.com  # tare
    emu.close()
    other = task.replace(seed=1).make_robot()
    with pytest.raises(ConfigurationError, match="seed"):
        task.prepare(other)
    other.close()
    # a relative path is found beside the task file too
    (tmp_path / "wood.toml").write_text((ROOT / "controllers" / "contour_wood.toml").read_text()
                                        .replace('calibration = "exact"',
                                                 'calibration = "calibration.toml"'))
    assert load_task(tmp_path / "wood.toml").calibration_file.table == made.table
    with pytest.raises(MissingFileError):
        task.replace(calibration=str(tmp_path / "missing.toml"))
    with pytest.raises(ConfigurationError, match="calibration"):
        task.replace(calibration="perfect")
    # the report's procedure's file is refused: its scale and G are arbitrary
    report = CalibrationFile(made.table, made.moving_mass, made.com, "report", 14, 17, 0.0, 0.0,
                             {}, made.date, made.robot)
    with pytest.raises(ConfigurationError, match="two_loads"):
        report.check_robot({"robot": "emulator", "preset": "shared_memory", "seed": 0})


def test_bad_calibration_keys_are_refused_on_load():
    task = load_task("calibration")
    assert task.params.mass == 2.0 and task.params.procedure == "two_loads"
    with pytest.raises(ConfigurationError, match="mass"):
        task.replace(mass=None)
    with pytest.raises(ConfigurationError, match="mass"):
        task.replace(mass=0.0)
    with pytest.raises(ConfigurationError, match="radius"):
        task.replace(radius=0.09)  # beyond the strokes
    with pytest.raises(ConfigurationError, match="poses"):
        task.replace(poses=2)
    with pytest.raises(ConfigurationError, match="procedure"):
        task.replace(procedure="three_loads")
    with pytest.raises(ConfigurationError, match="mass_position"):
        task.replace(mass_position=(0.2, 0.0))
    with pytest.raises(ConfigurationError, match="height"):
        task.replace(height=0.45)  # 6 cm under the nominal pose



@pytest.mark.slow
def test_a_contour_from_its_own_calibration_keeps_the_share_in_band(tmp_path):
    """The wooden block, 60 mm of contour on the bus: calibrated first on
    the same robot (``calibration = "calibrate"``) against the sensors'
    true calibration, the share in 2.5-7.5 N within 3 points."""
    task = load_task("contour_wood").replace(stop_distance=0.06, close_contour=False)
    true = task.replace(calibration="true").run()
    own = task.replace(calibration="calibrate").run(out=tmp_path / "own")
    share = [r.stats["bands"][0]["percent"] for r in (true, own)]
    assert [r.stats["bands"][0]["low_N"] for r in (true, own)] == [2.5, 2.5]
    assert abs(share[0] - share[1]) <= 3.0, share
    made = CalibrationFile.load(tmp_path / "own" / "calibration.toml")  # written beside the run
    assert made.identifiable and made.robot["seed"] == 0
    assert "calibration.toml" in json.loads((tmp_path / "own" / "manifest.json").read_text())[
        "files"]


def test_calibrate_runs_on_the_emulators_twin_without_its_scene():
    """An emulator with an object is calibrated as it stood before the
    object went on: the same preset and seed, hence the same sensors."""
    from gauche_pin.tasks.base import _free_space

    emu = load_task("contour_wood").replace(seed=4).make_robot()
    twin = _free_space(emu)
    assert twin is not emu and twin.scene is None and emu.scene is not None
    assert twin.true_force_calibration == emu.true_force_calibration
    assert twin.describe() == {k: v for k, v in emu.describe().items() if k != "scene"}
    assert _free_space(twin) is twin
    emu.close()
    twin.close()


def test_the_operator_behind_a_double_reading_is_the_emulators_and_a_silent_console_stops(
        monkeypatch):
    import io

    from gauche_pin.errors import UnsafeMoveError
    from gauche_pin.hardware.double_reading import DoubleReading
    from gauche_pin.tasks.calibration import ConsoleOperator

    task = load_task("calibration")
    emu = task.make_robot()
    operator = task._operator(DoubleReading(emu))
    assert isinstance(operator, EmulatorOperator) and operator.emulator is emu
    operator.put_mass(DoubleReading(emu), 2.0, 0.02)
    assert emu.dynamics.payload_mass == 2.0
    truth = _equipment_truth(DoubleReading(emu))  # logged through the wrapper too
    assert truth["moving_mass"] == pytest.approx(emu.dynamics.moving_mass - 2.0)
    emu.close()
    monkeypatch.setattr("sys.stdin", io.StringIO(""))
    with pytest.raises(UnsafeMoveError, match="no operator"):
        ConsoleOperator().put_mass(None, 2.0, 0.02)


def test_the_cli_runs_a_task_from_a_calibration_file(tmp_path):
    from gauche_pin.cli import _parser
    from gauche_pin.cli.runs import task_of

    path = _file(tmp_path)
    args = _parser().parse_args(["run", "contour_wood", "--calibration", str(path)])
    task = task_of(args)
    assert task.params.calibration == str(path)
    assert task.calibration_file.table == CalibrationFile.load(path).table
    with pytest.raises(MissingFileError):
        task_of(_parser().parse_args(["run", "contour_wood", "--calibration",
                                      str(tmp_path / "nothing.toml")]))
