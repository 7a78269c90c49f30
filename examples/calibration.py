"""The force sensors' calibration (RR-1003 §2.4.2): the report's procedure
against the two-load one, and what a glitch-robust record buys.

Runs ``controllers/calibration.toml`` three times on the same emulated
robot (shared_memory, seed 0): the report's procedure (the mass on, one
circle), the two-load procedure (the circle without the mass, then with
it), and the two-load procedure behind the double reading of §2.4.1. Then
re-solves the two-load run's samples with each choice of record (mean,
median, trimmed mean) and loss (least squares, soft L1). Prints every
estimate against the emulator's truth, with the rank of each problem, and
writes each run into a new folder ``runs/calibration/NNN/<run>``
(``--out`` names another, new or empty).

Usage: python examples/calibration.py [--out DIR] [--overwrite]   (~3 min on 2 cores)
"""

from __future__ import annotations

import argparse

import numpy as np

import gauche_pin as gp
from gauche_pin.calibration import solve
from gauche_pin.control.cycle import nominal_moving_mass
from gauche_pin.errors import OutputPathError
from gauche_pin.tasks import load_task
from gauche_pin.tasks.base import run_folder
from gauche_pin.tasks.calibration import circle_poses, records_from_log


def errors(estimate, truth) -> str:
    """One line: each estimate's largest error against the truth."""
    a = np.max(np.abs(estimate.calibration.gains / truth["gains"] - 1.0)) * 100
    b = np.max(np.abs((estimate.calibration.offsets - truth["offsets"]) / truth["gains"]))
    m = (estimate.moving_mass / truth["moving_mass"] - 1.0) * 100
    g = np.max(np.abs(estimate.com[:2] - np.asarray(truth["com"])[:2])) * 1e3
    if estimate.payload_com is None:
        p = "   n/a"
    else:
        off = estimate.payload_com[:2] - np.asarray(truth["payload_com"])[:2]
        p = f"{np.max(np.abs(off)) * 1e3:6.2f}"
    return (f"rank {estimate.rank:2d}/{len(estimate.values)}  gains {a:6.2f} %  offsets "
            f"{b:6.2f} counts  M {m:+6.2f} %  G {g:5.2f} mm  P {p} mm  "
            f"residual {estimate.report_residual:.2g}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="output folder, new or empty (default: a new "
                        "numbered folder runs/calibration/NNN)")
    parser.add_argument("--overwrite", action="store_true",
                        help="write into a non-empty --out folder")
    args = parser.parse_args()
    try:  # checked before the runs
        out = run_folder(args.out, "calibration", overwrite=args.overwrite)
    except OutputPathError as exc:
        parser.error(str(exc))  # one line, exit status 2
    base = load_task("calibration")
    geometry = gp.main_gauche()
    g_z = nominal_moving_mass(geometry)[1][2]  # the drawing's, as the task takes it
    runs = {"report": base.replace(procedure="report"),
            "two_loads": base,
            "two_loads, double reading": base.replace(double_reading=True, average="mean")}

    def resolved(task, log, average, loss="linear"):
        loads = 2 if task.params.procedure == "two_loads" else 1
        return solve(geometry, records_from_log(log, geometry, average, task.params.trim),
                     g_z=g_z, p_z=task.params.mass_height, loss=loss, loss_scale=0.05,
                     design=circle_poses(geometry, task.params.radius, task.params.poses)
                     * loads)

    print("estimate against the emulator's truth (shared_memory, seed 0):")
    logs = {}
    for name, task in runs.items():
        result = task.run(out=out / name.replace(", ", "_").replace(" ", "_"),
                          overwrite=args.overwrite)
        truth = {k: np.asarray(v) if isinstance(v, list) else v
                 for k, v in result.stats["truth"].items()}
        logs[name] = (result.log, truth)
        print(f"  {name:28s} {errors(resolved(task, result.log, task.params.average), truth)}")
    log, truth = logs["two_loads"]
    print("the two-load run's samples, each choice of record and loss:")
    for average in ("mean", "median", "trimmed"):
        for loss in ("linear", "soft_l1"):
            print(f"  {average:8s} {loss:8s}                "
                  f"{errors(resolved(base, log, average, loss), truth)}")
    print(f"written to {out}/")


if __name__ == "__main__":
    main()
