"""The fit of the emulator to the 1989 hardware (issue 11, items 3-4): the
report's cases, the knobs as task settings, the misfit, the studies."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import pytest

from gauche_pin.control import ReportLawController
from gauche_pin.errors import ConfigurationError
from gauche_pin.studies import hardware_1989 as fit
from gauche_pin.tasks import load_task

ROOT = Path(__file__).resolve().parents[1]


def test_the_cases_are_the_reports_four_runs_with_its_numbers():
    by = {c.label: c for c in fit.CASES}
    assert set(by) == {"coil_serial_link", "coil_shared_memory", "wood_shared_memory",
                       "spanner_serial_link"}
    coil = by["coil_serial_link"]
    assert (coil.setpoint, coil.speed) == (4.5, pytest.approx(3e-4))
    assert coil.targets == {"mean_all": 5.54, "std_all": 4.67, "mean_contact": 7.74,
                            "std_contact": 4.12, "excess": 72.0}
    wood = by["wood_shared_memory"]
    assert wood.targets["band_2.5_7.5"] == 70.0 and wood.targets["band_4.5_5.5"] == 26.0
    assert by["spanner_serial_link"].targets["mean_contact"] == 7.62
    assert by["coil_shared_memory"].targets["excess"] == 33.0


def test_every_knobs_base_and_high_are_on_its_grid_and_it_says_why():
    for k in fit.KNOBS:
        assert (k.base is None or k.base in k.grid) and k.high in k.grid, k.name
        assert list(k.grid) == sorted(k.grid), k.name
        assert k.where in ("task", "surface", "emulator", "controller") and len(k.why) > 20


def test_a_setting_becomes_the_cases_task():
    case = next(c for c in fit.CASES if c.label == "coil_serial_link")
    setting = {"r_tool": 7e-4, "roughness": 2e-5, "magnet_force": 2.0,
               "force_noise_moving": 2.0, "force_gain": 3e-3}
    task = fit.case_task(case, setting, distance=0.05)
    p = task.params
    assert p.preset == "serial_link" and p.r_tool == 7e-4
    assert p.surface.roughness == 2e-5 and p.surface.magnet_force == 2.0
    assert p.surface.magnet_edges == (5, 15)
    assert p.stop_distance == 0.05 and not p.close_contour
    assert task.emulator_params.force_noise_moving == 2.0
    assert task.controller_table["force_setpoint"] == 4.5
    assert task.controller_table["speed"] == pytest.approx(3e-4)
    assert task.controller_table["force_gain"] == 3e-3
    controller = task.make_controller(0.072, 0.036)
    assert isinstance(controller, ReportLawController)
    # the start keeps its gap to the object for the smaller tip: 2.5 mm − 2 mm + 0.7 mm
    start = load_task("contour_coil").params.start
    assert p.start[1] - start[1] == pytest.approx(2e-3 - 7e-4)
    wood = next(c for c in fit.CASES if c.label == "wood_shared_memory")
    assert fit.case_task(wood, {"magnet_force": 2.0}).params.tooling().surface.magnet_force == 0.0
    with pytest.raises(ConfigurationError, match="unknown knob 'tip'"):
        fit.case_task(case, {"tip": 1.0})
    with pytest.raises(ConfigurationError, match="r_tool"):
        fit.case_task(case, {"r_tool": -1.0})


def test_a_knob_without_a_base_leaves_each_task_its_own_value():
    """μ̂ has no base: the base setting keeps the controller's own (the
    law's first-pass 0.6 of controllers/report_law.toml, and its entry for
    the coil; the QP's, each object's: the coil's 0.15, the wood's 0.3); a
    setting that gives it sets it for every case, the coil's knob over it."""
    assert "friction_estimate" not in fit.base_setting()
    assert "friction_estimate_coil" not in fit.base_setting()
    by = {c.label: c for c in fit.CASES}
    labels = ("coil_shared_memory", "wood_shared_memory")
    law = {label: fit.case_task(by[label], fit.base_setting()).controller_table[
        "friction_estimate"] for label in labels}
    file = tomllib.loads((ROOT / "controllers" / "report_law.toml").read_text())["controller"]
    coil = file["friction_estimate_by_object"]["contactor_coil"]
    assert law == {"coil_shared_memory": coil, "wood_shared_memory": 0.6}
    assert coil != 0.6  # the coil's own, fitted
    own = {label: fit.case_task(by[label], fit.base_setting(), controller="hybrid_force")
           .controller_table["friction_estimate"] for label in labels}
    assert own == {"coil_shared_memory": 0.15, "wood_shared_memory": 0.3}
    given = {**fit.base_setting(), "friction_estimate": 0.45}
    for case in fit.CASES:
        assert fit.case_task(case, given).controller_table["friction_estimate"] == 0.45
    both = {**given, "friction_estimate_coil": 1.2}
    for case in fit.CASES:
        assert fit.case_task(case, both).controller_table["friction_estimate"] == (
            1.2 if case.object == "contactor_coil" else 0.45)


