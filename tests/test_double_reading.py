"""The double reading of §2.4.1: two samples per reading, compared; a leg
that disagrees is retried, then reported as not a measurement."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import InterfaceOnly

from gauche_pin.errors import ConfigurationError
from gauche_pin.hardware import Emulator, Reading, Robot
from gauche_pin.hardware.double_reading import DoubleReading
from gauche_pin.tasks import load_task


class Scripted(InterfaceOnly):
    """An emulator whose force counts follow a script: the k-th read after
    k advances takes row k (the forces follow the counts, a count at an ADC
    limit is saturated)."""

    def __init__(self, robot: Robot, script: list[list[int]]) -> None:
        super().__init__(robot)
        self.script = [np.array(r) for r in script]
        self.k = 0

    def advance(self, duration: float) -> None:
        super().advance(duration)
        self.k += 1

    def read(self) -> Reading:
        r = super().read()
        c = self.script[min(self.k, len(self.script) - 1)]
        return dataclasses.replace(r, leg_force_counts=c, leg_forces=c * 0.15,
                                   force_saturated=(c <= -2048) | (c >= 2047))


BASE = [100, 100, 100, 100, 100, 100]
GLITCH = [100, 125, 100, 100, 100, 100]


def _double(script: list[list[int]], retries: int = 1) -> DoubleReading:
    return DoubleReading(Scripted(Emulator.from_preset("ideal"), script), threshold=10,
                         retries=retries)


def test_two_agreeing_samples_make_a_reading_one_link_period_later():
    robot = _double([BASE, [101, 99, 100, 100, 100, 100]])
    t0 = robot.time
    r = robot.read()
    assert robot.time - t0 == pytest.approx(robot.link_period)  # the cost: a period more
    assert list(r.leg_force_counts) == [101, 99, 100, 100, 100, 100]  # the second sample
    assert not r.force_saturated.any() and robot.samples == 2 and robot.retried == 0
    robot.close()
    assert robot.closed


def test_a_lone_glitch_is_outvoted_by_a_retry_and_a_persistent_one_rejected():
    robot = _double([BASE, GLITCH, BASE])  # the retry agrees with the first sample
    r = robot.read()
    assert list(r.leg_force_counts) == BASE and not r.force_saturated.any()
    assert robot.retried == 1 and robot.samples == 3 and robot.rejected.sum() == 0
    robot = _double([BASE, GLITCH, [100, 140, 100, 100, 2047, 100]])
    r = robot.read()  # leg 2 never agrees: its median; leg 5 had agreed before it saturated
    assert not r.force_saturated.any() and r.leg_force_counts[1] == 125
    assert robot.voted.tolist() == [0, 1, 0, 0, 0, 0] and robot.rejected.sum() == 0
    assert r.leg_force_counts[4] == 100 and r.leg_forces[4] == pytest.approx(15.0)
    robot = _double([BASE, [100, 100, 100, 100, 2047, 100], [100, 100, 100, 100, -2048, 100]])
    assert robot.read().leg_force_counts[4] == 100  # two saturations sort to the ends
    robot = _double([BASE, [100, 100, 100, 100, 2047, 100]], retries=0)
    assert robot.read().force_saturated.tolist() == [False] * 4 + [True, False]
    assert robot.describe()["double_reading"]["rejected"] == [0, 0, 0, 0, 1, 0]
    with pytest.raises(ConfigurationError, match="threshold"):
        DoubleReading(robot, threshold=0)
    with pytest.raises(ConfigurationError, match="retries"):
        DoubleReading(robot, retries=-1)


def test_on_a_glitchy_emulator_no_glitch_gets_through():
    """shared_memory: 5 % of samples glitched by 21-30 counts; behind the
    double reading, a reading of a resting platform off by more than the
    threshold is flagged as not a measurement, and few are."""
    emu = Emulator.from_preset("shared_memory", seed=3)
    emu.advance(15.0)  # past the start's sway on the dampers
    robot = DoubleReading(emu, threshold=10, retries=1)
    readings = [robot.read() for _ in range(600)]
    counts = np.array([r.leg_force_counts for r in readings])
    flagged = np.array([r.force_saturated for r in readings])
    off = np.abs(counts - np.median(counts, axis=0)) > 10
    # A glitch gets through only when two successive samples of a leg glitch alike
    # (about 4e-5 per leg and pair): against the 5 % of single readings.
    raw = np.array([emu.step().leg_force_counts for _ in range(1200)])
    raw_off = np.abs(raw - np.median(raw, axis=0)) > 10
    assert raw_off.any(axis=1).mean() > 0.03
    assert (off & ~flagged).sum() <= 2 and (off & ~flagged).sum() < raw_off.sum() / 50
    assert robot.retried > 20  # glitches were seen (about one sample in ten of two)
    assert flagged.sum() == robot.rejected.sum() == 0  # a third sample settles them
    assert robot.samples == 1200 + robot.retried
    emu.close()


def test_a_task_switches_it_on_in_its_toml():
    task = load_task("sensor_test").replace(readings=(40,), double_reading=True, settle=0.1)
    result = task.run()
    d = result.log.metadata["robot"]["double_reading"]
    assert d["readings"] >= 40 and d["samples"] >= 2 * d["readings"]
    with pytest.raises(ConfigurationError, match="double_reading_threshold"):
        task.replace(double_reading_threshold=0)


def test_the_double_reading_study_measures_the_cycle_rate_it_costs():
    """One short contour each way on the bus: the double reading halves the
    cycle rate (two samples a cycle, a few three) and the controller then
    holds few glitches; the study's table shows both rows."""
    from gauche_pin.studies import double_reading as study

    logs = {f: study._task("shared_memory", f, 0.002).run().log for f in study.FILTERS}
    base, double = (study.episode_metrics(logs[f]) for f in study.FILTERS)
    assert base["samples_per_reading"] is None and double["double_reading_flagged"] == 0
    assert 2.0 <= double["samples_per_reading"] < 2.3
    assert double["cycles_per_s"] == pytest.approx(base["cycles_per_s"] / 2, rel=0.1)
    assert base["cycles_per_s"] == pytest.approx(1 / 0.016, rel=0.05)  # one per link period
    assert double["held_readings"] < base["held_readings"] / 5  # few glitches reach it
    assert base["rms_measured_vs_true_N"] < 0.5 and base["contact_cycles"] > 10
    record = {"distance_m": 0.002, "seeds": 1, "rows": {
        "shared_memory/double_reading": {"link": "shared_memory", "filter": "double_reading",
                                         "median": {**double, "band_2.5_7.5": 90.0,
                                                    "band_4.5_5.5": 50.0,
                                                    "wall_time_s": 3.0}}}}
    text = study.table(record)
    assert "| shared_memory | double reading | " in text and "| 90.0 % | 50.0 % |" in text


def test_the_double_reading_record_shows_its_cost_and_the_readme_quotes_it():
    import json
    from pathlib import Path

    from gauche_pin.studies import double_reading as study

    root = Path(__file__).resolve().parents[1]
    record = json.loads((root / "docs" / "double_reading" / "double_reading.json").read_text())
    assert record["seeds"] == 2 and record["distance_m"] == pytest.approx(0.05)
    assert set(record["rows"]) == {f"{lk}/{f}" for lk in study.LINKS for f in study.FILTERS}
    readme = (root / "README.md").read_text()
    for link in study.LINKS:
        base = record["rows"][f"{link}/glitch_filter"]["median"]
        double = record["rows"][f"{link}/double_reading"]["median"]
        assert double["cycles_per_s"] < 0.5 * base["cycles_per_s"]  # the cost
        assert abs(double["band_2.5_7.5"] - base["band_2.5_7.5"]) < 2.0  # no benefit
        for m in (base, double):
            assert f"| {m['cycles_per_s']:.1f} | {m['band_2.5_7.5']:.1f} % |" in readme
    assert (root / "docs" / "double_reading" / "double_reading.md").read_text() == \
        study.table(record)
