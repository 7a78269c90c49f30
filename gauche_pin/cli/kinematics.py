"""``gauche-pin info``, ``ik`` and ``fk``: the geometry and its kinematics, JSON in and out."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from .. import __version__
from ..errors import ConfigurationError
from ..geometry import Geometry
from ..kinematics import METHODS, forward_kinematics, inverse_kinematics, leg_state
from ._common import Units, numbers, pose_from_json, pose_to_json, read_json


def _cmd_info(geometry: Geometry, args: argparse.Namespace) -> dict[str, Any] | None:
    u = Units(args.report_units)
    nominal = geometry.nominal_pose
    rho = geometry.nominal_leg_lengths
    out = {
        "name": geometry.name,
        "family": geometry.family,
        "units": {"length": u.names[0], "angle": u.names[1], "stiffness": "N/m"},
        "base_points": (geometry.base_points / u.length).tolist(),
        "platform_points": (geometry.platform_points / u.length).tolist(),
        "nominal_pose": pose_to_json(nominal, u),
        "nominal_leg_lengths": (rho / u.length).tolist(),
        "stroke": [s / u.length for s in geometry.stroke],
        "damper_stiffness": geometry.damper_stiffness,
        "legs": _legs_json(geometry),
    }
    if not args.json:
        lu = u.names[0]
        legs = geometry.legs
        lines = [
            f"gauche_pin {__version__}: {geometry.name} ({geometry.family.upper()})",
            f"  damper stiffness k = {geometry.damper_stiffness:g} N/m",
            f"  stroke (every leg) = [{out['stroke'][0]:.4g}, {out['stroke'][1]:.4g}] {lu}",
            f"  jacks: {legs.max_speed:g} m/s, {legs.max_force:g} N; force sensors ±"
            f"{legs.sensor_range:g} N on {legs.force_bits} bits ({legs.force_count:.4g} N a "
            f"count); potentiometers {legs.length_bits} bits ({legs.length_count * 1e6:.3g} µm "
            f"a count); velocity DAC {legs.velocity_bits} bits ({legs.velocity_unit * 1e6:.3g} "
            "µm/s a unit)",
            "  nominal pose: C at ({:.4g}, {:.4g}, {:.4g}) ".format(
                *out["nominal_pose"]["position"]) + lu,
            f"  leg  A_i (base frame) [{lu}]              b_i (platform frame) [{lu}]"
            f"           nominal length [{lu}]",
        ]
        for i in range(6):
            a, b = out["base_points"][i], out["platform_points"][i]
            lines.append(
                f"  {i + 1}   ({a[0]:8.4f}, {a[1]:8.4f}, {a[2]:7.4f})   "
                f"({b[0]:8.4f}, {b[1]:8.4f}, {b[2]:7.4f})   {out['nominal_leg_lengths'][i]:.6g}"
            )
        print("\n".join(lines))
        return None
    return out


def _legs_json(geometry: Geometry) -> dict[str, Any]:
    """The legs' hardware (``geometry.legs``) as JSON, SI units."""
    legs = geometry.legs
    out: dict[str, Any] = {f.name: getattr(legs, f.name) for f in dataclasses.fields(legs)}
    out["stroke"] = list(legs.stroke)
    return out


def _cmd_ik(geometry: Geometry, args: argparse.Namespace) -> dict[str, Any] | list[Any]:
    u = Units(args.report_units)
    data = read_json(args.input)
    poses = data if isinstance(data, list) else [data]
    results = []
    for k, obj in enumerate(poses):
        pose = pose_from_json(obj, u, f"pose[{k}]" if isinstance(data, list) else "pose")
        state = leg_state(geometry, pose)
        out_of_stroke = [int(i) + 1 for i in geometry.out_of_stroke(state.lengths)]
        results.append({
            "leg_lengths": (state.lengths / u.length).tolist(),
            "unit_vectors": state.unit_vectors.tolist(),
            "leg_euler_angles": (state.euler_angles / u.angle).tolist(),
            "out_of_stroke": out_of_stroke,
            "assembly": state.assembly.describe(),
            "reachable": state.assembly.working and not out_of_stroke,
        })
    return results if isinstance(data, list) else results[0]


