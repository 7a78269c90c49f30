"""The report's experiments as tasks: definitions, contour following, the
crank, recovery and line-fit strategies (RR-1003 §2.5-2.8)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import gauche_pin as gp
from gauche_pin.control import ContactState, HybridForceController, Mode, load_controller
from gauche_pin.errors import ConfigurationError, GauchePinError, MissingFileError
from gauche_pin.hardware import Emulator
from gauche_pin.simulation.outline import wooden_block
from gauche_pin.tasks import (
    ContactRecovery,
    LineFit,
    RunLog,
    contour_stats,
    edge_friction,
    fit_polygon,
    load_task,
)
from gauche_pin.tasks.following import TRACE_STEP

ROOT = Path(__file__).resolve().parents[1]
TASK_FILES = sorted(p for p in (ROOT / "controllers").glob("*.toml")
                    if "task" in gp._config.load_toml(p))
FOLLOWING_FILES = [p for p in TASK_FILES if "controller" in gp._config.load_toml(p)]
"""The force-following tasks (§2.5, §2.8); the sensors' test and calibration
(§2.4) run no controller and have their own tests."""
CONTROLLER_FILES = sorted(p for p in (ROOT / "controllers").glob("*.toml")
                          if p not in TASK_FILES)
G = gp.main_gauche()


def state(pose: pin.SE3, mode: Mode = Mode.LOST, since: float = 0.0,
          normal=(0.0, -1.0, 0.0), tangent=(1.0, 0.0, 0.0), force=(0.0, 0.0, 0.0),
          travel=(0.0, 0.0, 0.0)):
    return ContactState(0.0, pose, mode, since, pose.translation.copy(), np.array(normal),
                        np.array(tangent), np.array(force), np.array(travel))


# -- definitions -----------------------------------------------------------------------


def test_the_shipped_tasks_are_the_reports_experiments():
    names = {p.stem for p in TASK_FILES}
    assert {"contour_coil", "contour_wood", "contour_spanner", "crank", "sensor_test",
            "calibration"} <= names
    assert {p.stem for p in FOLLOWING_FILES} == {"contour_coil", "contour_wood",
                                                  "contour_spanner", "crank"}
    for path in FOLLOWING_FILES:
        task = load_task(path)
        c = task.controller_table
        assert 4.5 <= c["force_setpoint"] <= 5.0 and 3e-4 <= c["speed"] <= 4e-4  # §2.5
        assert task.params.seed == 0


@pytest.mark.parametrize("path", FOLLOWING_FILES, ids=lambda p: p.stem)
def test_every_task_file_loads_and_runs_a_short_headless_episode(path, tmp_path):
    task = load_task(path).replace(stop_distance=0.003, max_time=30.0)
    result = task.run(out=tmp_path)
    assert len(result.log) > 10 and result.sim_time <= 30.0 + 1e-9
    assert (tmp_path / "log.csv").is_file() and (tmp_path / "stats.json").is_file()
    assert any(p.suffix == ".png" for p in result.files)
    assert np.all(np.abs(result.log.stack(*(f"rhodot{i}" for i in range(1, 7)))) <= 0.02)
    stats = json.loads((tmp_path / "stats.json").read_text())
    assert stats["n_points"] == len(result.log)
    again = RunLog.load(tmp_path)
    np.testing.assert_array_equal(again["force"], result.log["force"])
    assert again.metadata["robot"]["preset"] == task.params.preset


def test_the_statistics_count_contact_by_the_task_threshold_not_the_controller_one():
    """The law's own thresholds (above the force it reads off contact) do not
    change what the statistics call contact: that is the task's
    statistics_threshold, 1 N unless given, for every controller."""
    base = load_task(ROOT / "controllers" / "contour_wood.toml").replace(
        stop_distance=0.002, max_time=20.0).with_controller("report_law")
    law = base.replace_controller(contact_threshold=2.5, lost_threshold=2.0)
    result = law.run()
    assert result.log.metadata["contact_threshold"] == 1.0
    assert result.stats["contact_threshold_N"] == 1.0
    forces = result.log["force"][np.asarray(result.log["held"]) == 0]
    assert result.stats["n_contact"] == int(np.sum(forces >= 1.0))
    assert np.any((forces >= 1.0) & (forces < 2.5))  # samples the law's threshold would drop
    again = law.replace(statistics_threshold=2.5).run()
    assert again.stats["contact_threshold_N"] == 2.5
    assert again.stats["n_contact"] < result.stats["n_contact"]


@pytest.mark.parametrize("path", CONTROLLER_FILES, ids=lambda p: p.stem)
def test_every_controller_file_loads_and_runs_a_short_episode(path):
    emu = Emulator.from_preset("shared_memory")
    controller = load_controller(path, robot=emu)
    for _ in range(20):
        command = controller.update(emu.read())
        assert np.abs(command.rho_dot).max() <= 0.02
        emu.command_velocity(command.rho_dot)
        emu.advance(emu.link_period)
    assert command.ok or command.status == "search_exhausted"


@pytest.mark.parametrize("text, key", [
    ("[task]\ntype = 'contour'\nobjet = 'wooden_block'\n", "task.objet"),
    ("[task]\ntype = 'contour'\nobject = 'teapot'\n", "task.object"),
    ("[task]\ntype = 'contour'\nstop_distance = -1.0\n", "task.stop_distance"),
    ("[task]\ntype = 'contour'\nstop_distance = 'far'\n", "task.stop_distance"),
    ("[task]\ntype = 'contour'\nstart = [0.0, 0.0]\n", "task.start"),
    ("[task]\ntype = 'contour'\nrecovery_angle = 4.0\n", "task.recovery_angle"),
    ("[task]\ntype = 'contour'\nstatistics_threshold = 0.0\n", "task.statistics_threshold"),
    ("[task]\ntype = 'contour'\npreset = 'usb'\n", "task.preset"),
    ("[task]\ntype = 'contour'\nseed = 1.5\n", "task.seed"),
    ("[task]\ntype = 'juggle'\n", "task.type"),
    ("[task]\ntype = 'contour'\n[controller]\nforce_setpoint = 500.0\n",
     "controller.force_setpoint"),
    ("[task]\ntype = 'contour'\n[controller]\nspeed_limit = 1.0\n", "controller.speed_limit"),
    ("[task]\ntype = 'contour'\n[controller.limits]\nperiod = 0.05\n",
     "controller.limits.period"),
    ("[task]\ntype = 'contour'\n[emulator]\nforce_noise = -1.0\n", "emulator.force_noise"),
    ("[task]\ntype = 'contour'\n[emulator]\nwobble = 1\n", "emulator.wobble"),
    ("[task]\ntype = 'contour'\n[emulator]\npreset = 'ideal'\n", "emulator.preset"),
    ("[task]\ntype = 'contour'\n[viewer]\nx = 1\n", "viewer"),
    ("[controller]\ntype = 'hybrid_force'\n", "task"),
    ("[task]\ntype = 'crank'\ncentre = [0.0, 0.2]\n", "task.centre"),
])
def test_malformed_task_files_name_the_file_and_the_key(tmp_path, text, key):
    path = tmp_path / "task.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigurationError) as info:
        load_task(path)
    assert str(path) in str(info.value) and key in str(info.value)
    assert isinstance(info.value, GauchePinError) and isinstance(info.value, ValueError)


def test_a_missing_task_file_is_refused(tmp_path):
    with pytest.raises(MissingFileError):
        load_task(tmp_path / "absent.toml")


# -- recovery and line fit -------------------------------------------------------------


def test_recovery_turns_by_theta_towards_the_contact_then_again_after_L():
    """Figs 2.13-2.14: the first leg at θ from the last direction, towards the
    side of the contact; after L without contact, θ again, same sense."""
    recovery = ContactRecovery(angle=0.5, length=0.004, speed=4e-4)
    T = G.nominal_pose
    v = recovery(state(T, normal=(0.0, -1.0, 0.0), tangent=(1.0, 0.0, 0.0)))
    np.testing.assert_allclose(v, 4e-4 * np.array([math.cos(0.5), -math.sin(0.5), 0.0]))
    moved = pin.SE3(T.rotation, T.translation + 0.002 * v / np.linalg.norm(v))
    np.testing.assert_allclose(recovery(state(moved)), v)  # still the first leg
    far = pin.SE3(T.rotation, T.translation + 0.0041 * v / np.linalg.norm(v))
    v2 = recovery(state(far))
    np.testing.assert_allclose(v2, 4e-4 * np.array([math.cos(1.0), -math.sin(1.0), 0.0]))
    assert recovery.legs == 2
    v3 = recovery(state(far, since=5.0, normal=(0.0, 1.0, 0.0)))  # a new loss, other side
    np.testing.assert_allclose(v3, 4e-4 * np.array([math.cos(0.5), math.sin(0.5), 0.0]))
    with pytest.raises(ConfigurationError):
        ContactRecovery(angle=4.0, length=0.004, speed=4e-4)


def test_recovery_turns_from_the_path_travelled_not_from_a_stray_last_tangent():
    """At a corner the last cycle's force (and so its tangent) can point
    anywhere; the path of the last millimetre cannot. With the operator's
    sense given, the side is the object's whatever the last normal says."""
    T = G.nominal_pose
    stray = dict(normal=(0.6, 0.8, 0.0), tangent=(-0.8, 0.6, 0.0), travel=(1.0, 0.0, 0.0))
    v = ContactRecovery(angle=0.5, length=0.004, speed=4e-4)(state(T, **stray))
    # The path's direction turned, towards the side the stray normal gives (left).
    np.testing.assert_allclose(v, 4e-4 * np.array([math.cos(0.5), math.sin(0.5), 0.0]))
    # rotation_sense = 1: T_t = z × F_c, the object on the right of the travel.
    v = ContactRecovery(angle=0.5, length=0.004, speed=4e-4, sense=1)(state(T, **stray))
    np.testing.assert_allclose(v, 4e-4 * np.array([math.cos(0.5), -math.sin(0.5), 0.0]))
    v = ContactRecovery(angle=0.5, length=0.004, speed=4e-4, sense=-1)(state(T, **stray))
    np.testing.assert_allclose(v, 4e-4 * np.array([math.cos(0.5), math.sin(0.5), 0.0]))
    # The sense agrees with the law's own tangent: T_t = sense·(z × n).
    n = np.array([0.0, 1.0, 0.0])
    for sense in (1, -1):
        t = sense * np.cross([0.0, 0.0, 1.0], n)
        v = ContactRecovery(angle=0.5, length=0.004, speed=4e-4, sense=sense)(
            state(T, normal=(0.6, -0.8, 0.0), travel=tuple(t)))
        assert float(v @ n) > 0.0  # turns towards the object, whatever the stray normal
    with pytest.raises(ConfigurationError, match="sense"):
        ContactRecovery(angle=0.5, length=0.004, speed=4e-4, sense=2)


