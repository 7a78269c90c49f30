"""The JSON descriptions that cross the robot link: geometry and ground truth.

The wire protocol (:mod:`~gauche_pin.hardware.protocol`, ``docs/protocol.md``)
carries integers in its data frames; only the handshake and the optional
ground-truth channel carry JSON. This module writes and reads what they hold:

* the platform's :class:`~gauche_pin.geometry.Geometry`
  (:func:`geometry_to_dict`, :func:`geometry_from_dict`), with a fingerprint
  (:func:`geometry_fingerprint`, SHA-256 of the canonical description) that
  the workstation checks after rebuilding it, or against its own geometry;
* a :class:`~gauche_pin.hardware.truth.TruthState` (:func:`truth_to_dict`,
  :func:`truth_from_dict`).

Floats are written by :func:`json.dumps`, which prints the shortest decimal
that reads back to the same double: every value crosses bit for bit. Values
that are not finite (a contact point when nothing touches) are written as
the tokens ``NaN``, ``Infinity`` and ``-Infinity`` (Python's JSON extension).
Units are SI, as in the objects: lengths [m], forces [N], speeds [m/s], time
[s].
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from typing import Any

import numpy as np
import pinocchio as pin

from .._config import build
from ..errors import ConfigurationError, GauchePinError, ProtocolError
from ..geometry import Geometry
from ..simulation.contact import ContactInfo
from ..spec import LegSpec
from .truth import TruthState

__all__ = ["geometry_fingerprint", "geometry_from_dict", "geometry_to_dict",
           "truth_from_dict", "truth_to_dict"]


def geometry_to_dict(geometry: Geometry) -> dict[str, Any]:
    """A JSON-ready description of ``geometry``: its name and family, the
    joint centres [m], the nominal pose (a 4×4 homogeneous matrix, [m]) and
    every field of its legs' :class:`~gauche_pin.spec.LegSpec`."""
    legs = {f.name: getattr(geometry.legs, f.name) for f in dataclasses.fields(LegSpec)}
    legs["stroke"] = list(legs["stroke"])
    return {"name": geometry.name, "family": geometry.family,
            "base_points": geometry.base_points.tolist(),
            "platform_points": geometry.platform_points.tolist(),
            "nominal_pose": geometry.nominal_pose.homogeneous.tolist(), "legs": legs}


def geometry_fingerprint(geometry: Geometry) -> str:
    """SHA-256 (hex) of the canonical JSON of :func:`geometry_to_dict`: equal
    for equal geometries, bit for bit."""
    text = json.dumps(geometry_to_dict(geometry), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def geometry_from_dict(data: Any) -> Geometry:
    """The :class:`Geometry` of a :func:`geometry_to_dict` description.

    Raises:
        ProtocolError: code ``"json"``, not a valid description (naming what
            is wrong).
    """
    keys = {"name", "family", "base_points", "platform_points", "nominal_pose", "legs"}
    if not isinstance(data, dict) or set(data) != keys:
        got = sorted(data) if isinstance(data, dict) else type(data).__name__
        raise ProtocolError("json", f"a geometry has exactly the keys {sorted(keys)}, got {got}")
    if not isinstance(data["legs"], dict):
        raise ProtocolError("json", f"geometry legs must be an object, got {data['legs']!r}")
    try:
        legs: LegSpec = build(LegSpec, data["legs"], "geometry", "legs.")  # type: ignore[arg-type]
        return Geometry(np.array(data["base_points"], dtype=float),
                        np.array(data["platform_points"], dtype=float),
                        nominal_pose=np.array(data["nominal_pose"], dtype=float), legs=legs,
                        name=data["name"], family=data["family"])
    except (GauchePinError, TypeError, ValueError) as exc:
        raise ProtocolError("json", f"not a valid geometry: {exc}") from exc


def _contact_to_dict(info: ContactInfo) -> dict[str, Any]:
    return {"active": bool(info.active), "point": np.asarray(info.point).tolist(),
            "force": np.asarray(info.force).tolist(),
            "normal": np.asarray(info.normal).tolist(),
            "normal_force": float(info.normal_force),
            "tangential_force": float(info.tangential_force),
            "penetration": float(info.penetration), "sliding": bool(info.sliding),
            "feature": int(info.feature), "mu": float(info.mu)}


_ARRAYS = ("twist", "leg_lengths", "leg_forces", "damper_deflections", "jack_lengths",
           "jack_speeds", "jack_rates")
_FLAGS = ("force_limited", "stroke_limited", "stalled")


def truth_to_dict(truth: TruthState) -> dict[str, Any]:
    """A JSON-ready :class:`TruthState`: the pose as a 4×4 homogeneous
    matrix [m], the arrays as lists, the contacts as objects of
    :class:`~gauche_pin.simulation.contact.ContactInfo`'s fields."""
    out: dict[str, Any] = {"t": float(truth.t), "pose": truth.pose.homogeneous.tolist(),
                           "queue_length": int(truth.queue_length),
                           "contacts": [_contact_to_dict(c) for c in truth.contacts]}
    for key in _ARRAYS:
        out[key] = np.asarray(getattr(truth, key), dtype=float).tolist()
    for key in _FLAGS:
        out[key] = np.asarray(getattr(truth, key), dtype=bool).tolist()
    return out


def truth_from_dict(data: Any) -> TruthState:
    """The :class:`TruthState` of a :func:`truth_to_dict` description.

    Raises:
        ProtocolError: code ``"json"``, not a valid description.
    """
    keys = {"t", "pose", "queue_length", "contacts", *_ARRAYS, *_FLAGS}
    if not isinstance(data, dict) or set(data) != keys:
        got = sorted(data) if isinstance(data, dict) else type(data).__name__
        raise ProtocolError("json", f"a truth state has exactly the keys {sorted(keys)}, "
                            f"got {got}")
    try:
        H = np.array(data["pose"], dtype=float)
        if H.shape != (4, 4):
            raise ConfigurationError(f"pose must be 4×4, got shape {H.shape}", key="pose")
        contacts = tuple(ContactInfo(
            bool(c["active"]), np.array(c["point"], dtype=float),
            np.array(c["force"], dtype=float), np.array(c["normal"], dtype=float),
            float(c["normal_force"]), float(c["tangential_force"]), float(c["penetration"]),
            bool(c["sliding"]), int(c["feature"]), float(c["mu"])) for c in data["contacts"])
        arrays = {k: np.array(data[k], dtype=float) for k in _ARRAYS}
        flags = {k: np.array(data[k], dtype=bool) for k in _FLAGS}
        return TruthState(t=float(data["t"]), pose=pin.SE3(H[:3, :3].copy(), H[:3, 3].copy()),
                          contacts=contacts, queue_length=int(data["queue_length"]),
                          **arrays, **flags)
    except (GauchePinError, KeyError, TypeError, ValueError) as exc:
        raise ProtocolError("json", f"not a valid truth state: {exc}") from exc
