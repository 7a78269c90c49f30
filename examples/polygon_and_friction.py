"""A polygon model of the coil, its friction per edge, and a second pass on it (RR-1003 §2.6-2.7).

Follows the contactor coil once (``controllers/contour_coil.toml``), keeps
the contact points (a force threshold), fits a polygon (Fig. 2.31), estimates
the friction coefficient of each edge from the mean force direction,
μ = tan(asin‖N × D‖) (eq. 2.1, Figs 2.32-2.33), and compares it with the
emulator's true μ (0.6 on the magnet face, 0.02 on the enamelled winding,
0.15 elsewhere). Then it follows the coil again with the polygon as the
reference, the force feedback correcting along its normals (end of §2.6).
Writes ``polygon.json``, ``friction.json``, the figures and both runs into
a new folder each time, ``runs/polygon_and_friction/NNN``
(``runs/polygon_and_friction/latest`` links to the newest), unless ``--out``
names another (new or empty, or ``--overwrite``).

Usage: python examples/polygon_and_friction.py [--out DIR] [--overwrite] [--quick]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from gauche_pin.errors import OutputPathError
from gauche_pin.simulation.outline import contactor_coil
from gauche_pin.tasks import (
    PolygonGuide,
    edge_friction,
    fit_polygon,
    load_task,
    reference_trajectory,
)
from gauche_pin.tasks.base import run_folder
from gauche_pin.tasks.post.plots import plot_friction, plot_polygon
from gauche_pin.tasks.post.stats import contact_mask


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="output folder, new or empty (default: a new "
                        "numbered folder runs/polygon_and_friction/NNN)")
    parser.add_argument("--overwrite", action="store_true",
                        help="write into a non-empty --out folder")
    parser.add_argument("--quick", action="store_true", help="a quarter of the coil")
    args = parser.parse_args()
    try:  # checked before the run
        out = run_folder(args.out, "polygon_and_friction", overwrite=args.overwrite)
    except OutputPathError as exc:
        parser.error(str(exc))  # one line, exit status 2
    task = load_task("contour_coil")
    if args.quick:
        task = task.replace(stop_distance=0.06)

    first = task.run(out=out / "first_pass", overwrite=args.overwrite)
    log = first.log
    points = log.stack("u", "v")[contact_mask(log)]
    polygon = fit_polygon(points, closed=not args.quick, tolerance=5e-4)
    friction = edge_friction(polygon, log, min_points=20)
    plot_polygon(points, polygon, out)
    plot_friction(polygon, friction, out)

    # The truth, for comparison only: the coil's face nearest to each edge's
    # middle (the polygon is the tool centre's path, 2 mm off the faces).
    outline = contactor_coil()
    middles = 0.5 * (polygon.starts + polygon.ends)
    nearest = outline.signed_distance(middles)[2]
    true_mu = np.broadcast_to(np.asarray(outline.mu, dtype=float), (outline.n_edges,))
    rows = []
    for est in friction:
        rows.append({"edge": est.edge, "points": est.n_points, "mu": est.mu,
                     "mu_min": est.mu_min, "mu_max": est.mu_max, "enough": est.enough,
                     "true_mu": float(true_mu[nearest[est.edge]])})
    (out / "polygon.json").write_text(json.dumps(
        {"vertices_m": polygon.vertices.tolist(), "rms_m": float(np.max(polygon.rms))},
        indent=2) + "\n", encoding="utf-8")
    (out / "friction.json").write_text(json.dumps(rows, indent=2, default=float) + "\n",
                                       encoding="utf-8")
    for r in rows:
        if r["enough"]:
            print(f"edge {r['edge']:2d}: μ = {r['mu']:.3f} [{r['mu_min']:.2f}, "
                  f"{r['mu_max']:.2f}] from {r['points']} points; true {r['true_mu']:.2f}")

    second = task
    second.guide = PolygonGuide(reference_trajectory(polygon),
                                log.metadata["tool_position"])
    guided = second.run(out=out / "second_pass", overwrite=args.overwrite)
    for name, run in (("first pass (measured normals)", first),
                      ("second pass (polygon normals)", guided)):
        s = run.stats
        print(f"{name}: {s['bands'][1]['percent']:.1f} % of the contour in 4.5-5.5 N, "
              f"contact force {s['mean_contact_force_N']:.2f} ± {s['std_contact_force_N']:.2f} N")
    print(f"written to {out}/")


if __name__ == "__main__":
    main()
