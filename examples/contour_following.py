"""Contour following of the report's objects, and the two links compared (RR-1003 §2.5).

Runs ``controllers/contour_wood.toml`` once round the wooden block, then the
contactor coil on the shared-memory and the serial link side by side
(§2.5.1.1), and writes each run's log, ``stats.json`` and figures into
the output folder, plus ``link_comparison.json``: the report found the mean
contact force 72 % above the set-point on the serial link and 33 % on the
bus-to-bus one. The output folder is a new one each time,
``runs/contour_following/NNN`` (``runs/contour_following/latest`` links to
the newest), unless ``--out`` names another (new or empty, or ``--overwrite``).

Usage: python examples/contour_following.py [--out DIR] [--overwrite] [--quick]
"""

from __future__ import annotations

import argparse
import json

from gauche_pin.errors import OutputPathError
from gauche_pin.tasks import load_task
from gauche_pin.tasks.base import run_folder
from gauche_pin.tasks.contour import REPORT_FIGURES


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="output folder, new or empty (default: a new "
                        "numbered folder runs/contour_following/NNN)")
    parser.add_argument("--overwrite", action="store_true",
                        help="write into a non-empty --out folder")
    parser.add_argument("--quick", action="store_true", help="2 cm of contour per run")
    args = parser.parse_args()
    try:  # checked before the run
        out = run_folder(args.out, "contour_following", overwrite=args.overwrite)
    except OutputPathError as exc:
        parser.error(str(exc))  # one line, exit status 2
    distance = {"stop_distance": 0.02} if args.quick else {}

    wood = load_task("contour_wood").replace(**distance)
    result = wood.run(out=out / "wood", overwrite=args.overwrite)
    band = result.stats["bands"][0]["percent"]
    report = REPORT_FIGURES["wooden_block"][0].get("band_2.5_7.5")
    print(f"wood ({wood.params.preset}): {band:.1f} % of the contour in 2.5-7.5 N "
          f"(report {report.text if report else '-'}), {result.sim_time:.0f} s simulated in "
          f"{result.wall_time:.1f} s")

    coil = load_task("contour_coil").replace(**distance)
    comparison = {}
    for preset in ("shared_memory", "serial_link"):
        run = coil.replace(preset=preset).run(out=out / f"coil_{preset}",
                                              overwrite=args.overwrite)
        s = run.stats
        comparison[preset] = {
            "mean_contact_force_N": s["mean_contact_force_N"],
            "contact_force_excess_percent": s["contact_force_excess_percent"],
            "percent_2.5_7.5_N": s["bands"][0]["percent"],
            "percent_4.5_5.5_N": s["bands"][1]["percent"],
            "sim_time_s": run.sim_time, "wall_time_s": run.wall_time}
    # The report's own figures of the coil on each link (§2.5.1.1), with their sentences.
    comparison["report"] = {run.link: {f.key: f.value for f in run.figures}
                            for run in REPORT_FIGURES["contactor_coil"]}
    (out / "link_comparison.json").write_text(json.dumps(comparison, indent=2) + "\n",
                                              encoding="utf-8")
    print(f"{'coil':14s} {'excess %':>9s} {'2.5-7.5 N %':>12s} {'4.5-5.5 N %':>12s}")
    for preset in ("shared_memory", "serial_link"):
        c = comparison[preset]
        print(f"{preset:14s} {c['contact_force_excess_percent']:9.1f} "
              f"{c['percent_2.5_7.5_N']:12.1f} {c['percent_4.5_5.5_N']:12.1f}")
    print(f"written to {out}/")


if __name__ == "__main__":
    main()