def test_the_controller_measures_its_travel_over_its_last_window_in_contact():
    """ContactState.travel is the unit chord of the last complete
    TRAVEL_WINDOW of motion in contact, in the task plane; zeros before."""
    from gauche_pin.control.hybrid import TRAVEL_WINDOW as W

    c = HybridForceController.from_params(limits={"period": 0.016, "latency": 0.0})
    assert W == pytest.approx(3e-3)
    p0 = G.nominal_pose.translation
    c._track_travel(p0)
    c._track_travel(p0 + W * np.array([-0.9, 0.1, 0.5]))  # under W in the plane
    np.testing.assert_array_equal(c._travel, np.zeros(3))
    c._track_travel(p0 + W * np.array([-1.2, 0.2, 0.5]))
    first = np.array([-1.2, 0.2, 0.0]) / math.hypot(1.2, 0.2)
    np.testing.assert_allclose(c._travel, first)
    c._track_travel(p0 + W * np.array([-1.2, 0.8, 0.0]))  # a wander under W: not counted
    np.testing.assert_allclose(c._travel, first)
    c._enter(Mode.LOST)  # a new stretch of contact starts its own window...
    c._enter(Mode.CONTACT)
    c._track_travel(p0 + W * np.array([0.0, 0.5, 0.0]))
    np.testing.assert_allclose(c._travel, first)
    c._track_travel(p0 + W * np.array([0.0, 1.6, 0.0]))  # ...and keeps the old until then
    np.testing.assert_allclose(c._travel, [0.0, 1.0, 0.0])


