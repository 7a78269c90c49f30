"""The presets fitted to the 1989 hardware (issue 11, item 3): what they hold,
how a task takes its scene from them, and that they are the fit's setting."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from gauche_pin.errors import ConfigurationError, MissingFileError, OutputPathError
from gauche_pin.families import main_gauche
from gauche_pin.hardware.actuators import OrderPipeline
from gauche_pin.hardware.params import HARDWARE_1989, PRESETS, EmulatorParams, preset
from gauche_pin.simulation.surface import SurfaceParams
from gauche_pin.simulation.tooling import FITTED_PRESETS, HARDWARE_1989_FIT, IDEALISED, tooling
from gauche_pin.studies import hardware_1989 as fit
from gauche_pin.tasks import load_task

ROOT = Path(__file__).resolve().parents[1]


def test_the_fitted_presets_are_the_reports_links_with_the_fitted_values():
    for name, link in FITTED_PRESETS.items():
        fitted, base = PRESETS[name], PRESETS[link]
        knob = "queue_bus" if link == "shared_memory" else "queue_serial"
        assert fitted.queue_capacity == HARDWARE_1989[knob]
        assert fitted.force_noise_moving == HARDWARE_1989["force_noise_moving"]
        assert fitted.damper_damping == HARDWARE_1989["damper_damping"] != base.damper_damping
        same = {f.name for f in dataclasses.fields(EmulatorParams)} - {
            "name", "queue_capacity", "force_noise_moving", "damper_damping"}
        for key in same:  # the link, its faults and its rates are the report's link's
            assert getattr(fitted, key) == getattr(base, key), (name, key)
    # the serial link stacks longer than the bus (the report finds it worse)
    assert PRESETS["hardware_1989_serial"].order_latency > PRESETS["hardware_1989"].order_latency


def test_a_preset_gives_the_contour_scene_its_tool_holder_and_surfaces():
    assert tooling("shared_memory", "wooden_block") == IDEALISED
    assert tooling("ideal+overrides", "contactor_coil") == IDEALISED
    wood = tooling("hardware_1989", "wooden_block")
    coil = tooling("hardware_1989_serial+overrides", "contactor_coil")
    assert wood.r_tool == HARDWARE_1989_FIT["r_tool"] == coil.r_tool
    assert wood.surface.roughness == HARDWARE_1989_FIT["roughness"]
    assert wood.surface.magnet_force == 0.0 and wood.surface.magnet_edges == ()
    assert coil.surface.magnet_edges == (5, 15)
    assert coil.surface.magnet_force == HARDWARE_1989_FIT["magnet_force"]


def test_a_tasks_own_keys_replace_the_presets_and_a_surface_table_replaces_it_whole():
    task = load_task("contour_wood")
    assert task.params.r_tool is None and task.params.tooling() == IDEALISED
    fitted = task.replace(preset="hardware_1989")
    assert fitted.params.tooling() == tooling("hardware_1989", "wooden_block")
    own = fitted.replace(r_tool=1e-3, surface=SurfaceParams(chips=5.0))
    t = own.params.tooling()
    assert t.r_tool == 1e-3 and t.surface == SurfaceParams(chips=5.0)
    assert t.tool_stiffness == tooling("hardware_1989", "wooden_block").tool_stiffness
    # the scene the run builds is the resolved one, its surface seeded by the run
    scene = fitted.replace(seed=7).scene(main_gauche())
    contact = scene.contacts(main_gauche())[0]
    assert contact.r_tool == HARDWARE_1989_FIT["r_tool"]
    with pytest.raises(ConfigurationError, match="r_tool"):
        task.replace(r_tool=-1e-3)


def _same_runs(setting: dict) -> None:
    """Every case's task in the fit under ``setting`` is the shipped one: the
    same emulator values, scene, start, law keys and search."""
    for case in fit.CASES:
        studied = fit.case_task(case, setting)
        shipped = fit.fitted_task(case)
        a, b = studied.emulator_params, shipped.emulator_params
        for f in dataclasses.fields(EmulatorParams):
            if f.name != "name":
                assert getattr(a, f.name) == getattr(b, f.name), (case.label, f.name)
        sa, sb = studied.params.tooling(), shipped.params.tooling()
        assert dataclasses.replace(sa, surface=None) == dataclasses.replace(sb, surface=None)
        assert sa.surface == sb.surface, case.label
        assert studied.params.start == shipped.params.start, case.label
        assert studied.params.recovery_length == shipped.params.recovery_length, case.label
        pa, pb = (t.make_controller(a.link_period, a.order_latency).params
                  for t in (studied, shipped))
        for key in LAW_OWN:
            assert getattr(pa, key) == getattr(pb, key), (case.label, key)
        assert studied.controller_table["force_setpoint"] == case.setpoint
        assert shipped.controller_table["force_setpoint"] == case.setpoint


def test_the_fit_setting_of_the_presets_builds_the_fitted_presets_runs():
    """The fit evaluates knobs on the idealised link presets; the fitted
    presets must be the same hardware: the same emulator values and the same
    scene for every case."""
    setting = {**fit.base_setting(), **HARDWARE_1989_FIT,
               **{k: v for k, v in HARDWARE_1989.items()}}
    law_gain = load_task("contour_wood").with_controller("report_law").controller_table.get(
        "force_gain")
    if law_gain is not None:
        setting["force_gain"] = law_gain
    _same_runs(setting)  # the law's and the tasks' own keys: those of their files


def test_velocity_orders_are_whole_units_of_the_controllers_unit():
    g = main_gauche()
    unit = 6.1e-5
    p = preset("shared_memory", velocity_unit=unit, queue_service_period=0.0,
               link_latency=0.0)
    pipe = OrderPipeline(p, g)
    v = np.array([1e-5, 4e-5, -9.2e-5, 3.05e-5 + 1e-9, 0.05, -0.05])
    status = pipe.velocity(v, 0)
    expected = np.array([0.0, unit, -2 * unit, unit, 0.02, -0.02])  # then the jacks' 2 cm/s
    assert status.sent == pytest.approx(expected, abs=1e-15)
    assert status.saturated.tolist() == [False] * 4 + [True, True]
    assert pipe.jack_speeds(0, g.nominal_leg_lengths) == pytest.approx(expected, abs=1e-15)
    # without a unit: the DAC's 9.8 µm/s
    dac = OrderPipeline(preset("shared_memory", queue_service_period=0.0, link_latency=0.0), g)
    sent = dac.velocity(v, 0).sent
    lsb = g.legs.velocity_unit
    assert np.allclose(sent[:4] / lsb, np.rint(sent[:4] / lsb)) and lsb < 1e-5
    with pytest.raises(ConfigurationError, match="velocity_unit"):
        preset("shared_memory", velocity_unit=0.0)


def test_the_validation_table_puts_each_controllers_median_and_range_beside_the_report():
    study = {"seeds": 10, "controllers": ["report_law", "hybrid_force"], "cases": {
        "wood_shared_memory": {"targets": {"mean_contact": 5.8, "band_2.5_7.5": 70.0},
                               "controllers": {
                                   "report_law": {"median": {"mean_contact": 5.5,
                                                             "band_2.5_7.5": 66.0},
                                                  "range": {"mean_contact": [5.0, 6.25],
                                                            "band_2.5_7.5": [60.0, 71.5]}},
                                   "hybrid_force": {"median": {"mean_contact": 5.1,
                                                               "band_2.5_7.5": None},
                                                    "range": {"mean_contact": [5.0, 5.2],
                                                              "band_2.5_7.5": [None, None]}}}}}}
    text = fit.validation_table(study)
    assert "Medians over 10 seeds" in text
    assert "| wood_shared_memory | mean_contact | 5.8 | 5.50 [5.00-6.25] | 5.10 [5.00-5.20] |" \
        in text
    assert "| wood_shared_memory | band_2.5_7.5 | 70 | 66.00 [60.00-71.50] | n/a [n/a-n/a] |" \
        in text


def test_a_validation_refuses_a_folder_with_results_before_running(tmp_path):
    (tmp_path / "earlier.json").write_text("{}")
    with pytest.raises(OutputPathError, match="already holds 1 entry"):
        fit.validate(tmp_path, seeds=1)


def test_a_validation_takes_the_batches_an_earlier_one_ran_without_running_them(
        tmp_path, monkeypatch):
    def no_episodes(tasks, seeds, jobs):
        raise AssertionError(f"ran {sorted(tasks)}")

    monkeypatch.setattr(fit, "_episodes", no_episodes)
    study = fit.validate(tmp_path / "again", seeds=10, controllers=["report_law"],
                         resume=[RECORD / "validation.json"])
    earlier = _validation()
    for case in fit.CASES:
        row = earlier["cases"][case.label]
        assert study["cases"][case.label] == {
            "targets": row["targets"], "controllers": {"report_law":
                                                       row["controllers"]["report_law"]}}
        copied = tmp_path / "again" / case.label / "report_law" / "stats.json"
        assert copied.read_bytes() == (RECORD / case.label / "report_law"
                                       / "stats.json").read_bytes()
    assert len(study["reused"]) == len(fit.CASES) and study["jobs"] is None
    assert (tmp_path / "again" / "validation.md").read_text() == fit.validation_table(study)
    # only the missing batches run: here a controller the record does not hold
    law_only = tmp_path / "again" / "validation.json"
    ran = []
    monkeypatch.setattr(fit, "_episodes", lambda tasks, seeds, jobs: ran.extend(tasks) or {})
    with pytest.raises(KeyError):  # the fake pool returns no batch for them
        fit.validate(tmp_path / "more", seeds=10, resume=[law_only],
                     controllers=["report_law", "hybrid_force"])
    assert sorted(ran) == sorted((c.label, "hybrid_force") for c in fit.CASES)
    with pytest.raises(ConfigurationError, match="ran 10 seeds"):
        fit.validate(tmp_path / "other", seeds=2, resume=[RECORD / "validation.json"])
    (tmp_path / "lone").mkdir()
    (tmp_path / "lone" / "validation.json").write_text(json.dumps(earlier))
    with pytest.raises(MissingFileError, match=r"stats\.json"):
        fit.validate(tmp_path / "lost", seeds=10, resume=[tmp_path / "lone" / "validation.json"])


RECORD = ROOT / "docs" / "hardware_1989"
STAGE2 = RECORD / "stage2_50mm"
"""The first two stages' record (50 mm episodes, a 3 s bus stack): kept as
history, with the QP controllers' validation on that hardware."""

