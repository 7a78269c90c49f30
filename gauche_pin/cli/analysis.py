"""``gauche-pin atlas`` and ``reproduce``: the report's analysis from the shell."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from .._outputs import output_folder
from ..errors import ConfigurationError, MemoryLimitError, OutputPathError
from ._common import GEOMETRIES, Units, dumps, numbers

_LENGTH_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}
_ANGLE_UNITS = {"rad": 1.0, "deg": np.pi / 180.0}
_SUFFIXES = ("deg", "rad", "cm", "mm", "m")  # longest first: "mm" before "m"

_PLOT_BYTES_PER_POSE = {"surface": 512, "heatmap": 192}
"""Memory matplotlib takes to draw one pose of an atlas [B] (measured: about
430 B for the 3-D view, 150 B for the heat map, with a margin)."""


def _number(text: str, axis: str, units: Units, key: str) -> float:
    """A coordinate of ``axis`` in SI, from a number with an optional unit:
    m, cm or mm for x, y, z; rad or deg for ψ, θ, φ (a unit of the other
    kind is an error). A bare number is in SI, or in cm and degrees with
    ``--report-units``."""
    from ..analysis.atlas import COORDINATES

    angle = axis in COORDINATES[3:]
    t = text.strip()
    for suffix in _SUFFIXES:
        if t.endswith(suffix):
            t = t[: -len(suffix)]
            scales = _ANGLE_UNITS if angle else _LENGTH_UNITS
            if suffix not in scales:
                kind, allowed = ("an angle", "rad, deg") if angle else ("a length",
                                                                         "m, cm, mm")
                raise ConfigurationError(
                    f"{axis} is {kind}: {text.strip()!r} has the unit {suffix!r}; use "
                    f"{allowed}, or a bare number", key=key)
            scale = scales[suffix]
            break
    else:
        scale = units.angle if angle else units.length
    try:
        value = float(t)
    except ValueError:
        raise ConfigurationError(f"not a number: {text!r}", key=key) from None
    return value * scale


def _ranges(text: str, axes: tuple[str, str], units: Units) -> list[tuple[float, float]]:
    parts = text.split(",")
    if len(parts) != 2 or any(p.count(":") != 1 for p in parts):
        raise ConfigurationError(f"expected START:STOP,START:STOP, got {text!r}", key="--range")
    out = []
    for axis, part in zip(axes, parts, strict=True):
        a, b = (_number(x, axis, units, "--range") for x in part.split(":"))
        out.append((a, b))
    return out


def _base(text: str, units: Units) -> np.ndarray:
    from ..analysis.atlas import COORDINATES

    parts = text.split(",")
    if len(parts) != 6:
        raise ConfigurationError(f"expected six coordinates x,y,z,psi,theta,phi, got "
                                 f"{len(parts)} in {text!r}", key="--base")
    return numbers([_number(x, axis, units, "--base") for axis, x in
                    zip(COORDINATES, parts, strict=True)], "--base", (6,))


def _check_memory(shape: tuple[int, int], kinds: tuple[str, ...]) -> None:
    """Refuse an atlas whose values and figures would not fit, before the work."""
    from ..analysis.atlas import atlas_memory, memory_limit

    estimate = atlas_memory(shape) + shape[0] * shape[1] * max(
        _PLOT_BYTES_PER_POSE[k] for k in kinds)
    limit, source = memory_limit()
    if estimate > limit:
        raise MemoryLimitError(f"gauche-pin atlas: {shape[0]} × {shape[1]} poses and their "
                               f"{' and '.join(kinds)} figure{'s' if len(kinds) > 1 else ''}",
                               estimate, limit, source, "lower --n")


def _cmd_atlas(args: argparse.Namespace) -> int:
    from ..analysis import atlas, plot_atlas, quantity
    from ..analysis.atlas import _axes, grid_axis

    geometry = GEOMETRIES[args.geometry]()
    units = Units(args.report_units)
    q = quantity(args.quantity)
    axes = tuple(a.strip() for a in args.axes.split(","))
    base: Any = None
    if args.base is not None:
        base = _base(args.base, units)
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
    # Everything is checked before the work: the input, the memory, the folder.
    axes = _axes(axes)
    for k, r in enumerate(ranges):
        grid_axis(r[0], r[1], args.n, f"ranges[{k}]")
    kinds = ("surface", "heatmap") if args.kind == "both" else (args.kind,)
    _check_memory((args.n, args.n), kinds)
    out = output_folder(args.out, overwrite=args.overwrite, what="atlas folder")
    a = atlas(geometry, q.name, axes, ranges, n=args.n, base=base)
    stem = f"{q.name}_{a.axes[0]}_{a.axes[1]}"
    files = [str(plot_atlas(a, out / f"{stem}_{k}.png", kind=k, overwrite=args.overwrite))
             for k in kinds]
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


_REPORT = "reproduction.md"
_FIGURES = "figures"
_MARK = "Generated by `gauche-pin reproduce`"


def _reproduce_folder(path: str, overwrite: bool, figures_too: bool = True) -> Path:
    """The output folder of ``reproduce``, checked before the work.

    ``reproduce`` writes ``reproduction.md`` and ``figures/fig_*.png`` and
    touches nothing else, so the folder may hold other files (``docs/`` holds
    other documents). It may replace its own earlier output: a
    ``reproduction.md`` that it wrote (its opening says so) and the report's
    figures under ``figures/``. Anything else it would replace or mix with (a
    ``reproduction.md`` of someone else's, other files under ``figures/``)
    needs ``overwrite``. Without ``figures_too`` (``--no-figures``) the
    figures do not matter.

    Raises:
        OutputPathError: the folder cannot take the report (see
            :func:`~gauche_pin._outputs.output_folder`), or holds something
            in the report's way.
    """
    from ..analysis.plots import REPORT_FIGURES

    folder = output_folder(path, overwrite=True, what="reproduction folder")
    report, figures = folder / _REPORT, folder / _FIGURES
    if report.is_dir():
        raise OutputPathError(str(report), "is a folder, where reproduce writes its report; "
                              "move it away, or choose another folder")
    if figures_too and figures.exists() and not figures.is_dir():
        raise OutputPathError(str(figures), "is a file, where reproduce writes its figures; "
                              "move it away, or choose another folder")
    if overwrite:
        return folder
    if report.exists() and _MARK not in _head(report):
        raise OutputPathError(str(report), "was not written by gauche-pin reproduce; pass "
                              "--overwrite to replace it, or choose another folder")
    if figures_too and figures.is_dir():
        ours = {f.filename for f in REPORT_FIGURES}
        other = sorted(e.name for e in figures.iterdir() if e.name not in ours)
        if other:
            shown = ", ".join(other[:3]) + (", ..." if len(other) > 3 else "")
            raise OutputPathError(str(figures), f"holds {len(other)} entries that gauche-pin "
                                  f"reproduce does not write ({shown}); pass --overwrite to "
                                  "write its figures beside them, or choose another folder")
    return folder


def _head(path: Path) -> str:
    try:
        with path.open(encoding="utf-8", errors="replace") as f:
            return f.read(400)
    except OSError:
        return ""


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from ..analysis.reproduction import checks, summary, write_report

    folder = _reproduce_folder(args.out, args.overwrite, not args.no_figures)
    items = checks()
    # _reproduce_folder has decided what may be replaced (its own earlier output)
    path = write_report(folder, items=items, figures=not args.no_figures, overwrite=True)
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
    p.add_argument("--out", default="atlases",
                   help="output folder (default atlases/), checked before the work; one that "
                        "already holds files needs --overwrite")
    p.add_argument("--overwrite", action="store_true",
                   help="write into a folder that already holds files (files of the same "
                        "names are replaced, nothing else is deleted)")
    p.set_defaults(run=_cmd_atlas)
    p = sub.add_parser(
        "reproduce", help="write docs/reproduction.md: the report's numbers against ours, "
                          "and its figures",
        epilog="It writes reproduction.md and figures/fig_*.png into the folder and touches "
               "nothing else there. It replaces its own earlier output (a reproduction.md it "
               "generated, the report's figures in figures/) without asking; anything else "
               "in their way (another reproduction.md, other files in figures/) needs "
               "--overwrite. The folder is checked before the work.")
    p.add_argument("--out", default="docs", help="output folder (default docs/)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a reproduction.md or figures/ it did not write")
    p.add_argument("--no-figures", action="store_true", help="only the Markdown")
    p.set_defaults(run=_cmd_reproduce)