def test_line_fit_uses_the_line_normal_on_a_straight_part_and_restarts_off_it():
    tool = G.nominal_pose.translation + np.array([0.0, -0.022, 0.015])
    fit = LineFit(tool, tolerance=2e-4, min_points=10, min_length=1e-3, max_angle=0.5)
    rng = np.random.default_rng(0)
    answers = []
    for x in np.linspace(0.0, 0.01, 40):  # the platform moves along +x: the tool along −u
        T = pin.SE3(np.eye(3), G.nominal_pose.translation + np.array([x, rng.normal(0, 2e-5),
                                                                      0.0]))
        force = np.array([0.6, -5.0, 0.0])  # tilted by friction
        answers.append(fit(state(T, Mode.CONTACT, force=force)))
    assert answers[5] is None and fit.active
    np.testing.assert_allclose(answers[-1], [0.0, -1.0, 0.0], atol=5e-3)
    T = pin.SE3(np.eye(3), G.nominal_pose.translation + np.array([0.0101, 0.002, 0.0]))
    assert fit(state(T, Mode.CONTACT, force=np.array([0.0, -5.0, 0.0]))) is None  # off the line
    assert fit.restarts == 1
    # On the line but the force turned to another face (a re-entrant corner):
    fit2 = LineFit(tool, tolerance=2e-4, min_points=10, min_length=1e-3, max_angle=0.5)
    for x in np.linspace(0.0, 0.01, 30):
        T = pin.SE3(np.eye(3), G.nominal_pose.translation + np.array([x, 0.0, 0.0]))
        fit2(state(T, Mode.CONTACT, force=np.array([0.0, -5.0, 0.0])))
    assert fit2(state(T, Mode.CONTACT, force=np.array([-5.0, -1.0, 0.0]))) is None
    assert fit2.restarts == 1