STAGE3 = RECORD / "stage3"
"""Stage 3's record (whole contours, one seed per evaluation) and its
validation, which missed the wood's bands and the coil's contact forces."""

LAW_OWN = ("force_gain", "friction_estimate", "lost_threshold", "contact_threshold",
           "confirm_cycles")
"""Knobs that are the report's law's own keys (controllers/report_law.toml)."""


def test_the_shipped_presets_are_the_recorded_fits_best_setting():
    """docs/hardware_1989/fit.json records the fit (every evaluation, its
    cost); the presets, the law's file and the tasks must hold its best
    setting, so that the record never describes other hardware, law or
    search than the ones shipped."""
    record = json.loads((RECORD / "fit.json").read_text())
    best = min(record["history"], key=lambda h: h["misfit"])
    assert record["setting"] == best["setting"] and record["misfit"] == best["misfit"]
    assert record["distance"] is None and record["seeds"] >= 2  # whole contours, 2 seeds
    shipped = {**HARDWARE_1989, **HARDWARE_1989_FIT}
    for name, value in shipped.items():
        assert record["setting"][name] == pytest.approx(value), name
    _same_runs(record["setting"])
    # the knobs it gives beyond the presets are the law's and the tasks' own
    assert {"friction_estimate_coil", "recovery_length_wood", *LAW_OWN} <= set(record["setting"])
    assert record["evaluations"] == len(record["history"]) <= record["budget"]