def test_the_misfit_is_the_sum_of_relative_and_band_errors():
    case = next(c for c in fit.CASES if c.label == "wood_shared_memory")
    ours = {"mean_all": 4.67 * 1.1, "std_all": 2.5, "mean_contact": 5.8, "std_contact": 1.71,
            "band_2.5_7.5": 90.0, "band_4.5_5.5": None}
    m = fit.misfit({case.label: ours}, [case])
    assert m == pytest.approx(0.1 ** 2 + (20.0 / 10.0) ** 2 + 1.0, rel=1e-12)
    exact = {k: v for k, v in case.targets.items()}
    assert fit.misfit({case.label: exact}, [case]) == 0.0
    assert math.isfinite(fit.misfit({case.label: {**exact, "std_all": float("nan")}}, [case]))


def test_a_short_evaluation_runs_the_report_law_and_measures_the_cases():
    case = next(c for c in fit.CASES if c.label == "wood_shared_memory")
    results = fit.evaluate(fit.base_setting(), seeds=1, distance=0.004, jobs=1, cases=[case])
    wood = results[case.label]
    assert set(wood) == set(fit.STATISTICS)
    assert 0.0 < wood["mean_contact"] < 30.0 and 0.0 <= wood["band_2.5_7.5"] <= 100.0
    assert wood["band_4.5_5.5"] <= wood["band_2.5_7.5"]


def test_the_sensitivity_table_shows_each_knobs_change_from_the_base():
    case = fit.CASES[2]
    base = {c.label: {k: 1.0 for k in fit.STATISTICS} for c in fit.CASES}
    moved = {c.label: {k: 1.5 for k in fit.STATISTICS} for c in fit.CASES}
    study = {"rows": {"base": {"results": base, "misfit": 3.0},
                      "r_tool": {"value": 2e-3, "from": 3e-4, "results": moved,
                                 "misfit": 2.5}}}
    table = fit.sensitivity_table(study)
    lines = table.splitlines()
    assert lines[0].startswith("| knob: base → trial | misfit | coil_serial_link mean_all")
    assert lines[2].startswith("| base (ours / report) | 3.00 | ")
    assert f"1.00 / {case.targets['mean_all']:g}" in lines[2]
    assert lines[3].startswith("| r_tool: 0.0003 → 0.002 | 2.50 | +0.50 |")


def test_the_sensitivity_study_moves_each_given_knob_one_grid_step(monkeypatch):
    monkeypatch.setattr(fit, "evaluate", lambda setting, **kw: {
        c.label: {k: float(setting["queue_bus"]) for k in fit.STATISTICS}
        for c in kw.get("cases", fit.CASES)})
    base = {**fit.base_setting(), "queue_bus": 200, "r_tool": 3e-4, "friction_estimate": 0.6,
            "lost_threshold": 2.0, "contact_threshold": 2.5, "friction_estimate_coil": 1.2,
            "recovery_length_wood": 4e-3, "confirm_cycles": 8}
    study = fit.sensitivity(base, seeds=1)
    rows = study["rows"]
    assert rows["queue_bus"]["value"] == 150 and rows["queue_bus"]["from"] == 200  # top: down
    assert rows["r_tool"]["value"] == 5e-4 and rows["friction_estimate"]["value"] == 0.8
    assert rows["lost_threshold"]["value"] == 1.5 and rows["contact_threshold"]["value"] == 3.0
    assert rows["friction_estimate_coil"]["value"] == 1.0  # top of its grid: down
    assert rows["recovery_length_wood"]["value"] == 6e-3
    assert rows["confirm_cycles"]["value"] == 16 and rows["damper_damping"]["value"] == 200.0
    assert set(rows) == {"base"} | {k.name for k in fit.KNOBS}
    assert rows["queue_bus"]["results"]["wood_shared_memory"]["mean_all"] == 150.0
    # a trial runs only the cases its knob acts on; the others are the base's
    assert rows["base"]["ran"] == [c.label for c in fit.CASES]
    assert rows["queue_bus"]["ran"] == ["coil_shared_memory", "wood_shared_memory"]
    assert rows["queue_bus"]["results"]["coil_serial_link"]["mean_all"] == 200.0
    assert rows["magnet_force"]["ran"] == ["coil_serial_link", "coil_shared_memory"]
    assert rows["recovery_length_wood"]["ran"] == ["wood_shared_memory"]
    assert set(rows["r_tool"]["ran"]) == {c.label for c in fit.CASES}
    assert rows["r_tool"]["results"] == rows["base"]["results"]
    ran = []
    monkeypatch.setattr(fit, "evaluate", lambda setting, **kw: ran.append(setting) or {
        c.label: {k: 0.0 for k in fit.STATISTICS} for c in kw.get("cases", fit.CASES)})
    record = {"seeds": 1, "distance": 0.08,
              "history": [{"setting": base, "results": rows["base"]["results"]}]}
    again = fit.sensitivity(base, seeds=1, resume=record)["rows"]
    assert again["base"]["reused"] and again["base"]["results"] == rows["base"]["results"]
    assert not again["r_tool"]["reused"] and len(ran) == len(rows) - 1
    with pytest.raises(ConfigurationError, match="resume"):
        fit.sensitivity(base, seeds=2, resume=record)
    high = fit.sensitivity({k: v for k, v in base.items() if k != "friction_estimate"},
                           moves="high")["rows"]
    assert "friction_estimate" not in high and high["r_tool"]["value"] == 2e-3
    with pytest.raises(ConfigurationError, match="moves"):
        fit.sensitivity(base, moves="both")