# -- whole runs (slow) ------------------------------------------------------------------


@pytest.fixture(scope="module")
def wood_run():
    """Once round the wooden block on the shared-memory link, with the leg
    speeds and forces watched at every physics step."""
    task = load_task(ROOT / "controllers" / "contour_wood.toml")
    worst = {"speed": 0.0, "force": 0.0}

    def watch(s):
        worst["speed"] = max(worst["speed"], float(np.abs(s.jack_rates).max()))
        worst["force"] = max(worst["force"], float(np.abs(s.leg_forces).max()))

    robot = task.make_robot()
    robot.subscribe(watch, every=robot.params.physics_dt)
    result = task.run(robot=robot)
    return task, result, worst


@pytest.mark.slow
def test_wood_is_followed_within_2_5_to_7_5_n_over_70_percent_of_its_contour(wood_run):
    task, result, worst = wood_run
    stats = result.stats
    band = stats["bands"][0]
    print(f"wood, shared memory: {band['percent']:.1f} % in 2.5-7.5 N (report 70 %), "
          f"{stats['bands'][1]['percent']:.1f} % in 4.5-5.5 N (report 26 %), mean contact "
          f"{stats['mean_contact_force_N']:.2f} N (report 5.8 N); {result.sim_time:.0f} s "
          f"simulated in {result.wall_time:.1f} s")
    assert (band["low_N"], band["high_N"]) == (2.5, 7.5) and band["percent"] >= 70.0
    # Once round: the run stops when the tool comes back within 1 mm of where
    # contact began. The tool's centre goes round the block's 200 mm outline
    # offset by its 2 mm radius, 200 + 2π·2 = 212.6 mm, which the statistics
    # measure through the estimate's jitter (robust_length_weights): within
    # the closure tolerance and the 0.2-step corner cuts, a few per cent.
    assert result.stop == "contour closed"
    assert task.params.close_contour and task.params.closure_tolerance == 1e-3
    once_round = wooden_block().perimeter + 2 * math.pi * task.params.tooling().r_tool
    assert stats["contour_length_m"] == pytest.approx(once_round, rel=0.03)
    u, v = result.log["u"][result.log["mode"] == 1], result.log["v"][result.log["mode"] == 1]
    assert math.hypot(u[-1] - u[0], v[-1] - v[0]) <= 1e-3 + 2 * TRACE_STEP  # closed
    assert worst["speed"] <= 0.02 and worst["force"] <= 300.0


