"""The force sensors' error test (RR-1003 §2.4.1).

"Le principe de ce test est d'effectuer 1000 mesures de force successives
en estimant qu'une mesure était erronée lorsque l'écart entre la mesure et
une mesure de référence était supérieur à 20 unité capteur": the platform
rests at a pose, the robot takes N successive readings, and a sensor's
count is wrong when it differs from the reference by more than a
threshold (20 counts, about 3 N; and 30, about 4.5 N, where the report's
error rate "tombe à zéro").

**The reference.** The report does not say which reading it is. One
reading is fragile: a glitched reference would flag nearly every reading of
its sensor. The reference here is each sensor's median count over the
test's readings (``reference = "median"``): at rest the true force is
constant, and the median ignores up to half the readings being wrong.
``reference = "first"`` takes the test's first reading, the literal
reading of the text, to show that fragility.

**The error rate** is the report's: the wrong counts summed over the six
sensors, over the readings (its test 1: 15 + 6 + 12 + 9 + 7 + 12 = 61
errors in 1000 readings, 6.1 %). The share of readings with at least one
wrong count is given too. ADC saturations (a count at a converter limit,
§2.4.1's last observation) are counted per sensor apart; a saturated count
is also wrong at both thresholds.

**Several tests** run one after the other on the same robot at rest, as
the report's four did (test 4 read 2000 times): each test's draws of noise
and glitches are independent of the others'. Through the
:class:`~gauche_pin.hardware.interface.Robot` interface only: readings and
time, after one :meth:`~gauche_pin.hardware.interface.Robot.reset` to the
test's pose.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .._config import param
from ..errors import ConfigurationError
from ..hardware.interface import Robot
from .base import Progress, Task, TaskParams, TaskResult, wall_clock
from .log import RunLog

__all__ = ["REPORT_SENSOR_TESTS", "SensorTestParams", "SensorTestTask", "wrong_counts"]

REPORT_SENSOR_TESTS: tuple[tuple[int, float, tuple[int, ...]], ...] = (
    (1000, 6.1, (15, 6, 12, 9, 7, 12)),
    (1000, 3.5, (0, 8, 11, 4, 12, 0)),
    (1000, 3.4, (0, 11, 8, 8, 7, 0)),
    (2000, 4.95, (20, 14, 19, 12, 16, 19)),
)
"""The report's table of §2.4.1 at 20 counts: per test, the readings, the
error % and the errors of each of the six sensors."""


@dataclasses.dataclass(frozen=True)
class SensorTestParams(TaskParams):
    """The ``[task]`` keys of the sensor error test.

    Attributes:
        readings: the readings of each test, one entry per test (the
            report's four: 1000, 1000, 1000, 2000).
        thresholds: a count is wrong when it differs from the reference by
            more than each of these [counts] (the report's 20 and 30).
        reference: ``"median"`` (each sensor's median over the test) or
            ``"first"`` (the test's first reading).
        pose: (x, y, z, ψ, θ, φ) of the resting platform [m, rad]; default
            the nominal pose.
        settle: the wait at rest before the first test [s].

    And those of :class:`~gauche_pin.tasks.base.TaskParams`.
    """

    readings: tuple[int, ...] = param((1000, 1000, 1000, 2000), ge=10, le=1_000_000)
    thresholds: tuple[int, ...] = param((20, 30), unit="counts", ge=1, le=4096)
    reference: Literal["median", "first"] = "median"
    pose: tuple[float, float, float, float, float, float] | None = None
    settle: float = param(2.0, unit="s", ge=0.0, le=600.0)

    def check(self) -> None:
        super().check()
        if not 1 <= len(self.readings) <= 100:
            raise ConfigurationError(f"must list 1 to 100 tests, got {len(self.readings)}",
                                     key="readings")
        if not self.thresholds or list(self.thresholds) != sorted(set(self.thresholds)):
            raise ConfigurationError(f"must be distinct and ascending, got "
                                     f"{list(self.thresholds)}", key="thresholds")
        total = sum(self.readings)
        if total > 1_000_000:
            raise ConfigurationError(f"at most 1000000 readings in all, got {total}",
                                     key="readings")


def wrong_counts(counts: np.ndarray, threshold: int, reference: str = "median"
                 ) -> np.ndarray:
    """(N, 6) True where a test's (N, 6) integer ``counts`` are wrong: more
    than ``threshold`` counts off the reference (``"median"`` or
    ``"first"``, see the module docstring).

    Raises:
        ConfigurationError: an unknown reference.
    """
    if reference == "median":
        ref = np.median(counts, axis=0)
    elif reference == "first":
        ref = counts[0].astype(float)
    else:
        raise ConfigurationError(f"unknown reference {reference!r}", key="reference")
    return np.asarray(np.abs(counts - ref[None, :]) > threshold)


class SensorTestTask(Task):
    """The sensor error test of §2.4.1 (see the module docstring)."""

    kind = "sensor_test"
    Params = SensorTestParams
    controller_type = None

    def execute(self, robot: Robot, *, out: str | Path | None, progress: Progress | None,
                viewer: Any) -> TaskResult:
        p = self.params
        start, t0 = wall_clock(), robot.time
        if p.pose is None:
            robot.reset()
        else:
            from ..poses import pose_from_coordinates

            robot.reset(pose_from_coordinates(p.pose))
        robot.advance(p.settle)
        rows: list[list[float]] = []
        total = sum(p.readings)
        for test, n in enumerate(p.readings, start=1):
            for _ in range(n):
                r = robot.step()
                sat = int(sum(1 << i for i in range(6) if r.force_saturated[i]))
                rows.append([r.t, float(test), *r.leg_force_counts.tolist(), float(sat)])
                if progress is not None and len(rows) % 200 == 0:
                    progress(len(rows) / total, f"test {test}: {len(rows)}/{total} readings")
        names = ["t", "test", *(f"mes{i}" for i in range(1, 7)), "saturated"]
        log = RunLog.from_rows(names, rows)
        wall, duration = wall_clock() - start, robot.time - t0
        log.metadata.update({"task": self.kind, "name": self.name, "robot": robot.describe(),
                             "link_period": robot.link_period, "duration": duration,
                             "wall_time": wall, "stop": "done", "source": self.source})
        stats = self.statistics(log)
        files = self.write(log, stats, out) if out is not None else ()
        return TaskResult(log, stats, files, "done", duration, wall)

    def statistics(self, log: RunLog) -> dict[str, Any]:
        """Per test, at each threshold: the error % (the report's: wrong
        counts over readings), the share of readings with an error, the
        errors per sensor; and the saturations per sensor."""
        p = self.params
        counts = log.stack(*(f"mes{i}" for i in range(1, 7))).astype(np.int64)
        tests = log["test"].astype(int)
        sat = log["saturated"].astype(int)
        out = []
        for k in range(1, len(p.readings) + 1):
            c = counts[tests == k]
            n = len(c)
            saturated = (sat[tests == k][:, None] >> np.arange(6)[None, :]) & 1 == 1
            row: dict[str, Any] = {"test": k, "readings": n, "reference": p.reference,
                                   "thresholds": {}}
            for th in p.thresholds:
                wrong = wrong_counts(c, th, p.reference)
                row["thresholds"][str(th)] = {
                    "error_percent": 100.0 * float(wrong.sum()) / n,
                    "readings_with_an_error_percent": 100.0 * float(wrong.any(axis=1).mean()),
                    "errors_per_sensor": wrong.sum(axis=0).tolist(),
                    "error_percent_without_saturations":
                        100.0 * float((wrong & ~saturated).sum()) / n}
            row["saturated_per_sensor"] = saturated.sum(axis=0).tolist()
            out.append(row)
        return {"tests": out, "thresholds": list(p.thresholds), "reference": p.reference,
                "report": [{"readings": n, "error_percent": e, "errors_per_sensor": list(s)}
                           for n, e, s in REPORT_SENSOR_TESTS]}

    def figures(self, log: RunLog, folder: Path) -> list[Path]:
        """``sensor_errors.png``: the errors per sensor of each test at the
        lowest threshold, beside the report's."""
        from .post.plots import plot_sensor_errors

        return [plot_sensor_errors(self.statistics(log), folder / "sensor_errors.png")]

    def details(self, result: TaskResult) -> list[str]:
        """The report's table of §2.4.1 and ours, at each threshold."""
        s = result.stats
        lines = [f"  reference: each sensor's {s['reference']} count over its test; a count "
                 "is wrong beyond the threshold"]
        for th in s["thresholds"]:
            lines.append(f"  threshold {th} counts: test, readings, error %, errors of "
                         "sensors 1-6")
            for row in s["tests"]:
                t = row["thresholds"][str(th)]
                lines.append(f"    ours {row['test']}: {row['readings']:6d} "
                             f"{t['error_percent']:6.2f} %  "
                             + " ".join(f"{e:4d}" for e in t["errors_per_sensor"])
                             + f"   ({t['error_percent_without_saturations']:.2f} % "
                             "without the saturated counts)")
            if th == 20:
                for k, ref in enumerate(s["report"], start=1):
                    lines.append(f"    report {k}: {ref['readings']:4d} "
                                 f"{ref['error_percent']:6.2f} %  "
                                 + " ".join(f"{e:4d}" for e in ref["errors_per_sensor"]))
            elif th == 30:
                lines.append("    report: 'le % d'erreur tombe à zéro' (§2.4.1; it saw the "
                             "saturations apart, 'lors de certaines mesures')")
        lines.append("  ADC saturations per sensor: " + "; ".join(
            f"test {row['test']}: " + " ".join(str(v) for v in row["saturated_per_sensor"])
            for row in s["tests"]))
        return lines
