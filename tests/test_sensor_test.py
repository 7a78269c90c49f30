"""The force sensors' error test (§2.4.1) as a task: it finds the emulator's
glitch and saturation rates, through the Robot interface only."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import InterfaceOnly

from gauche_pin.errors import ConfigurationError
from gauche_pin.hardware import Emulator
from gauche_pin.tasks import load_task
from gauche_pin.tasks.sensor_test import REPORT_SENSOR_TESTS, wrong_counts

ROOT = Path(__file__).resolve().parents[1]


def _band(k: int, n: int, p: float) -> bool:
    """Whether ``k`` events in ``n`` trials lie within 3 binomial sigmas of n·p."""
    return abs(k - n * p) <= 3.0 * math.sqrt(n * p * (1.0 - p)) + 1e-9


def test_the_sensor_test_finds_the_emulators_glitch_rate_at_20_and_30_counts(tmp_path):
    task = load_task(ROOT / "controllers" / "sensor_test.toml").replace(
        readings=(1500, 1500), settle=0.5)
    emu = task.make_robot()
    p = emu.params
    assert p.glitch_rate > 0.0 and p.saturation_rate > 0.0 and tuple(p.glitch_counts) == (21, 30)
    result = task.run(robot=InterfaceOnly(emu), out=tmp_path / "run")  # the interface only
    emu.close()
    stats = json.loads((tmp_path / "run" / "stats.json").read_text())
    assert stats == json.loads(json.dumps(result.stats))
    n = sum(row["readings"] for row in stats["tests"])
    assert n == 3000 and len(stats["tests"]) == 2

    def total(th: str, key: str = "error_percent") -> int:
        return round(sum(row["thresholds"][th][key] * row["readings"] / 100.0
                         for row in stats["tests"]))

    # every glitch (21-30 counts) and every saturation is wrong at 20 counts: one count per
    # reading that has one
    assert _band(total("20"), n, p.glitch_rate + p.saturation_rate)
    # at 30 counts only the saturations are (the report's "tombe à zéro", without them)
    assert _band(total("30"), n, p.saturation_rate)
    assert total("30", "error_percent_without_saturations") == 0
    saturated = sum(sum(row["saturated_per_sensor"]) for row in stats["tests"])
    assert _band(saturated, n, p.saturation_rate) and saturated == total("30")
    # the errors are spread over the six sensors, as the report found
    per_sensor = np.sum([row["thresholds"]["20"]["errors_per_sensor"]
                         for row in stats["tests"]], axis=0)
    assert np.all(per_sensor > 0) and per_sensor.sum() == total("20")
    assert (tmp_path / "run" / "sensor_errors.png").stat().st_size > 10_000
    text = task.summary(result)
    for readings, percent, errors in REPORT_SENSOR_TESTS:  # the report's table beside ours
        assert f"{readings:4d} {percent:6.2f} %  " + " ".join(f"{e:4d}" for e in errors) in text


def test_a_single_reference_reading_is_fragile_and_the_median_is_not():
    rng = np.random.default_rng(3)
    counts = 1000 + np.rint(rng.normal(0.0, 0.3, (400, 6))).astype(np.int64)
    counts[0, 2] += 25  # the first reading of sensor 3 glitched
    counts[10, 4] -= 27
    median = wrong_counts(counts, 20, "median")
    assert median.sum() == 2 and median[0, 2] and median[10, 4]
    first = wrong_counts(counts, 20, "first")
    assert first[:, 2].sum() == 399  # every other reading of sensor 3 looks wrong
    with pytest.raises(ConfigurationError, match="reference"):
        wrong_counts(counts, 20, "mean")


def test_a_sensor_test_file_is_validated_on_load():
    task = load_task("sensor_test")
    assert task.params.readings == (1000, 1000, 1000, 2000)
    assert task.controller_table == {}
    with pytest.raises(ConfigurationError, match="thresholds"):
        task.replace(thresholds=(30, 20))
    with pytest.raises(ConfigurationError, match="readings"):
        task.replace(readings=(1000, 5))
    with pytest.raises(ConfigurationError, match="readings"):
        task.replace(readings=())
    with pytest.raises(ConfigurationError, match="reference"):
        task.replace(reference="mean")
    with pytest.raises(ConfigurationError, match="no controller"):
        task.with_controller("report_law")
    with pytest.raises(ConfigurationError, match="controller"):
        type(task)(task.params, {"type": "hybrid_force"})
    emu = Emulator.from_preset("shared_memory")
    with pytest.raises(ConfigurationError, match="runs no controller"):
        task.make_controller(emu.link_period, emu.order_latency)
    emu.close()