@pytest.mark.slow
def test_friction_per_edge_is_found_within_0_05(wood_run):
    """§2.7 on the wood: the polygon of the contact points, then μ per edge
    from the mean force direction, against the emulator's μ (0.3 planed,
    0.7 sawn)."""
    _, result, _ = wood_run
    log = result.log
    contact = log["mode"] == 1
    outline = wooden_block()
    polygon = fit_polygon(log.stack("u", "v")[contact], closed=True, tolerance=5e-4)
    estimates = edge_friction(polygon, log, min_points=20)
    checked = 0
    for est in estimates:
        if not est.enough:
            continue
        # The outline's edge with the same outward normal (the tool's centre
        # path is the outline offset by the tool's radius).
        k = int(np.argmax(outline.edge_normals @ polygon.normals[est.edge]))
        truth = float(np.atleast_1d(outline.mu)[k]) if np.ndim(outline.mu) else float(outline.mu)
        print(f"edge {k}: μ = {est.mu:.3f} ({est.n_points} points), true {truth}")
        # The sensors' bias along the face (half a count and the
        # non-linearity per leg: 0.06 N at 5 N) turns the force by 0.012 rad,
        # 0.013 in μ = tan θ; the stuck points of the first contact lean less
        # than atan μ and pull that edge's mean down (measured −0.037 on it,
        # within 0.007 on the others).
        assert est.mu == pytest.approx(truth, abs=0.05)
        checked += 1
    assert checked >= 4


@pytest.mark.slow
def test_the_serial_link_follows_the_coil_measurably_worse_than_shared_memory():
    """§2.5.1.1: the same coil on both links (the report: the mean contact
    force 72 % versus 33 % above the set-point)."""
    task = load_task(ROOT / "controllers" / "contour_coil.toml").replace(stop_distance=0.1)
    figures = {}
    for preset in ("shared_memory", "serial_link"):
        result = task.replace(preset=preset).run()
        s = result.stats
        true = result.log["true_normal"][result.log["mode"] == 1]
        figures[preset] = (s["bands"][1]["percent"], float(np.sqrt(np.mean((true - 5.0) ** 2))),
                           s["contact_force_excess_percent"])
        print(f"coil, {preset}: {s['bands'][0]['percent']:.1f} % in 2.5-7.5 N, "
              f"{s['bands'][1]['percent']:.1f} % in 4.5-5.5 N, true force RMS error "
              f"{figures[preset][1]:.3f} N, mean contact force "
              f"{s['contact_force_excess_percent']:.1f} % above the set-point")
    assert figures["serial_link"][0] < figures["shared_memory"][0]
    assert figures["serial_link"][1] > figures["shared_memory"][1]


@pytest.mark.slow
def test_the_crank_centre_and_radius_are_found():
    task = load_task(ROOT / "controllers" / "crank.toml").replace(stop_distance=0.06)
    result = task.run()
    s = result.stats
    print(f"crank: centre within {s['centre_error'] * 1e3:.2f} mm, radius within "
          f"{s['radius_error_percent']:.2f} %, turned {s['turned']:.2f} rad")
    assert s["centre_error"] < 2e-3 and s["radius_error_percent"] < 2.0
    assert s["turned"] > 1.5  # the crank did turn (6 cm of a 3 cm radius: 2 rad)


