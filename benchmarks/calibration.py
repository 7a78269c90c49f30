"""The force calibration's solve (RR-1003 §2.4.2), timed.

Builds the records of the two procedures from exact statics (the leg forces
that balance known weights, turned into counts with spread gains and
offsets, rounded to whole counts as the ADC does) and prints the median
wall time [ms] of :func:`gauche_pin.calibration.solve` on them, against
this project's target on this machine (≤ 50 ms), beside a plain
``scipy.optimize.least_squares`` call with finite-difference Jacobians on
the same records (the baseline: what the analytic Jacobian saves). The
report does not time its calibration. The procedures' robot time and wall
time are printed by ``benchmarks/tasks.py``.

Usage: python benchmarks/calibration.py
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import median_ms_once, verdict

import gauche_pin as gp
from gauche_pin import calibration as cal
from gauche_pin.statics import leg_forces_from_wrench
from gauche_pin.tasks.calibration import circle_poses

TARGET_MS = 50.0


def records(geometry: gp.Geometry, procedure: str) -> list[cal.Observation]:
    rng = np.random.default_rng(1)
    a = geometry.legs.force_count * (1 + rng.uniform(-0.03, 0.03, 6))
    b = rng.uniform(-4.0, 4.0, 6)
    loads = (0.0, 2.0) if procedure == "two_loads" else (2.0,)
    out = []
    for load in loads:
        for T in circle_poses(geometry, 0.02, 5):
            w = cal.equipment_wrench(T, 3.48, (0.0017, -0.0013, -0.0179))
            w = w + cal.equipment_wrench(T, load, (0.03, -0.01, 0.02))
            counts = np.rint((leg_forces_from_wrench(geometry, T, w) - b) / a)
            out.append(cal.Observation(T, counts, load))
    return out


def main() -> None:
    from scipy.optimize import least_squares

    g = gp.main_gauche()
    print(f"gauche_pin {gp.__version__}: the calibration solve (§2.4.2), median of 7 calls")
    print(f"{'procedure':10s} {'records':>7s} {'rank':>4s} {'solve':>9s} {'baseline':>9s}  "
          f"target {TARGET_MS:g} ms")
    for procedure in ("report", "two_loads"):
        obs = records(g, procedure)
        design = circle_poses(g, 0.02, 5) * (2 if procedure == "two_loads" else 1)
        est = cal.solve(g, obs, g_z=-0.0179, p_z=0.02, design=design)
        ms = median_ms_once(lambda obs=obs, design=design: cal.solve(
            g, obs, g_z=-0.0179, p_z=0.02, design=design))
        problem = cal._Problem(g, obs, -0.0179, 0.02, 0.1)
        x0 = np.concatenate([np.full(6, g.legs.force_count), np.zeros(6), [3.0],
                             np.zeros(len(problem.names) - 13)])
        base = median_ms_once(lambda problem=problem, x0=x0: least_squares(
            problem.residuals, x0, method="lm"))
        print(f"{procedure:10s} {len(obs):7d} {est.rank:4d} {ms:7.1f} ms {base:7.1f} ms  "
              f"{verdict(ms, TARGET_MS)}")
        assert math.isfinite(ms)


if __name__ == "__main__":
    main()
