"""Turning a crank whose centre the robot does not know (RR-1003 §2.8).

Runs ``controllers/crank.toml``: the platform holds the handle and the
contour-following controller turns the crank round. Writes the log,
``stats.json`` (the centre and radius of the circle fitted to the handle's
path, against the truth) and Figs 2.34-2.35 into a new folder each time,
``runs/crank/NNN`` (``runs/crank/latest`` links to the newest), unless
``--out`` names another (new or empty, or ``--overwrite``).

Usage: python examples/crank.py [--out DIR] [--overwrite] [--quick]
"""

from __future__ import annotations

import argparse

from gauche_pin.errors import OutputPathError
from gauche_pin.tasks import load_task
from gauche_pin.tasks.base import run_folder


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="output folder, new or empty (default: a new "
                        "numbered folder runs/crank/NNN)")
    parser.add_argument("--overwrite", action="store_true",
                        help="write into a non-empty --out folder")
    parser.add_argument("--quick", action="store_true", help="a third of a turn")
    args = parser.parse_args()
    try:  # checked before the run
        out = run_folder(args.out, "crank", overwrite=args.overwrite)
    except OutputPathError as exc:
        parser.error(str(exc))  # one line, exit status 2
    task = load_task("crank")
    if args.quick:
        task = task.replace(stop_distance=0.06)
    result = task.run(out=out, overwrite=args.overwrite)
    s = result.stats
    x, y = s["centre_estimate"]
    print(f"crank turned {s['turned']:.2f} rad; centre found at ({x * 1e3:.2f}, "
          f"{y * 1e3:.2f}) mm, {s['centre_error'] * 1e3:.2f} mm from the truth; radius "
          f"{s['radius_estimate'] * 1e3:.2f} mm ({s['radius_error_percent']:.2f} % off)")
    print(f"radial force {s['mean_contact_force_N']:.2f} ± {s['std_contact_force_N']:.2f} N; "
          f"written to {out}/")


if __name__ == "__main__":
    main()