def test_a_tasks_controller_and_emulator_keys_can_be_replaced_and_are_checked():
    task = load_task("contour_wood")
    t = task.replace_controller(force_gain=2e-3).replace_emulator(force_noise=0.5)
    assert t.controller_table["force_gain"] == 2e-3 and t.emulator_params.force_noise == 0.5
    assert t.make_controller(0.016, 0.004).params.force_gain == 2e-3
    with pytest.raises(ConfigurationError, match=r"controller\.force_gain"):
        task.replace_controller(force_gain=-1.0)
    with pytest.raises(ConfigurationError, match=r"emulator\.force_noise"):
        task.replace_emulator(force_noise=-1.0)
    with pytest.raises(ConfigurationError, match=r"emulator\.nope"):
        task.replace_emulator(nope=1.0)


def test_the_fit_moves_only_the_named_knobs_down_the_misfit_within_its_budget(monkeypatch):
    """A coordinate search on a known bowl: the misfit is the distance of
    friction_estimate to 0.3 and of queue_serial to 75 in grid steps."""
    fe = next(k for k in fit.KNOBS if k.name == "friction_estimate").grid
    qs = next(k for k in fit.KNOBS if k.name == "queue_serial").grid
    monkeypatch.setattr(fit, "evaluate", lambda setting, **kw: dict(setting))
    monkeypatch.setattr(fit, "misfit", lambda s: float(
        abs(fe.index(s["friction_estimate"]) - fe.index(0.3))
        + abs(qs.index(s["queue_serial"]) - qs.index(75)) + s["queue_bus"] / 1000))
    start = {**fit.base_setting(), "friction_estimate": 0.6, "queue_serial": 50}
    saved = []
    study = fit.fit(start, knobs=["friction_estimate", "queue_serial"], budget=20,
                    record=saved.append)
    assert study["setting"] == {**start, "friction_estimate": 0.3, "queue_serial": 75}
    assert study["misfit"] == pytest.approx(start["queue_bus"] / 1000)
    moved = {k for h in study["history"] for k, v in h["setting"].items() if v != start[k]}
    assert moved == {"friction_estimate", "queue_serial"}  # queue_bus would lower it: untouched
    assert len(saved) == study["evaluations"] == len(study["history"]) <= 20
    short = fit.fit(start, knobs=["friction_estimate"], budget=2)
    assert short["evaluations"] == 2 and short["setting"]["friction_estimate"] == 0.45
    with pytest.raises(ConfigurationError, match="nope"):
        fit.fit(start, knobs=["nope"])


