"""Forward kinematics on the report's Table 3.1 (RR-1003 §3.2.3), every method.

Runs the seven methods of §3.2.3 with the report's constant Jacobians and its
0.01 cm threshold, on the six test cases of Table 3.1 (the joint table as
printed), and writes ``table_3_1.json`` with, per method and test, whether it
converged, the iterations and the pose error, into a new folder each time,
``runs/forward_kinematics/NNN`` (``runs/forward_kinematics/latest`` links to
the newest), unless ``--out`` names another (new or empty, or ``--overwrite``).

Usage: python examples/forward_kinematics.py [--out DIR] [--overwrite]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pinocchio as pin

import gauche_pin as gp
from gauche_pin.errors import OutputPathError
from gauche_pin.kinematics import METHODS
from gauche_pin.report_tables import TABLE_3_1, report_coordinates
from gauche_pin.tasks.base import run_folder


def run(out: Path) -> dict:
    geometry = gp.main_gauche(as_printed=True)
    results: dict = {"geometry": geometry.name, "threshold_m": 1e-4, "methods": {}}
    for name, number in METHODS.items():
        rows = []
        for k, (true, estimate) in enumerate(TABLE_3_1):
            pose = gp.report_pose(*true)
            rho = gp.inverse_kinematics(geometry, pose)
            guess = report_coordinates(estimate)
            try:
                res = gp.forward_kinematics(geometry, rho, guess, name, jacobian="constant",
                                            tol=1e-4)
            except gp.ForwardKinematicsError as err:
                rows.append({"test": k, "converged": False, "reason": err.reason})
                continue
            dp = float(np.linalg.norm(res.pose.translation - pose.translation))
            dr = float(np.linalg.norm(pin.log3(res.pose.rotation.T @ pose.rotation)))
            rows.append({"test": k, "converged": True, "iterations": res.iterations,
                         "position_error_m": dp, "rotation_error_rad": dr})
        results["methods"][f"{number} {name}"] = rows
    (out / "table_3_1.json").write_text(json.dumps(results, indent=2), encoding="utf-8")
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="output folder, new or empty (default: a new "
                        "numbered folder runs/forward_kinematics/NNN)")
    parser.add_argument("--overwrite", action="store_true",
                        help="write into a non-empty --out folder")
    args = parser.parse_args()
    try:  # checked before the run
        out = run_folder(args.out, "forward_kinematics", overwrite=args.overwrite)
    except OutputPathError as exc:
        parser.error(str(exc))  # one line, exit status 2
    results = run(out)
    print(f"Table 3.1, constant Jacobians, threshold 0.01 cm ({results['geometry']})")
    for method, rows in results["methods"].items():
        cells = [f"{r['iterations']:3d}" if r["converged"] else "  -" for r in rows]
        print(f"  {method:24s} iterations per test: {' '.join(cells)}")
    print(f"wrote {out / 'table_3_1.json'}")


if __name__ == "__main__":
    main()