# -- the validation record: the report's law on the fitted presets, 10 seeds -------------

def _validation(folder: Path = RECORD) -> dict:
    return json.loads((folder / "validation.json").read_text())


def _law(label: str) -> dict:
    return _validation()["cases"][label]["controllers"]["report_law"]


@pytest.mark.parametrize(("folder", "controllers"), [
    (RECORD, list(fit.VALIDATION_CONTROLLERS)), (STAGE3, ["report_law"]),
    (STAGE2, list(fit.VALIDATION_CONTROLLERS))])
def test_each_validation_ran_its_controllers_on_the_same_ten_seeds(folder, controllers):
    study = _validation(folder)
    assert study["seeds"] >= 10 and study["controllers"] == controllers
    for case in fit.CASES:
        row = study["cases"][case.label]
        assert row["targets"] == case.targets
        fitted = next(f for f, link in FITTED_PRESETS.items() if link == case.preset)
        for name in study["controllers"]:
            r = row["controllers"][name]
            assert r["preset"] == fitted and r["seeds"] == list(range(study["seeds"]))
            batch = json.loads((folder / case.label / name / "stats.json").read_text())
            assert batch["preset"] == fitted and batch["seeds"] == r["seeds"]
            per_seed = [e["stats"]["mean_contact_force_N"] for e in batch["episodes"]]
            assert len(per_seed) == study["seeds"]
            assert r["median"]["mean_contact"] == pytest.approx(float(np.median(per_seed)))
            assert batch["median_and_spread"]["mean_contact_force_N"]["median"] == pytest.approx(
                r["median"]["mean_contact"])


