"""Kinematics and statics timings beside the report's SUN 3/60 (RR-1003 chapter 3).

Prints the median time per call [µs] of every IK, FK, Jacobian and statics
method, on the report's own test cases (Table 3.1 and §3.4.2, on the table
as printed) next to the SUN 3/60 milliseconds, then the targets of this
project on this machine:

* IK ≤ 10 µs, inverse Jacobian ≤ 15 µs;
* FK warm-started one control tick away ≤ 40 µs;
* batch IK of 1e5 poses ≤ 50 ms.

Usage: python benchmarks/kinematics.py [--quick]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import median_ms_once, median_us, verdict

import gauche_pin as gp
from gauche_pin.hardware.params import PRESETS
from gauche_pin.kinematics import METHODS
from gauche_pin.report_tables import (
    SECTION_3_4_2_CASES,
    SUN_FK_MS,
    SUN_FORCES_MS,
    SUN_IK_MS,
    SUN_JACOBIAN_MS,
    SUN_LEG_FORCES_MS,
    TABLE_3_1,
)
from gauche_pin.report_tables import report_coordinates as _coords
from gauche_pin.statics import leg_forces_iterative


def _row(name: str, us: float, sun_ms: float | None) -> str:
    sun = f"{sun_ms:9.2f}" if sun_ms is not None else "        -"
    ratio = f"{sun_ms * 1e3 / us:8.0f}x" if sun_ms is not None else ""
    return f"  {name:38s} {us:9.2f} µs   SUN 3/60 {sun} ms  {ratio}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="few repetitions (smoke run)")
    args = parser.parse_args(argv)
    n, rep = (5, 3) if args.quick else (300, 15)
    printed = gp.main_gauche(as_printed=True)
    g = gp.main_gauche()
    results: dict[str, float] = {}

    print("gauche_pin kinematics benchmark (median per call; report on the table as printed)")
    print("\n§3.1 inverse kinematics")
    pose = gp.report_pose(3, 3, 40, 10, -5, 8)
    coords = gp.pose_to_coordinates(pose)
    cases = {
        "(X, M) -> rho": lambda: gp.inverse_kinematics(printed, pose),
        "(X, Xe) -> rho": lambda: gp.inverse_kinematics(printed, gp.pose_from_coordinates(coords)),
        "(X, Xe) -> rho + unit vectors": lambda: gp.leg_state(printed,
                                                              gp.pose_from_coordinates(coords)),
        "(X, M) -> rho + unit vectors": lambda: gp.leg_unit_vectors(printed, pose),
        "(X, Xe) -> rho + leg Euler angles": lambda: gp.leg_euler_angles(
            printed, gp.pose_from_coordinates(coords)),
        "(X, M) -> rho + leg Euler angles": lambda: gp.leg_euler_angles(printed, pose),
    }
    for name, fn in cases.items():
        us = median_us(fn, number=n, repeat=rep)
        results[name] = us
        print(_row(name, us, SUN_IK_MS[name]))

    print("\n§3.3 Jacobians")
    jcases = {
        "inverse Jacobian (kinematic)": lambda: gp.inverse_jacobian(printed, pose),
        "inverse Jacobian (Euler)": lambda: gp.inverse_jacobian_euler(printed, coords),
        "Jacobian and inverse (Euler)": lambda: gp.jacobian_euler(printed, coords),
        "Jacobian and inverse (kinematic)": lambda: gp.jacobian(printed, pose),
    }
    for name, fn in jcases.items():
        us = median_us(fn, number=n, repeat=rep)
        results[name] = us
        print(_row(name, us, SUN_JACOBIAN_MS[name]))

    print("\n§3.4.1 Cartesian forces from leg forces")
    f = np.arange(1.0, 7.0)
    fcases = {
        "forces and moments": lambda: gp.wrench_from_leg_forces(printed, pose, f),
        "forces": lambda: gp.force_from_leg_forces(printed, pose, f),
        "forces in the plane": lambda: gp.planar_force_from_leg_forces(printed, pose, f),
    }
    for name, fn in fcases.items():
        print(_row(name, median_us(fn, number=n, repeat=rep), SUN_FORCES_MS[name]))

    print("\n§3.2.4 forward kinematics, Table 3.1, constant Jacobian, threshold 0.01 cm")
    print("  µs per solve (iterations) | SUN 3/60 ms; '-' = no convergence")
    for name, number in METHODS.items():
        cells = []
        for k, (true, est) in enumerate(TABLE_3_1):
            rho = gp.inverse_kinematics(printed, gp.report_pose(*true))
            guess = _coords(est)
            kwargs = {"jacobian": "constant", "tol": 1e-4}

            def solve(rho: np.ndarray = rho, guess: np.ndarray = guess,
                      kwargs: dict = kwargs, name: str = name) -> gp.FKResult:
                return gp.forward_kinematics(printed, rho, guess, name, **kwargs)

            try:
                res = solve()
            except gp.ForwardKinematicsError:
                cells.append(f"{'-':>13s}|{_sun(SUN_FK_MS[number][k])}")
                continue
            us = median_us(solve, number=max(1, n // 10), repeat=rep)
            cells.append(f"{us:7.0f}({res.iterations:3d})|{_sun(SUN_FK_MS[number][k])}")
        print(f"  {number} {name:20s} " + " ".join(cells))

    print("\n  full (Newton) Jacobian, threshold 1e-11 m, from the Table 3.1 estimates")
    for name in ("kinematic_matrix", "kinematic", "euler", "least_squares"):
        cells = []
        for true, est in TABLE_3_1:
            rho = gp.inverse_kinematics(printed, gp.report_pose(*true))
            guess = _coords(est)

            def solve(rho: np.ndarray = rho, guess: np.ndarray = guess,
                      name: str = name) -> gp.FKResult:
                return gp.forward_kinematics(printed, rho, guess, name)

            res = solve()
            us = median_us(solve, number=max(1, n // 10), repeat=rep)
            cells.append(f"{us:7.0f}({res.iterations:2d})")
        print(f"    {name:20s} " + " ".join(cells))

    print("\n§3.4.2 leg forces from a wrench (µs | SUN 3/60 ms), methods 1-3")
    for (true, est, position), sun in zip(SECTION_3_4_2_CASES, SUN_LEG_FORCES_MS, strict=True):
        p = gp.report_pose(*position)
        W = gp.wrench_from_leg_forces(printed, p, true)
        t1 = median_us(lambda p=p, W=W: gp.leg_forces_from_wrench(printed, p, W, "solve"),
                       number=n, repeat=rep)
        t2 = median_us(lambda p=p, W=W: gp.leg_forces_from_wrench(printed, p, W, "invert"),
                       number=n, repeat=rep)
        t3 = median_us(lambda p=p, W=W, est=est: leg_forces_iterative(
            printed, p, W, initial=est, tol=0.1), number=n, repeat=rep)
        print(f"  {position!s:24s} solve {t1:6.1f} | {sun[0]:5.1f}   invert {t2:6.1f} | "
              f"{sun[1]:5.1f}   iterative {t3:6.1f} | {sun[2]:5.1f}")

    print("\nTargets on this machine (main gauche, reconciled geometry)")
    nominal = g.nominal_pose
    ik_us = median_us(lambda: gp.inverse_kinematics(g, nominal), number=n * 3, repeat=rep)
    jinv_us = median_us(lambda: gp.inverse_jacobian(g, nominal), number=n * 3, repeat=rep)
    rng = np.random.default_rng(0)
    fk_typical, fk_worst, it_typical, it_worst = _warm_fk(g, rng, n, rep)
    N = 100_000
    cb = np.column_stack([rng.uniform(-0.08, 0.08, (N, 2)), 0.5099 + rng.uniform(-0.03, 0.03, N)])
    angles = np.radians(rng.uniform(-15, 15, (N, 3)))
    Rs = gp.euler_to_rotation(angles[:, 0], angles[:, 1], angles[:, 2])
    batch_ms = median_ms_once(lambda: gp.inverse_kinematics_batch(g, cb, Rs),
                              repeat=3 if args.quick else 7)
    batch_nocheck_ms = median_ms_once(lambda: gp.inverse_kinematics_batch(g, cb, Rs, check=False),
                                      repeat=3 if args.quick else 7)
    for label, value, target, unit in (
        ("IK", ik_us, 10.0, "µs"),
        ("inverse Jacobian", jinv_us, 15.0, "µs"),
        (f"FK one 16 ms tick away, translating ({it_typical})", fk_typical, 40.0, "µs"),
        (f"FK one 16 ms tick away, worst case ({it_worst})", fk_worst, 40.0, "µs"),
        ("batch IK, 1e5 poses (rotations checked)", batch_ms, 50.0, "ms"),
        ("batch IK, 1e5 poses (check=False)", batch_nocheck_ms, 50.0, "ms"),
    ):
        print(f"  {label:52s} {value:9.2f} {unit}  target ≤ {target:g} {unit}  "
              f"{verdict(value, target)}")
    print("  (FK rows: iterations in brackets; 'translating' moves C with the fastest leg at")
    print("   2 cm/s, 'worst case' drives every leg at ±2 cm/s, mostly a rotation)")
    return 0


def _warm_fk(g: gp.Geometry, rng: np.random.Generator, n: int, rep: int
             ) -> tuple[float, float, str, str]:
    """Median FK time [µs] warm-started from the pose one shared-memory tick
    (16 ms) earlier, for translations and for the worst-case leg motion."""
    out = []
    z0 = float(g.nominal_pose.translation[2])
    vmax = g.legs.max_speed  # [m/s]
    tick = PRESETS["shared_memory"].link_period  # [s]
    for worst in (False, True):
        times, iterations = [], []
        for _ in range(20):
            c = np.concatenate([rng.uniform(-0.08, 0.08, 2), [z0 + rng.uniform(-0.03, 0.03)],
                                np.radians(rng.uniform(-15, 15, 3))])
            true_pose = gp.pose_from_coordinates(c)
            rho = gp.inverse_kinematics(g, true_pose)
            Jinv = gp.inverse_jacobian(g, true_pose)
            if worst:
                twist = gp.jacobian(g, true_pose) @ (vmax * rng.choice([-1.0, 1.0], 6))
            else:
                v = rng.normal(size=3)
                twist = np.concatenate([vmax * v / np.abs(Jinv[:, :3] @ v).max(), np.zeros(3)])
            guess = pin.SE3(pin.exp3(-tick * twist[3:]) @ true_pose.rotation,
                            true_pose.translation - tick * twist[:3])
            iterations.append(gp.forward_kinematics(g, rho, guess).iterations)
            times.append(median_us(lambda rho=rho, guess=guess: gp.forward_kinematics(
                g, rho, guess), number=max(1, n // 3), repeat=rep))
        counts = np.bincount(iterations)
        label = ", ".join(f"{k} it: {c}" for k, c in enumerate(counts) if c)
        out.append((float(np.median(times)), label))
    return out[0][0], out[1][0], out[0][1], out[1][1]


def _sun(ms: float | None) -> str:
    return f"{ms:7.2f}" if ms is not None else "      -"


if __name__ == "__main__":
    sys.exit(main())
