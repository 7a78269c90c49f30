"""``gauche-pin atlas`` and ``reproduce``: the report's analysis from the shell."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigurationError
from ._common import GEOMETRIES, Units, dumps, numbers

_UNIT = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "rad": 1.0, "deg": np.pi / 180.0}


def _number(text: str, default: float, key: str) -> float:
    """A number with an optional unit suffix (m, cm, mm, rad, deg) in SI."""
    t = text.strip()
    for suffix in ("deg", "rad", "cm", "mm", "m"):
        if t.endswith(suffix):
            t, scale = t[: -len(suffix)], _UNIT[suffix]
            break
    else:
        scale = default
    try:
        value = float(t)
    except ValueError:
        raise ConfigurationError(f"not a number: {text!r}", key=key) from None
    return value * scale


def _ranges(text: str, axes: tuple[str, str], units: Units) -> list[tuple[float, float]]:
    from ..analysis.atlas import COORDINATES

    parts = text.split(",")
    if len(parts) != 2 or any(p.count(":") != 1 for p in parts):
        raise ConfigurationError(f"expected START:STOP,START:STOP, got {text!r}", key="--range")
    out = []
    for axis, part in zip(axes, parts, strict=True):
        default = units.angle if axis in COORDINATES[3:] else units.length
        a, b = (_number(x, default, "--range") for x in part.split(":"))
        out.append((a, b))
    return out


def _cmd_atlas(args: argparse.Namespace) -> int:
    from ..analysis import atlas, plot_atlas, quantity

    geometry = GEOMETRIES[args.geometry]()
    units = Units(args.report_units)
    q = quantity(args.quantity)
    axes = tuple(a.strip() for a in args.axes.split(","))
    base: Any = None
    if args.base is not None:
        c = [_number(x, units.length if i < 3 else units.angle, "--base")
             for i, x in enumerate(args.base.split(","))]
        base = numbers(c, "--base", (6,))
    if args.range is None:
        span = {"x": 0.08, "y": 0.08, "z": 0.08, "psi": np.pi / 2, "theta": np.pi / 6,
                "phi": np.pi / 2}
        ranges: Any = [(-span.get(a, 0.08), span.get(a, 0.08)) for a in axes[:2]]
        if "z" in axes[:2]:
            z0 = float(geometry.nominal_pose.translation[2] if base is None else base[2])
            ranges[axes.index("z")] = (z0 - 0.08, z0 + 0.08)
    else:
        if len(axes) != 2:
            raise ConfigurationError(f"--axes needs two coordinates, got {args.axes!r}",
                                     key="--axes")
        ranges = _ranges(args.range, (axes[0], axes[1]), units)
    a = atlas(geometry, q.name, axes, ranges, n=args.n, base=base)
    out = Path(args.out)
    stem = f"{q.name}_{a.axes[0]}_{a.axes[1]}"
    kinds = ("surface", "heatmap") if args.kind == "both" else (args.kind,)
    files = [str(plot_atlas(a, out / f"{stem}_{k}.png", kind=k)) for k in kinds]
    npz = out / f"{stem}.npz"
    arrays: dict[str, Any] = {a.axes[0]: a.grid[0], a.axes[1]: a.grid[1], "values": a.values,
                              "reachable": a.reachable, "base": a.base}
    np.savez(npz, **arrays)
    files.append(str(npz))
    s = q.report_scale

    def where(e: Any) -> dict[str, Any]:
        c = a.report_grid()
        i, j = e.index
        return {"value": e.value, "report_value": e.value * s,
                a.axes[0]: e.coordinates[0], a.axes[1]: e.coordinates[1],
                "report_coordinates": [float(c[0][i]), float(c[1][j])]}

    print(dumps({"quantity": q.name, "unit": q.unit, "report_unit": q.report_unit,
                  "axes": list(a.axes), "n": list(a.values.shape),
                  "min": where(a.minimum()), "max": where(a.maximum()),
                  "reachable_share": float(a.reachable.mean()), "files": files}))
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from ..analysis.reproduction import checks, summary, write_report

    items = checks()
    path = write_report(args.out, items=items, figures=not args.no_figures)
    result = summary(items)
    result["report"] = str(path)
    print(dumps(result))
    return 0 if result["matched"] == result["total"] else 1


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """Add ``atlas`` and ``reproduce`` to the subcommands ``sub``."""
    from ..analysis.atlas import COORDINATES, QUANTITIES

    p = sub.add_parser(
        "atlas", parents=[common], help="map a quantity over two pose coordinates",
        epilog=f"quantities: {', '.join(QUANTITIES)}. Coordinates: {', '.join(COORDINATES)}. "
               "Numbers take an optional unit (m, cm, mm, rad, deg); bare numbers are SI, "
               "or cm and degrees with --report-units. Write --range=... when it starts "
               "with a minus sign.")
    p.add_argument("quantity", help="what to map, e.g. K_xx, v_x, F_z, dF_x, manipulability")
    p.add_argument("--axes", default="x,y", help="the two swept coordinates (default x,y)")
    p.add_argument("--range", help="START:STOP,START:STOP, e.g. --range=-8cm:8cm,-8cm:8cm "
                                   "(default ±8 cm about the base, ±90° for ψ, φ and ±30° "
                                   "for θ)")
    p.add_argument("--n", type=int, default=20, help="points per coordinate (default 20)")
    p.add_argument("--base", help="x,y,z,psi,theta,phi of the fixed coordinates "
                                  "(default the nominal pose)")
    p.add_argument("--kind", choices=["surface", "heatmap", "both"], default="surface")
    p.add_argument("--out", default="atlases", help="output folder (default atlases/)")
    p.set_defaults(run=_cmd_atlas)
    p = sub.add_parser("reproduce", help="write docs/reproduction.md: the report's numbers "
                                         "against ours, and its figures")
    p.add_argument("--out", default="docs", help="output folder (default docs/)")
    p.add_argument("--no-figures", action="store_true", help="only the Markdown")
    p.set_defaults(run=_cmd_reproduce)