def test_the_current_validation_follows_whole_contours():
    """The report's statistics are of whole contours: the validation follows
    each object once round (the stage-2 one followed 50 mm)."""
    assert _validation()["distance"] is None and _validation(STAGE3)["distance"] is None
    assert _validation(STAGE2)["distance"] == pytest.approx(0.05)
    for case in fit.CASES:
        batch = json.loads((RECORD / case.label / "report_law" / "stats.json").read_text())
        lengths = [e["stats"]["contour_length_m"] for e in batch["episodes"]]
        assert float(np.median(lengths)) > 0.1, case.label  # round the object, not 50 mm


def test_stage_3s_record_shows_what_stage_4_fixed():
    """Stage 3's hardware, law and search missed the wood's bands (its
    searches round the corners counted as contour out of band) and the
    coil's contact forces (the law's one μ̂ of 0.6 holds |F| near
    5·sqrt(1 + 0.6²) = 5.83 N on every object); stage 4 changed the wood's
    recovery L, the coil's μ̂, the serial stack, the dampers' damping and
    the law's confirmation for them."""
    old = _validation(STAGE3)["cases"]
    law = {label: old[label]["controllers"]["report_law"]["median"] for label in old}
    assert law["wood_shared_memory"]["band_2.5_7.5"] < 60.0
    assert law["wood_shared_memory"]["band_4.5_5.5"] < 16.0
    assert law["coil_serial_link"]["mean_contact"] < 0.85 * 7.74
    assert law["coil_shared_memory"]["mean_contact"] < 0.85 * 6.68
    record = json.loads((STAGE3 / "fit.json").read_text())["setting"]
    now = json.loads((RECORD / "fit.json").read_text())["setting"]
    assert {k for k in now if record.get(k) != now[k]} == {
        "recovery_length_wood", "friction_estimate_coil", "queue_serial", "damper_damping",
        "confirm_cycles"}


@pytest.mark.parametrize(("label", "key"), [
    ("coil_shared_memory", "band_2.5_7.5"),
    ("coil_shared_memory", "band_4.5_5.5"),
    ("wood_shared_memory", "band_2.5_7.5"),
    ("wood_shared_memory", "band_4.5_5.5"),
])
def test_the_laws_band_shares_land_within_ten_points_of_the_reports(label, key):
    law = _law(label)
    target = _validation()["cases"][label]["targets"][key]
    assert abs(law["median"][key] - target) <= 10.0, (label, key, law["median"][key])


@pytest.mark.parametrize("label", [
    "coil_serial_link", "coil_shared_memory", "wood_shared_memory", "spanner_serial_link"])
def test_the_laws_mean_contact_force_lands_within_15_percent_of_the_reports(label):
    law = _law(label)
    target = _validation()["cases"][label]["targets"]["mean_contact"]
    assert abs(law["median"]["mean_contact"] - target) <= 0.15 * target, law["median"]