def test_saturated_readings_never_reach_the_logged_contact_force():
    """Figs 2.17 and 2.35 showed spikes of about 59 N, each from one saturated
    count (±300 N on one leg) that passed the glitch rejection while the
    true force stayed at 5 N. With the emulator's saturation ten times the
    preset's, the wood's first contact and its first 10 s on the face: the
    saturated readings are held, flagged in the log and left out of the
    statistics, and no spike reaches the logged contact force."""
    task = load_task(ROOT / "controllers" / "contour_wood.toml").replace(
        stop_distance=0.003, max_time=12.0)
    rate = 10 * task.emulator_params.saturation_rate
    task = type(task)(task.params, task.controller_table, {"saturation_rate": rate}, task.source)
    assert task.emulator_params.saturation_rate == pytest.approx(0.03)
    result = task.run()
    log = result.log
    print(f"worst logged force {np.nanmax(log['force']):.2f} N in {len(log)} readings")
    assert np.nanmax(log["force"]) <= 10.0
    saturated = log["saturated"] != 0
    legs = np.abs(log.stack(*(f"f{i}" for i in range(1, 7))))
    assert saturated.sum() >= 10  # the readings the controller was given were saturated
    assert legs[saturated].max(axis=1).min() > 250.0  # ... at an ADC limit
    assert np.all(log["held"][saturated] != 0)  # and held
    assert (log["mode"] == 1).sum() > 100  # in contact, pressing at 5 N
    assert result.stats["n_saturated"] == int(saturated.sum())
    assert result.stats["n_held"] >= result.stats["n_saturated"]


def _far_from_the_wood(folder: Path) -> Path:
    """The wood's task file with the tool's start 0.5 m from the block."""
    text = (ROOT / "controllers" / "contour_wood.toml").read_text(encoding="utf-8")
    assert "start = [0.0, -0.0225]" in text
    path = folder / "far.toml"
    path.write_text(text.replace("start = [0.0, -0.0225]", "start = [0.0, 0.5]"),
                    encoding="utf-8")
    return path


def test_a_search_that_never_touches_the_object_says_so_and_what_to_change(tmp_path):
    """A contour search with ``start = [0.0, 0.5]`` used to fail on the
    filtered contour's "0 contact samples" about contact_threshold, naming no
    file; the real cause was only in run.json. The run raises a typed error
    that names the search, the distance searched, the keys and the file, and
    carries the run's log."""
    path = _far_from_the_wood(tmp_path)
    task = load_task(path)
    with pytest.raises(gp.errors.ContactNotFoundError) as info:
        task.run(out=tmp_path / "out")
    e = info.value
    assert isinstance(e, GauchePinError) and isinstance(e, RuntimeError)
    assert e.reason == "search exhausted" and e.source == str(path)
    assert e.searched == pytest.approx(0.01, abs=1e-3) and e.search_distance == 0.01
    assert e.keys == ("task.start", "controller.search_velocity", "controller.search_distance")
    assert e.log.metadata["stop"].startswith("search exhausted") and len(e.log) > 10
    message = str(e)
    for words in (str(path), "search exhausted", "went 10.0 mm", "search_distance 10.0 mm",
                  "misses the wooden_block", *e.keys):
        assert words in message, message
    assert "filtered contour" not in message


