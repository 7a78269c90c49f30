"""What the double reading of §2.4.1 costs and buys, on the wooden block.

The report concludes that every force measurement must be read twice and
checked, "ce qui est très pénalisant". This study runs the wooden block's
contour (``controllers/contour_wood.toml``: its controller's glitch filter
on, the baseline) on both links, with and without the double reading
(:class:`~gauche_pin.hardware.double_reading.DoubleReading`), the same seeds
for each, and measures:

* the cycle rate: control cycles per second of robot time (the double
  reading takes a link period more per cycle, or two when it retries);
* the share of the contour in 2.5-7.5 N and in 4.5-5.5 N;
* the force's RMS error in contact: the true normal force (the emulator's,
  logged only) against the set-point, and the measured force against the
  true contact force (what the filters are for);
* the readings the controller held (saturated or rejected) and those the
  double reading flagged.

Command line (``--out`` a new or empty folder)::

    python -m gauche_pin.studies.double_reading --distance 0.05 --seeds 2 --out DIR

It writes ``double_reading.json`` and ``double_reading.md``, and each
episode's run under ``DIR/<link>_<filter>/seed_<s>/``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from .._outputs import output_folder
from ..errors import GauchePinError, OutputPathError
from ..tasks import load_task
from ..tasks.base import Task
from ..tasks.batch import run_episodes, spread
from ..tasks.log import MODE_CODES, RunLog

__all__ = ["FILTERS", "LINKS", "episode_metrics", "study", "table"]

LINKS = ("shared_memory", "serial_link")
FILTERS = ("glitch_filter", "double_reading")
"""The baseline (the controller's glitch filter alone) and the double reading on top."""


def _task(link: str, filt: str, distance: float) -> Task:
    task = load_task("contour_wood").replace(preset=link, close_contour=False,
                                             stop_distance=distance)
    return task.replace(double_reading=filt == "double_reading")


def episode_metrics(log: RunLog) -> dict[str, Any]:
    """The study's measures of one run's log (see the module docstring)."""
    md = log.metadata
    duration = float(md["duration"])
    contact = log["mode"] == MODE_CODES["contact"]
    setpoint = float(md["force_setpoint"])
    true_n = log["true_normal"][contact]
    true_f = np.hypot(true_n, log["true_friction"][contact])
    measured = log["force"][contact]
    known = np.isfinite(true_n)

    def rms(x: np.ndarray) -> float | None:
        return float(np.sqrt(np.mean(x * x))) if len(x) else None

    robot = md.get("robot", {})
    double = robot.get("double_reading") if isinstance(robot, dict) else None
    return {
        "cycles_per_s": len(log) / duration if duration > 0 else math.nan,
        "contact_cycles": int(contact.sum()),
        "rms_true_normal_vs_setpoint_N": rms(true_n[known] - setpoint),
        "rms_measured_vs_true_N": rms(measured[known] - true_f[known]),
        "held_readings": int(sum(md.get("saturated_readings", [0]))
                             + sum(md.get("rejected_readings", [0]))),
        "double_reading_flagged": None if double is None else int(sum(double["rejected"])),
        "samples_per_reading": None if double is None
        else double["samples"] / max(double["readings"], 1)}


def study(out: str | Path, *, distance: float = 0.05, seeds: int = 2,
          jobs: int | None = None) -> dict[str, Any]:
    """Every link and filter on ``seeds`` seeds, ``distance`` [m] of contour
    each; the record is written into ``out`` (new or empty, checked first)."""
    folder = output_folder(out)
    keys = [(link, filt) for link in LINKS for filt in FILTERS]
    work = [(_task(link, filt, distance), s, str(folder / f"{link}_{filt}" / f"seed_{s}"))
            for link, filt in keys for s in range(seeds)]
    jobs = min(os.cpu_count() or 1, len(work)) if jobs is None else jobs
    t0 = time.perf_counter()
    episodes = run_episodes(work, jobs)
    wall = time.perf_counter() - t0
    rows: dict[str, Any] = {}
    for k, (link, filt) in enumerate(keys):
        eps = episodes[k * seeds:(k + 1) * seeds]
        per = []
        for ep in eps:
            if ep.folder is None:  # every episode of the study is given its folder
                raise OutputPathError(str(folder), f"holds no run of {link}/{filt} seed "
                                      f"{ep.seed}: the episode wrote no folder")
            m = episode_metrics(RunLog.load(ep.folder))
            bands = {f"band_{b['low_N']:g}_{b['high_N']:g}": b["percent"]
                     for b in ep.stats["bands"]}
            per.append({"seed": ep.seed, "stop": ep.stop, "wall_time_s": ep.wall_time,
                        "robot_time_s": ep.sim_time, **bands, **m})
        names = [n for n in per[0] if n not in ("seed", "stop")]
        rows[f"{link}/{filt}"] = {
            "link": link, "filter": filt, "episodes": per,
            "median": {n: spread([p[n] for p in per])["median"] for n in names}}
    record = {"distance_m": distance, "seeds": seeds, "jobs": jobs, "wall_time_s": wall,
              "rows": rows}
    (folder / "double_reading.json").write_text(json.dumps(record, indent=2) + "\n",
                                                encoding="utf-8")
    (folder / "double_reading.md").write_text(table(record), encoding="utf-8")
    return record


def table(record: dict[str, Any]) -> str:
    """The study in Markdown: per link and filter, the medians over the seeds."""
    def f(x: Any, spec: str) -> str:
        return "n/a" if x is None else format(x, spec)

    lines = [f"Medians over {record['seeds']} seeds, {1e3 * record['distance_m']:g} mm of the "
             "wooden block's contour each.", "",
             "| link | readings | cycles/s | in 2.5-7.5 N | in 4.5-5.5 N | RMS true N − F_d | "
             "RMS measured − true | held | flagged | samples/reading | wall |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in record["rows"].values():
        m = row["median"]
        lines.append(
            f"| {row['link']} | {row['filter'].replace('_', ' ')} | "
            f"{f(m['cycles_per_s'], '.1f')} | {f(m.get('band_2.5_7.5'), '.1f')} % | "
            f"{f(m.get('band_4.5_5.5'), '.1f')} % | "
            f"{f(m['rms_true_normal_vs_setpoint_N'], '.2f')} N | "
            f"{f(m['rms_measured_vs_true_N'], '.2f')} N | {f(m['held_readings'], '.0f')} | "
            f"{f(m['double_reading_flagged'], '.0f')} | {f(m['samples_per_reading'], '.2f')} | "
            f"{f(m['wall_time_s'], '.0f')} s |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gauche_pin.studies.double_reading",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--distance", type=float, default=0.05,
                        help="contour followed per episode [m]")
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--jobs", type=int)
    parser.add_argument("--out", required=True, help="a new or empty folder")
    args = parser.parse_args(argv)
    try:
        study(args.out, distance=args.distance, seeds=args.seeds, jobs=args.jobs)
    except GauchePinError as exc:
        print(json.dumps({"error": type(exc).__name__, "message": str(exc)},
                         ensure_ascii=False), file=sys.stderr)
        return 2
    print(f"wrote {args.out}/double_reading.md", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
