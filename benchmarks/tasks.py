"""Task timings: wall time against simulated time for every task file.

Runs each ``controllers/*.toml`` task to its stop criterion, headless and
without writing outputs, and prints its simulated time, wall time and
real-time factor (a full contour of the report at 0.04 cm/s is several
hundred simulated seconds; the sensor test's 5000 readings, 80 s at the
bus's 16 ms; the calibration's two circles). ``--quick``: 5 mm of each
contour, 200 readings, a 3-pose calibration. Also
prints the cost of the post-processing of the longest run (statistics,
polygon, friction, figures).

Usage: python benchmarks/tasks.py [--quick]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import gauche_pin as gp
from gauche_pin._config import load_toml
from gauche_pin.tasks import edge_friction, fit_polygon, load_task
from gauche_pin.tasks.post.plots import plot_all_contour
from gauche_pin.tasks.post.stats import contact_mask, contour_stats

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="5 mm per task (smoke test)")
    args = parser.parse_args()
    print(f"gauche_pin {gp.__version__}: task runs, wall time against simulated time")
    print(f"{'task':18s} {'preset':14s} {'stop':>9s} {'simulated':>10s} {'wall':>8s} "
          f"{'× real time':>12s}  stop reason")
    longest = None
    for path in sorted((ROOT / "controllers").glob("*.toml")):
        if "task" not in load_toml(path):
            continue
        task = load_task(path)
        quick = {"contour": {"stop_distance": 0.005}, "crank": {"stop_distance": 0.005},
                 "sensor_test": {"readings": (200,)},
                 "calibration": {"poses": 3, "readings": 5, "settle": 0.5}}[task.kind]
        if args.quick:
            task = task.replace(**quick)
        result = task.run()
        p = task.params
        if task.kind == "sensor_test":
            stop = f"{sum(p.readings):6d} rd"
        elif task.kind == "calibration":
            stop = f"{p.poses:3d} poses"
        else:
            stop = f"{1e3 * p.stop_distance:7.0f} mm"
        print(f"{path.stem:18s} {task.params.preset:14s} {stop} {result.sim_time:8.0f} s "
              f"{result.wall_time:6.1f} s {result.real_time_factor:12.1f}  {result.stop}")
        if task.kind == "contour" and (longest is None or len(result.log) > len(longest)):
            longest = result.log
        sys.stdout.flush()
    if longest is not None:
        t0 = time.perf_counter()
        contour_stats(longest)
        t1 = time.perf_counter()
        points = longest.stack("u", "v")[contact_mask(longest)]
        polygon = fit_polygon(points, closed=not args.quick, tolerance=5e-4)
        edge_friction(polygon, longest)
        t2 = time.perf_counter()
        with tempfile.TemporaryDirectory() as folder:
            plot_all_contour(longest, folder)
        t3 = time.perf_counter()
        print(f"post-processing of {len(longest)} rows: statistics {1e3 * (t1 - t0):.0f} ms, "
              f"polygon and friction {1e3 * (t2 - t1):.0f} ms, figures {t3 - t2:.1f} s")


if __name__ == "__main__":
    main()