def test_gauche_pin_run_says_when_the_search_finds_no_contact(tmp_path):
    path = _far_from_the_wood(tmp_path)
    proc = subprocess.run([sys.executable, "-m", "gauche_pin.cli", "run", str(path), "--quiet",
                           "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    err = proc.stderr.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for words in ("ContactNotFoundError", str(path), "search exhausted", "went 10.0 mm",
                  "task.start", "controller.search_velocity", "controller.search_distance"):
        assert words in err, err
    assert "filtered contour" not in err


def test_a_run_that_ends_before_its_first_contact_says_so():
    """The sibling: the time limit before the search reaches the block."""
    task = load_task(ROOT / "controllers" / "contour_wood.toml").replace(max_time=0.5)
    with pytest.raises(gp.errors.ContactNotFoundError) as info:
        task.run()
    e = info.value
    assert e.reason == "time limit" and e.searched < e.search_distance
    message = str(e)
    for words in ("time limit", "max_time 0.5 s", "before any contact", "raise task.max_time",
                  "the wooden_block is 0.5 mm from start", "contour_wood.toml"):
        assert words in message, message


def test_the_contour_length_is_measured_above_the_estimate_jitter():
    assert TRACE_STEP == pytest.approx(5e-4)
    stats = contour_stats(RunLog.from_rows(
        ["t", "u", "v", "force", "mode"],
        [[i, 1e-4 * i, 1e-4 * (i % 2), 5.0, 1] for i in range(101)],
        {"force_setpoint": 5.0, "contact_threshold": 1.0}))
    assert stats.length == pytest.approx(0.01, rel=0.05)  # 10 mm, not 14 mm of zigzag


# -- the command line ---------------------------------------------------------------------


def test_gauche_pin_run_writes_the_outputs_and_prints_the_summary(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "gauche_pin.cli", "run",
         str(ROOT / "controllers" / "contour_wood.toml"), "--out", str(tmp_path),
         "--distance", "0.004", "--preset", "ideal"],
        capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "contour length with the force in 2.5-7.5 N" in proc.stdout
    assert "real time" in proc.stdout and "ideal link" in proc.stdout
    # The wood's figures are the report's 2.23-2.26 (on the ideal preset, drawn as those of
    # the report's bus-to-bus run).
    assert sorted(p.name for p in tmp_path.glob("fig_*.png")) == [
        "fig_2_23_contour_forces.png", "fig_2_24_filtered_contour.png", "fig_2_25_force.png",
        "fig_2_26_force_band.png"]
    bad = subprocess.run([sys.executable, "-m", "gauche_pin.cli", "run",
                          str(tmp_path / "none.toml")], capture_output=True, text=True)
    assert bad.returncode == 2 and "MissingFileError" in bad.stderr


def test_a_shipped_task_runs_by_name_from_any_directory(tmp_path):
    """Issue 10 item 14: the task files are package data, found by name
    (`gauche-pin run contour_wood`, `load_task("contour_wood")`) outside the
    clone; a name that is neither a file nor a shipped task lists them."""
    proc = subprocess.run(
        [sys.executable, "-m", "gauche_pin.cli", "run", "contour_wood", "--max-time", "3",
         "--preset", "ideal", "--quiet"], cwd=tmp_path, capture_output=True, text=True,
        timeout=300)
    assert proc.returncode == 0, proc.stderr
    run = json.loads((tmp_path / "runs" / "wood" / "001" / "run.json").read_text())
    assert Path(run["source"]).name == "contour_wood.toml" and Path(run["source"]).is_file()
    code = ("from gauche_pin.tasks import load_task; t = load_task('crank.toml'); "
            "print(t.name, t.kind, load_task('contour_coil').params.object)")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, timeout=120, check=True).stdout.split()
    assert out == ["crank", "crank", "contactor_coil"]
    bad = subprocess.run([sys.executable, "-m", "gauche_pin.cli", "run", "contour_wod"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1, bad.stderr
    message = json.loads(bad.stderr)["message"]
    assert "contour_wod" in message
    for name in ("contour_coil", "contour_spanner", "contour_wood", "crank"):
        assert name in message
    assert "hybrid_force" not in message  # a controller's file, not a task
    with pytest.raises(MissingFileError, match="the shipped ones: calibration, contour_coil"):
        load_task("controllers/nosuch.toml")
    assert load_task(ROOT / "controllers" / "contour_wood.toml").source == str(
        ROOT / "controllers" / "contour_wood.toml")  # a path still works
