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
``"coordinates"`` (x, y, z, ψ, θ, φ). A pose with a position only is level:
its rotation is the identity.

Output is UTF-8 JSON (non-ASCII characters as they are, not escaped). An
error is one JSON line on standard error, ``{"error": ..., "message": ...}``,
with exit status 2.
"""

from __future__ import annotations

import argparse
import json
import os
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


def _utf8(stream: object) -> None:
    """Make a text stream write UTF-8, whatever the locale says."""
    encoding = str(getattr(stream, "encoding", None) or "").lower().replace("-", "")
    if encoding != "utf8":
        try:
            stream.reconfigure(encoding="utf-8")  # type: ignore[attr-defined]
        except (AttributeError, ValueError, OSError):
            pass  # not a reconfigurable text stream (a test's capture, ...)


def _error(exc: GauchePinError) -> int:
    """Print ``exc`` as one JSON line on standard error; the exit code, 2."""
    data = {"error": type(exc).__name__}
    if isinstance(exc, ForwardKinematicsError):
        data["reason"] = exc.reason
    data["message"] = str(exc)
    print(json.dumps(data, ensure_ascii=False), file=sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``gauche-pin`` console script; returns the exit code.

    A reader that closes the output early (``gauche-pin run ... | head``)
    ends the command quietly: the run's files are written before its
    summary is printed."""
    try:
        return _main(argv)
    except BrokenPipeError:
        # Python would report the broken pipe again when it flushes stdout at
        # exit: point stdout at /dev/null first.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141  # a shell's status for SIGPIPE (128 + 13)


def _main(argv: Sequence[str] | None) -> int:
    for stream in (sys.stdout, sys.stderr):
        _utf8(stream)
    args = _parser().parse_args(argv)
    if getattr(args, "run", None) is not None:
        try:
            return int(args.run(args))
        except GauchePinError as exc:
            return _error(exc)
    geometry = GEOMETRIES[args.geometry]()
    try:
        out = args.func(geometry, args)
    except GauchePinError as exc:
        return _error(exc)
    if out is not None:  # None: the command printed its own output
        print(dumps(out))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