def _cmd_fk(geometry: Geometry, args: argparse.Namespace) -> dict[str, Any]:
    u = Units(args.report_units)
    data = read_json(args.input)
    if not isinstance(data, dict):
        raise ConfigurationError("expected a JSON object with 'rho'", "input")
    allowed = {"rho", "guess", "method", "jacobian", "tol", "assembly"}
    unknown = set(data) - allowed
    if unknown:
        raise ConfigurationError("unknown key", "input", sorted(unknown)[0])
    if "rho" not in data:
        raise ConfigurationError("missing key", "input", "rho")
    rho = numbers(data["rho"], "rho", (6,)) * u.length
    guess = pose_from_json(data["guess"], u, "guess") if "guess" in data else None
    method = data.get("method", "auto")
    if not (method == "auto" or (isinstance(method, str) and method in METHODS)
            or (type(method) is int and 1 <= method <= 7)):
        raise ConfigurationError(f"unknown method {method!r}", "input", "method")
    kwargs: dict[str, Any] = {"jacobian": data.get("jacobian", "full")}
    if not isinstance(kwargs["jacobian"], str):
        raise ConfigurationError(f"expected 'full' or 'constant', got {kwargs['jacobian']!r}",
                                 "input", "jacobian")
    if "tol" in data:
        tol = data["tol"]
        if isinstance(tol, bool) or not isinstance(tol, int | float):
            raise ConfigurationError(f"expected a number, got {tol!r}", "input", "tol")
        kwargs["tol"] = float(tol) * u.length
    if "assembly" in data:
        if data["assembly"] not in ("working", "any"):
            raise ConfigurationError(f"expected 'working' or 'any', got {data['assembly']!r}",
                                     "input", "assembly")
        kwargs["assembly"] = data["assembly"]
    res = forward_kinematics(geometry, rho, guess, method, **kwargs)
    out = pose_to_json(res.pose, u, guess if guess is not None else geometry.nominal_pose)
    out.update(converged=res.converged, iterations=res.iterations,
               residual=res.residual / u.length, method=res.method, jacobian=res.jacobian,
               assembly=res.assembly)
    out["leg_lengths"] = (inverse_kinematics(geometry, res.pose) / u.length).tolist()
    return out


_POSE_HELP = (
    'A pose is {"position": [x, y, z]} with "euler": [psi, theta, phi] (the report\'s '
    'z-x-z angles) or "rotation": a 3x3 matrix, or {"coordinates": [x, y, z, psi, theta, '
    'phi]}. Without "euler" or "rotation" the platform is level (the identity rotation). '
    "Units: m and rad, or cm and degrees with --report-units.")

_IK_EPILOG = (
    f"{_POSE_HELP} Each result has the leg lengths, unit vectors and leg angles, the legs "
    'out of their stroke, "assembly": "working" or why the pose is outside the working '
    "assembly mode (below the base, upside down, beyond the universal joints' ±90°), and "
    '"reachable": within every stroke and in the working mode. A pose the platform cannot '
    "take is reported, not refused (exit status 0): read \"reachable\". A list in gives a "
    "list out (an empty list, [])."
)

_FK_EPILOG = (
    f"{_POSE_HELP} 'guess' is a pose; 'assembly' is \"working\" (default: a guess and a "
    'result in the working assembly mode, the platform above the base, only) or "any" '
    '(any mode; "assembly" in the output names the one found).'
)


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """Add ``info``, ``ik`` and ``fk`` to the subcommands ``sub``."""
    p = sub.add_parser("info", parents=[common], help="geometry, nominal leg lengths, strokes")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=_cmd_info)
    for name, func, what, epilog in (
            ("ik", _cmd_ik, "a pose, or a list of poses", _IK_EPILOG),
            ("fk", _cmd_fk, "an object with 'rho' and optional 'guess', 'method', "
                            "'jacobian', 'tol', 'assembly'", _FK_EPILOG)):
        p = sub.add_parser(name, parents=[common], help=f"{name.upper()}: JSON in and out",
                           epilog=epilog)
        p.add_argument("input", nargs="?", default=None,
                       help=f"JSON: {what}; read from stdin when absent or '-'")
        p.set_defaults(func=func)
