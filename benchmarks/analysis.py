"""Atlas timings (RR-1003 Figs 2.3-2.12, 4.1-4.7, 5.4-5.9).

Prints the median wall time [ms] of one atlas of every quantity of
``gauche_pin.analysis.QUANTITIES`` over x, y = ±8 cm, at 20×20 and 200×200
points, against this project's targets on this machine:

* a 20×20 atlas of any quantity ≤ 20 ms;
* a 200×200 atlas of any quantity ≤ 1 s;

then, for scale, the same 20×20 grid evaluated pose by pose with the
single-pose functions, and the time to redraw all the report's figures.

Usage: python benchmarks/analysis.py [--quick]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import median_ms_once, verdict

import gauche_pin as gp
from gauche_pin import analysis as an

XY8 = ((-0.08, 0.08), (-0.08, 0.08))
TARGETS_MS = {20: 20.0, 200: 1000.0}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="a smoke run: one repeat, 20×20 only, no figures")
    args = parser.parse_args()
    repeat = 1 if args.quick else 7
    sizes = (20,) if args.quick else (20, 200)
    g = gp.main_gauche()
    print(f"{'quantity':>15} | " + " | ".join(f"{f'{n}x{n} [ms]':>12}" for n in sizes))
    worst = dict.fromkeys(sizes, 0.0)
    for name in an.QUANTITIES:
        row = []
        for n in sizes:
            t = median_ms_once(lambda n=n, name=name: an.atlas(g, name, "x,y", XY8, n=n),
                               repeat=repeat)
            worst[n] = max(worst[n], t)
            row.append(t)
        print(f"{name:>15} | " + " | ".join(f"{t:12.2f}" for t in row))
    for n in sizes:
        target = TARGETS_MS[n]
        print(f"slowest {n}x{n} atlas: {worst[n]:.2f} ms (target ≤ {target:g} ms) "
              f"{verdict(worst[n], target)}")
    # Pose by pose, for scale: what the vectorised atlas saves.
    grid = np.linspace(-0.08, 0.08, 20)
    z0 = float(g.nominal_pose.translation[2])
    poses = [gp.pose_from_coordinates([x, y, z0, 0, 0, 0]) for x in grid for y in grid]
    t_loop = median_ms_once(lambda: [an.max_load(g, p) for p in poses], repeat=repeat)
    t_vec = median_ms_once(lambda: an.atlas(g, "F_x", "x,y", XY8, n=20), repeat=repeat)
    print(f"F_x over 20x20 pose by pose: {t_loop:.1f} ms; as an atlas {t_vec:.2f} ms "
          f"({t_loop / t_vec:.0f}x)")
    # One singularity classification (Merlet's line-geometry classes, ch. 5)
    # at the report's singular pose, against the pose's 6x6 Jacobian alone.
    from gauche_pin.analysis import singularity as sg
    singular = gp.report_pose(0.0, 0.0, 50.99, 90.0, 0.0, 0.0)
    t_class = median_ms_once(lambda: sg.classify(g, singular), repeat=max(repeat, 5))
    t_jac = median_ms_once(lambda: gp.inverse_jacobian(g, singular), repeat=max(repeat, 5))
    print(f"singularity classification at the report's singular pose: {t_class:.2f} ms "
          f"({t_class / t_jac:.0f}x one inverse Jacobian)")
    if args.quick:
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        for f in an.REPORT_FIGURES:
            an.plot_atlas(f.compute(g), Path(tmp) / f.filename, kind=f.kind)
        print(f"all {len(an.REPORT_FIGURES)} report figures computed and drawn: "
              f"{time.perf_counter() - t0:.1f} s")
    return 0 if all(worst[n] <= TARGETS_MS[n] for n in sizes) else 1


if __name__ == "__main__":
    sys.exit(main())
