"""The ``gauche-pin`` command line.

Subcommands:

* ``info``: the geometry, the nominal leg lengths and the strokes;
* ``ik``: inverse kinematics, JSON in and out;
* ``fk``: forward kinematics, JSON in and out;
* ``run``: run an experiment of the report from its TOML definition
  (``controllers/*.toml``), headless, writing its log, figures and
  statistics, and printing a summary; ``--view`` shows it live in the
  browser (served on 127.0.0.1 only);
  ``--robot tcp://HOST:PORT --token TOKEN`` runs it on a remote robot
  instead of the task's emulator;
* ``replay``: show a saved run (its output folder) in the browser;
* ``serve``: serve an emulator (a task's, or a preset's) over the wire
  protocol of ``docs/protocol.md``, on 127.0.0.1 only, printing its address
  and token as one JSON line;
* ``atlas``: map a quantity (stiffness, speed or load limit, force error,
  manipulability, ...) over two pose coordinates, as a PNG, an ``.npz`` of
  the values and a printed JSON summary of its extrema;
* ``reproduce``: recompute every checkable number of the report's analysis
  (§2.4.3, §2.4.4, §4.2-4.4, §5.4) and write ``docs/reproduction.md`` with
  the report's atlas figures; exit status 1 if one does not match.

JSON is read from the positional argument, or from standard input when it is
``-`` or absent. Units are SI (m, rad) unless ``--report-units`` is given, in
which case inputs and outputs are in the report's cm and degrees.

A pose is an object with ``"position"`` [m] and either ``"rotation"`` (3×3)
or ``"euler"`` (ψ, θ, φ, the report's z-x-z angles [rad]); or with
``"coordinates"`` (x, y, z, ψ, θ, φ).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from .. import __version__
from ..errors import ForwardKinematicsError, GauchePinError
from . import analysis, kinematics, runs, serve
from ._common import GEOMETRIES, dumps

__all__ = ["main"]

_GROUPS = (kinematics, runs, serve, analysis)
"""The command groups, each a module with ``register(subparsers, common)``."""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gauche-pin", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"gauche_pin {__version__}")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--geometry", choices=sorted(GEOMETRIES), default="main_gauche",
                        help="platform geometry (default: the reconciled main gauche)")
    common.add_argument("--report-units", action="store_true",
                        help="read and write lengths in cm and angles in degrees")
    sub = parser.add_subparsers(dest="command", required=True)
    for group in _GROUPS:
        group.register(sub, common)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``gauche-pin`` console script; returns the exit code."""
    args = _parser().parse_args(argv)
    if getattr(args, "run", None) is not None:
        try:
            return int(args.run(args))
        except GauchePinError as exc:
            print(json.dumps({"error": type(exc).__name__, "message": str(exc)}),
                  file=sys.stderr)
            return 2
    geometry = GEOMETRIES[args.geometry]()
    try:
        out = args.func(geometry, args)
    except ForwardKinematicsError as exc:
        print(json.dumps({"error": type(exc).__name__, "reason": exc.reason,
                          "message": str(exc)}), file=sys.stderr)
        return 2
    except GauchePinError as exc:
        print(json.dumps({"error": type(exc).__name__, "message": str(exc)}), file=sys.stderr)
        return 2
    if out:
        print(dumps(out))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