def test_a_trial_runs_again_only_the_cases_its_knob_acts_on(monkeypatch):
    """A coil-only knob re-runs the two coil cases, a serial-link one the
    two serial cases; the others keep the current setting's results."""
    ran = []

    def evaluate(setting, *, cases, **kw):
        ran.append(sorted(c.label for c in cases))
        return {c.label: {"mean_all": setting["friction_estimate_coil"]
                          + setting["queue_serial"] / 1000} for c in cases}

    monkeypatch.setattr(fit, "evaluate", evaluate)
    monkeypatch.setattr(fit, "misfit", lambda r: -sum(v["mean_all"] for v in r.values()))
    start = {**fit.base_setting(), "friction_estimate_coil": 0.8, "queue_serial": 50}
    study = fit.fit(start, knobs=["friction_estimate_coil", "queue_serial"], budget=3)
    assert ran == [sorted(c.label for c in fit.CASES),
                   ["coil_serial_link", "coil_shared_memory"],  # μ̂ 0.6: worse
                   ["coil_serial_link", "coil_shared_memory"]]  # μ̂ 1.0: kept
    assert [h["ran"] for h in study["history"]][1:] == [
        ["coil_serial_link", "coil_shared_memory"]] * 2
    best = study["results"]
    assert best["wood_shared_memory"]["mean_all"] == pytest.approx(0.85)  # the start's
    assert best["coil_shared_memory"]["mean_all"] == pytest.approx(1.05)
    ran.clear()
    fit.fit(study["setting"], knobs=["queue_serial"], budget=2)
    assert ran[1] == ["coil_serial_link", "spanner_serial_link"]
    assert {c.label for c in fit.CASES if c.object == "contactor_coil"} == {
        "coil_serial_link", "coil_shared_memory"}


def test_a_resumed_fit_runs_only_the_settings_its_record_lacks(monkeypatch):
    fe = next(k for k in fit.KNOBS if k.name == "friction_estimate").grid
    ran = []

    def evaluate(setting, **kw):
        ran.append(setting["friction_estimate"])
        return dict(setting)

    monkeypatch.setattr(fit, "evaluate", evaluate)
    monkeypatch.setattr(fit, "misfit", lambda s: float(fe.index(s["friction_estimate"])))
    start = {**fit.base_setting(), "friction_estimate": 0.6}
    first = fit.fit(start, knobs=["friction_estimate"], budget=2, seeds=1, distance=0.05)
    assert ran == [0.6, 0.45] and first["setting"]["friction_estimate"] == 0.45  # budget
    ran.clear()
    more = fit.fit(knobs=["friction_estimate"], budget=6, seeds=1, distance=0.05, resume=first)
    assert ran == [0.3, 0.15]  # from the record's best; 0.45 and 0.6 not run again
    assert more["setting"]["friction_estimate"] == 0.15
    assert [h["setting"]["friction_estimate"] for h in more["history"][:2]] == [0.6, 0.45]
    assert more["evaluations"] == len(more["history"]) <= 6
    with pytest.raises(ConfigurationError, match="resume"):
        fit.fit(resume=first, seeds=2, distance=0.05)


def test_the_command_line_takes_a_records_setting_and_fails_in_one_line(tmp_path, monkeypatch,
                                                                       capsys):
    seen = []
    monkeypatch.setattr(fit, "evaluate", lambda setting, **kw: seen.append(setting) or {
        c.label: dict(c.targets) for c in fit.CASES})
    record = tmp_path / "fit.json"
    record.write_text(json.dumps({"setting": {**fit.base_setting(), "queue_bus": 150}}))
    assert fit.main(["evaluate", "--setting", f"@{record}", "--out", str(tmp_path / "a")]) == 0
    assert seen[-1]["queue_bus"] == 150
    assert json.loads((tmp_path / "a" / "evaluate.json").read_text())["misfit"] == 0.0
    capsys.readouterr()
    assert fit.main(["evaluate", "--setting", f"@{tmp_path / 'none.json'}",
                     "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and json.loads(err[0])["error"] == "MissingFileError"
    (tmp_path / "bad.json").write_text("[1, 2]")
    assert fit.main(["fit", "--resume", str(tmp_path / "bad.json"),
                     "--out", str(tmp_path / "c")]) == 2
    assert "setting" in capsys.readouterr().err


def test_any_setting_of_the_law_thresholds_knobs_is_a_valid_law():
    """The fit moves one knob at a time: every lost threshold of its grid
    must stay at or under every contact threshold (the law refuses the
    reverse), so that no trial is an invalid controller."""
    by = {k.name: k for k in fit.KNOBS}
    assert max(by["lost_threshold"].grid) <= min(by["contact_threshold"].grid)
    case = next(c for c in fit.CASES if c.label == "wood_shared_memory")
    for lost in by["lost_threshold"].grid:
        for made in by["contact_threshold"].grid:
            task = fit.case_task(case, {"lost_threshold": lost, "contact_threshold": made})
            c = task.make_controller(0.016, 0.0).params
            assert (c.lost_threshold, c.contact_threshold) == (lost, made)
