"""The report's own law, ρ̇ = J⁻¹·(V_n + V_t) with no QP (issue 11, item 1).

Independent truths: where no limit binds, the leg-speed QP's solution is
J⁻¹·t* exactly, so an exact (active-set) QP solver and the law agree to
rounding; the order never leaves the jacks' box, whatever the law asks; the
scaling keeps the order's direction.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from gauche_pin.control import (
    HybridForceController,
    HybridForceParams,
    ReportLawController,
    ReportLawParams,
    Status,
    load_controller,
)
from gauche_pin.control.report_law import uniform_scale
from gauche_pin.errors import ConfigurationError, MissingFileError
from gauche_pin.hardware import Emulator, Reading
from gauche_pin.simulation import Outline, PlanarObjectContact
from gauche_pin.tasks import load_task

ROOT = Path(__file__).resolve().parents[1]


def face(preset: str, solver: str, **params):
    """A block's face 0.5 mm from a fixed tool, the sensors calibrated, and
    the QP controller and the report's law with the same parameters."""
    emu = Emulator.from_preset(preset, seed=3)
    emu.set_force_calibration(emu.true_force_calibration)
    z0 = emu.geometry.nominal_pose.translation[2]
    block = Outline(np.array([(-30.0, -20.0), (30.0, -20.0), (30.0, 20.0), (-30.0, 20.0)]) * 1e-3,
                    0.0, 0.03, 0.3, 0.3)
    emu.add_contact(PlanarObjectContact(block, [0.0, -0.0225, z0 + 0.015], k_n=2e4))
    keys = dict(search_velocity=(0.0, -4e-4, 0.0), search_distance=0.01, friction_estimate=0.3,
                solver=solver, **params)
    qp = HybridForceController.for_robot(emu, **keys)
    law = ReportLawController.for_robot(emu, **keys)
    return emu, qp, law


@pytest.mark.parametrize("preset", ["ideal", "shared_memory"])
@pytest.mark.parametrize("solver", ["quadprog", "daqp"])
def test_the_law_gives_the_qps_leg_speeds_where_no_limit_binds(preset, solver):
    """Search, contact and sliding with every fault on: the law and the QP
    read the same readings; no limit binds, so J⁻¹·t* is the QP's optimum,
    which an active-set solver returns to rounding."""
    emu, qp, law = face(preset, solver)
    worst, modes = 0.0, set()
    for _ in range(round(8.0 / emu.link_period)):
        reading = emu.read()
        a, b = qp.update(reading), law.update(reading)
        assert a.ok and b.ok and a.diagnostics.active == ()
        assert b.diagnostics.qp_status == "report_law"
        worst = max(worst, float(np.abs(a.rho_dot - b.rho_dot).max()))
        modes.add(str(b.diagnostics.mode))
        emu.command_velocity(a.rho_dot)
        emu.advance(emu.link_period)
    assert modes == {"search", "contact"}
    assert worst <= 1e-12, worst


def test_with_osqp_the_two_agree_to_the_solvers_tolerance():
    """OSQP stops at its tolerance (eps 1e-9 on a problem scaled to the leg
    speeds): the law is the exact answer it approaches."""
    emu, qp, law = face("ideal", "osqp")
    worst = 0.0
    for _ in range(300):
        reading = emu.read()
        a, b = qp.update(reading), law.update(reading)
        worst = max(worst, float(np.abs(a.rho_dot - b.rho_dot).max()))
        emu.command_velocity(b.rho_dot)
        emu.advance(emu.link_period)
    assert 0.0 < worst <= 1e-7


def test_uniform_scale_is_the_largest_that_fits_and_keeps_the_direction():
    x = np.array([0.03, -0.01, 0.0, 0.005, -0.04, 0.0])
    lo, hi = np.full(6, -0.02), np.full(6, 0.02)
    s = uniform_scale(x, lo, hi)
    assert s == pytest.approx(0.5, abs=1e-15)  # the -0.04 leg binds
    assert np.all(s * x <= hi + 1e-18) and np.all(s * x >= lo - 1e-18)
    assert uniform_scale(x / 10, lo, hi) == 1.0
    hi[1] = 0.0  # a leg that may not extend: the retracting order still fits
    assert uniform_scale(x, lo, hi) == pytest.approx(0.5)
    lo[4] = 0.001  # a box without zero: nothing is safe
    assert np.isnan(uniform_scale(x, lo, hi))