def test_the_serial_links_excess_over_the_setpoint_is_above_the_buss():
    """§2.5.1.1: 72 % on the serial link against 33 % on the bus. On the
    fitted presets the report's law's median serial excess is above its
    bus one (the serial link's deeper stack, 12 s against 1 s, makes it); on
    the stage-2 hardware the QP controller retuned for the stack showed the
    same on every seed."""
    serial = _law("coil_serial_link")["median"]["excess"]
    bus = _law("coil_shared_memory")["median"]["excess"]
    assert serial > bus + 5.0, (serial, bus)
    old = _validation(STAGE2)["cases"]
    for name in ("report_law", "hybrid_force_deep_stack"):
        s, b = (old[c]["controllers"][name] for c in ("coil_serial_link", "coil_shared_memory"))
        assert s["median"]["excess"] > b["median"]["excess"] + 10.0, name
        assert s["range"]["excess"][0] > b["range"]["excess"][1], name


def test_the_qp_controller_was_measured_on_the_stage_2_hardware():
    """Item 5's comparison as recorded on the stage-2 hardware (a 3 s bus
    stack, 50 mm episodes), and what it shows stays true there. On a 3-8 s
    order stack the QP controller as shipped (holds at 2 s⁻¹, unstable
    behind the stack) keeps far less of the contour in band than the
    report's law; retuned for the stack (holds at 0.1 s⁻¹) it keeps most of
    it back, still below the law, and presses at its set-point on the bus
    (it uses each object's μ̂, the law its fitted first-pass one)."""
    study = _validation(STAGE2)
    for label in ("coil_shared_memory", "wood_shared_memory"):
        by = study["cases"][label]["controllers"]
        law, qp, deep = (by[n]["median"] for n in ("report_law", "hybrid_force",
                                                   "hybrid_force_deep_stack"))
        assert qp["band_2.5_7.5"] < law["band_2.5_7.5"] - 20.0, label
        assert qp["band_2.5_7.5"] + 30.0 < deep["band_2.5_7.5"] < law["band_2.5_7.5"], label
        assert abs(deep["excess"]) < 6.0 < law["excess"], label


def test_the_stage_2_whole_contour_record_shows_why_stage_3_fits_whole_contours():
    """Stage 2's hardware (fitted on 50 mm) and the law's old recovery lost
    the wood's contour past its first corner: 19.5 % in 2.5-7.5 N over whole
    contours (report 70 %), the record that started stage 3."""
    batch = json.loads((STAGE2 / "whole_contour_wood" / "stats.json").read_text())
    assert batch["preset"] == "hardware_1989" and batch["seeds"] == list(range(10))
    bands = batch["median_and_spread"]["bands"]
    (wide,) = [b["percent"]["median"] for b in bands if (b["low_N"], b["high_N"]) == (2.5, 7.5)]
    assert wide < 30.0


def test_the_cli_runs_on_a_fitted_preset_the_validations_episodes():
    """``gauche-pin run controllers/contour_wood.toml --preset hardware_1989
    --controller report_law`` must run the validation's wood episodes: the
    same start (moved for the 0.3 mm tip), emulator, scene and law."""
    from gauche_pin.cli import _parser
    from gauche_pin.cli.runs import task_of

    case = next(c for c in fit.CASES if c.label == "wood_shared_memory")
    args = _parser().parse_args(["run", str(ROOT / "controllers/contour_wood.toml"),
                                 "--preset", "hardware_1989", "--controller", "report_law",
                                 "--seeds", "10"])
    cli, shipped = task_of(args), fit.fitted_task(case)
    assert cli.params == shipped.params
    assert cli.emulator_params == shipped.emulator_params
    assert cli.controller_table == shipped.controller_table
    # the tip's clearance at the start is the task's own 0.5 mm, not 2.2 mm
    own = load_task("contour_wood")
    outline_gap = -0.020 - np.array([own.params.start[1], cli.params.start[1]])
    assert outline_gap - np.array([own.params.tooling().r_tool, cli.params.tooling().r_tool]) \
        == pytest.approx([5e-4, 5e-4], abs=1e-15)
    assert cli.params.start == (0.0, -0.0208)


