"""What the command groups share: units, JSON in and out, progress (internal)."""

from __future__ import annotations

import json
import sys
from typing import Any

import numpy as np
import pinocchio as pin

from .._checks import as_se3
from ..errors import ConfigurationError
from ..families import main_gauche
from ..poses import euler_to_rotation, pose_from_coordinates, rotation_to_euler

GEOMETRIES = {
    "main_gauche": lambda: main_gauche(),
    "main_gauche_printed": lambda: main_gauche(as_printed=True),
}
"""The geometries ``--geometry`` names."""


class Units:
    """Conversion between SI and the report's units for the CLI."""

    def __init__(self, report: bool) -> None:
        self.length = 1e-2 if report else 1.0  # [m] per input unit
        self.angle = np.pi / 180.0 if report else 1.0  # [rad] per input unit
        self.names = ("cm", "deg") if report else ("m", "rad")


def read_json(text: str | None) -> Any:
    raw = sys.stdin.read() if text in (None, "-") else text
    try:
        return json.loads(raw)
    except json.JSONDecodeError as exc:
        raise ConfigurationError(f"invalid JSON: {exc}", "input") from exc


def numbers(value: Any, key: str, shape: tuple[int, ...]) -> np.ndarray:
    """A JSON value as a float array of the given shape, or ConfigurationError."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"expected numbers, got {value!r}", "input", key) from exc
    if arr.shape != shape:
        raise ConfigurationError(f"expected shape {shape}, got {arr.shape}", "input", key)
    return arr


def pose_from_json(obj: Any, units: Units, key: str = "pose") -> pin.SE3:
    if not isinstance(obj, dict):
        raise ConfigurationError("a pose must be a JSON object", "input", key)
    allowed = {"position", "rotation", "euler", "coordinates"}
    unknown = set(obj) - allowed
    if unknown:
        raise ConfigurationError("unknown key", "input", f"{key}.{sorted(unknown)[0]}")
    if "coordinates" in obj:
        if set(obj) != {"coordinates"}:
            raise ConfigurationError("'coordinates' excludes the other keys", "input", key)
        c = numbers(obj["coordinates"], f"{key}.coordinates", (6,))
        return pose_from_coordinates(np.concatenate([c[:3] * units.length, c[3:] * units.angle]))
    if "position" not in obj:
        raise ConfigurationError("missing key", "input", f"{key}.position")
    p = numbers(obj["position"], f"{key}.position", (3,)) * units.length
    if "rotation" in obj and "euler" in obj:
        raise ConfigurationError("give 'rotation' or 'euler', not both", "input", key)
    if "euler" in obj:
        e = numbers(obj["euler"], f"{key}.euler", (3,)) * units.angle
        R = euler_to_rotation(*e)
    else:
        R = numbers(obj.get("rotation", np.eye(3)), f"{key}.rotation", (3, 3))
    H = np.eye(4)
    H[:3, :3] = R
    H[:3, 3] = p
    return as_se3(H, key)


def pose_to_json(pose: pin.SE3, units: Units, reference: pin.SE3 | None = None
                  ) -> dict[str, Any]:
    """A pose as JSON; the Euler angles are on the branch closest to
    ``reference``'s (default θ ≥ 0)."""
    ref = None if reference is None else rotation_to_euler(reference.rotation)
    return {
        "position": (pose.translation / units.length).tolist(),
        "rotation": pose.rotation.tolist(),
        "euler": (rotation_to_euler(pose.rotation, ref) / units.angle).tolist(),
    }


def dumps(obj: Any, indent: str = "") -> str:
    """JSON with objects one key per line and numeric lists kept on one line;
    non-ASCII characters are written as they are (the output is UTF-8)."""
    inner = indent + "  "
    if isinstance(obj, dict):
        if not obj:
            return "{}"
        items = [f"{inner}{_json(k)}: {dumps(v, inner)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + indent + "}"
    if isinstance(obj, list) and any(isinstance(x, dict | list) for x in obj):
        if all(isinstance(x, list) and not any(isinstance(y, dict | list) for y in x)
               for x in obj):
            return "[" + ", ".join(_json(x) for x in obj) + "]"
        return "[\n" + ",\n".join(inner + dumps(x, inner) for x in obj) + "\n" + indent + "]"
    return _json(obj)


def _json(obj: Any) -> str:
    return json.dumps(obj, ensure_ascii=False)


def progress_bar(stream: Any) -> Any:
    """A progress callback drawing one updating line on a terminal, or a
    line every 10 % otherwise."""
    tty = hasattr(stream, "isatty") and stream.isatty()
    last = [-1]

    def show(fraction: float, text: str) -> None:
        if tty:
            bar = "#" * int(30 * fraction)
            stream.write(f"\r[{bar:30s}] {100 * fraction:5.1f} %  {text}  ")
            if fraction >= 1.0:
                stream.write("\n")
            stream.flush()
        elif int(10 * fraction) > last[0]:
            last[0] = int(10 * fraction)
            stream.write(f"{100 * fraction:5.1f} %  {text}\n")
            stream.flush()

    return show