def test_an_order_beyond_the_jacks_is_scaled_down_never_sent():
    """An orientation held 10° away with a stiff hold makes the law ask for
    far more than the jacks' 2 cm/s: the order is scaled into the box, its
    direction kept, and says so."""
    emu = Emulator.from_preset("ideal")
    law = ReportLawController.for_robot(emu, orientation_gain=5.0,
                                        search_velocity=(0.0, -4e-4, 0.0))
    law.set_reference(emu.geometry.nominal_pose * pin.SE3(pin.rpy.rpyToMatrix(0.17, 0.0, 0.0),
                                                          np.zeros(3)))
    reading = emu.read()
    command = law.update(reading)
    vmax = emu.geometry.legs.max_speed
    raw = law.pose_estimator.jinv @ command.diagnostics.twist
    assert np.abs(raw).max() > vmax  # what the literal law asked for
    assert np.abs(command.rho_dot).max() == pytest.approx(vmax, rel=1e-12)
    s = float(np.abs(command.rho_dot).max() / np.abs(raw).max())
    np.testing.assert_allclose(command.rho_dot, s * raw, rtol=1e-12, atol=1e-18)
    assert command.diagnostics.qp_status.startswith("report_law scaled ")


def test_legs_at_their_force_limit_are_never_driven_further():
    """Every leg tensed beyond the force limit may only extend (the blocked
    model's way to unload it): the law's mixed order has no safe scale but
    zero, so nothing moves."""
    emu = Emulator.from_preset("ideal")
    law = ReportLawController.for_robot(emu, search_velocity=(0.0, 4e-4, 0.0))
    reading = emu.read()
    forces = np.full(6, law.params.limits.force_limit * 1.01)
    counts = np.round(forces / emu.geometry.legs.force_count).astype(int)
    command = law.update(dataclasses.replace(reading, leg_forces=forces,
                                             leg_force_counts=counts))
    raw = law.pose_estimator.jinv @ command.diagnostics.twist
    assert raw.min() < 0.0 < raw.max()  # the law would retract some legs
    assert command.ok and np.all(command.rho_dot == 0.0)
    assert command.diagnostics.qp_status == "report_law scaled 0"


def test_a_box_without_zero_speed_is_a_safe_stop(monkeypatch):
    """When the bounds exclude standing still (orders in flight carrying a
    leg past a limit it may not retreat from), the law stops."""
    emu = Emulator.from_preset("ideal")
    law = ReportLawController.for_robot(emu, search_velocity=(0.0, 4e-4, 0.0))
    monkeypatch.setattr(law.qp, "box", lambda *args: (np.full(6, 1e-3), np.full(6, 2e-3)))
    command = law.update(emu.read())
    assert command.status == Status.SAFE_STOP and np.all(command.rho_dot == 0.0)
    assert "cannot retreat" in command.diagnostics.qp_status


def test_the_shipped_report_law_is_the_literal_law():
    """controllers/report_law.toml: no filter, no holds (Fig. 2.1 has none)."""
    emu = Emulator.from_preset("serial_link")
    c = load_controller("report_law", robot=emu)
    assert isinstance(c, ReportLawController) and type(c.params) is ReportLawParams
    assert not c.params.glitch_rejection
    assert c.params.orientation_gain == 0.0 and c.params.height_gain == 0.0
    assert c.params.limits.period == emu.link_period
    # the keys are HybridForceParams' own: the QP controller can read the same table
    assert {f.name for f in dataclasses.fields(ReportLawParams)} == \
        {f.name for f in dataclasses.fields(HybridForceParams)}