def test_a_start_keeps_its_clearance_along_the_nearest_normal_for_any_tip():
    """Beside a corner the start moves along the radial normal: the tip's
    clearance (distance to the outline minus its radius) is unchanged."""
    from gauche_pin.simulation.outline import OUTLINES

    task = load_task("contour_wood").replace(start=(0.033, -0.023))  # past the corner
    outline = OUTLINES["wooden_block"]()
    before = outline.closest(np.array(task.params.start)).distance - 2e-3
    for r in (3e-4, 1e-3, 3e-3):
        moved = np.array(task.start_for_tip(r))
        assert outline.closest(moved).distance - r == pytest.approx(before, abs=1e-15)
        assert outline.closest(moved).vertex >= 0  # still facing the corner
    assert task.start_for_tip(2e-3) == task.params.start


def test_the_sensitivity_record_is_about_the_shipped_hardware():
    """docs/hardware_1989/sensitivity.json moves each knob one grid step
    from the fitted setting (fit.json's), and each trial ran only the cases
    its knob acts on, the others being the base's episodes."""
    study = json.loads((RECORD / "sensitivity.json").read_text())
    fitted = json.loads((RECORD / "fit.json").read_text())["setting"]
    assert study["base"] == fitted and study["seeds"] == 1
    assert study["distance"] == pytest.approx(0.05) and study["moves"] == "step"
    rows = study["rows"]
    assert set(rows) == {"base"} | {k.name for k in fit.KNOBS if k.name in fitted}
    for name, row in rows.items():
        if name == "base":
            continue
        knob = next(k for k in fit.KNOBS if k.name == name)
        assert row["from"] == fitted[name] and row["value"] in knob.grid
        trial = {**fitted, name: row["value"]}
        assert row["ran"] == [c.label for c in fit.CASES if c.moved_by(trial, fitted)]
        for case in fit.CASES:
            if case.label not in row["ran"]:
                assert row["results"][case.label] == rows["base"]["results"][case.label]
    readme = (ROOT / "README.md").read_text()
    wood = rows["friction_estimate"]["results"]["wood_shared_memory"]["band_4.5_5.5"]
    base = rows["base"]["results"]["wood_shared_memory"]["band_4.5_5.5"]
    assert f"{wood - base:+.1f} |" in readme  # the README's table is this record's


def test_the_qp_controller_was_measured_on_the_fitted_hardware_and_the_readme_quotes_it():
    """Item 5: the same cases and seeds, the report's law against the QP
    controller (as shipped, and with its holds retuned for the stack). On
    the bus the retuned QP holds its set-point where the law presses above
    it; behind the serial stack both press well above."""
    study = _validation()
    readme = (ROOT / "README.md").read_text()
    med = {c: {n: r["median"] for n, r in row["controllers"].items()}
           for c, row in study["cases"].items()}
    for case in ("coil_shared_memory", "wood_shared_memory"):
        deep, law = med[case]["hybrid_force_deep_stack"], med[case]["report_law"]
        assert abs(deep["excess"]) < 5.0 < law["excess"]
        assert deep["std_contact"] < law["std_contact"]
        assert deep["band_4.5_5.5"] > law["band_4.5_5.5"]
    for case in ("coil_serial_link", "spanner_serial_link"):
        assert med[case]["hybrid_force_deep_stack"]["excess"] > 30.0
    for case, key in (("coil_shared_memory", "band_4.5_5.5"),
                      ("wood_shared_memory", "mean_contact")):
        r = study["cases"][case]["controllers"]["hybrid_force_deep_stack"]
        lo, hi = r["range"][key]
        text = (f"{r['median'][key]:.1f} [{lo:.1f}-{hi:.1f}] %" if key.startswith("band")
                else f"{r['median'][key]:.2f} [{lo:.2f}-{hi:.2f}] N")
        assert text in readme, text
    runs = study["runs"]  # the two runs it merges, and what each cost
    assert sum(r["wall_time_s"] for r in runs.values()) == pytest.approx(study["wall_time_s"])
    assert runs["hybrid_force, hybrid_force_deep_stack"]["wall_time_s"] > 3600.0