def test_a_task_takes_another_controller_and_keeps_its_own_keys():
    task = load_task("contour_coil")
    law = task.with_controller("report_law")
    assert law.controller_table["type"] == "report_law"
    assert law.controller_table["orientation_gain"] == 0.0
    for key in ("force_setpoint", "speed", "search_velocity", "rotation_sense"):
        assert law.controller_table[key] == task.controller_table[key], key
    # the law's own first-pass μ̂ for the coil (fitted, controllers/report_law.toml's
    # per-object table) replaces the task's
    assert task.controller_table["friction_estimate"] == 0.15
    assert law.controller_table["friction_estimate"] == 0.8
    assert law.make_controller(0.016, 0.004).params.friction_estimate == 0.8
    assert "friction_estimate_by_object" not in law.controller_table
    assert law.controller_file is not None and law.controller_file.endswith("report_law.toml")
    assert law.replace(seed=4).controller_file == law.controller_file
    controller = law.make_controller(0.016, 0.004)
    assert isinstance(controller, ReportLawController)
    with pytest.raises(MissingFileError, match="report_law"):
        task.with_controller("report_lw")
    with pytest.raises(ConfigurationError, match="missing \\[controller\\]"):
        task.with_controller(ROOT / "pyproject.toml")


def test_the_law_takes_the_mu_hat_of_the_object_on_the_platform(tmp_path):
    """The per-object table: the task's object's entry, else the file's μ̂;
    a task without an object keeps the file's; a later replace wins."""
    wood = load_task("contour_wood").with_controller("report_law")
    assert wood.controller_table["friction_estimate"] == 0.6  # no wood entry
    crank = load_task("crank").with_controller("report_law")
    assert crank.handled_object is None and crank.controller_table["friction_estimate"] == 0.6
    coil = load_task("contour_coil").with_controller("report_law")
    assert coil.replace_controller(friction_estimate=0.3).make_controller(
        0.016, 0.004).params.friction_estimate == 0.3
    # a file of one's own
    f = tmp_path / "law.toml"
    for table, match in (("wooden_block = 0.45", None),
                         ("wooden_blok = 0.45", "unknown object 'wooden_blok'"),
                         ("wooden_block = -0.1", "finite number"),
                         ("wooden_block = nan", "finite number"),
                         ("wooden_block = true", "finite number")):
        f.write_text("[controller]\ntype = 'report_law'\nfriction_estimate = 0.6\n"
                     f"[controller.friction_estimate_by_object]\n{table}\n")
        if match is None:
            t = load_task("contour_wood").with_controller(f)
            assert t.controller_table["friction_estimate"] == 0.45
        else:
            with pytest.raises(ConfigurationError, match=match) as info:
                load_task("contour_wood").with_controller(f)
            assert info.value.key.startswith("controller.friction_estimate_by_object.")
    f.write_text("[controller]\ntype = 'report_law'\nfriction_estimate_by_object = 3\n")
    with pytest.raises(ConfigurationError, match="must be a table of object name"):
        load_task("contour_wood").with_controller(f)


def test_a_short_wood_run_with_the_report_law_says_so(tmp_path):
    """`gauche-pin run contour_wood --controller report_law`: the summary
    and run.json name the controller; contact is made and followed."""
    proc = subprocess.run([sys.executable, "-m", "gauche_pin.cli", "run", "contour_wood",
                           "--controller", "report_law", "--max-time", "20", "--quiet",
                           "--out", str(tmp_path / "out")], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    first = proc.stdout.splitlines()[0]
    assert first == "wood: contour, shared_memory link, seed 0, report_law controller " \
                    "(report_law.toml)", first
    meta = json.loads((tmp_path / "out" / "run.json").read_text())
    assert meta["controller"] == "report_law"
    assert meta["controller_file"].endswith("report_law.toml")
    stats = json.loads((tmp_path / "out" / "stats.json").read_text())
    assert stats["n_contact"] > 100 and stats["contour_length_m"] > 0.004
    bad = subprocess.run([sys.executable, "-m", "gauche_pin.cli", "run", "contour_wood",
                          "--controller", "nope", "--max-time", "1"], capture_output=True,
                         text=True, timeout=120, cwd=tmp_path)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1, bad.stderr
    assert "report_law" in bad.stderr  # the shipped ones are listed


def test_reading_is_the_only_input():
    law = ReportLawController.for_robot(Emulator.from_preset("ideal"))
    with pytest.raises(TypeError):
        law.update(None)  # type: ignore[arg-type]
    assert isinstance(Emulator.from_preset("ideal").read(), Reading)
