"""How the viewer encodes forces: leg colours and thickness, the force arrow.

Leg forces (tension positive, as in :class:`~gauche_pin.hardware.TruthState`
and the run log's ``f1..f6``):

* **colour** encodes the magnitude |f| over the force sensors' range, 0 to
  ``force_range``, by default the platform's ``geometry.legs.sensor_range``
  (the ±300 N full scale of §2.4.1 on the main gauche), on a blue → cyan →
  green → yellow →
  red ramp (stops at 0, ¼, ½, ¾ and 1 of the range, linear in RGB between
  them); beyond the range the colour stays red;
* **thickness** encodes the sign: a leg in compression (f < 0) is drawn
  :data:`COMPRESSION_THICKNESS` times thicker than a leg in tension (or at
  rest), so both are told apart at any magnitude.

The contact-force arrow is drawn at the tool, along the force the robot
exerts on its environment (the run log's ``fx, fy, fz``; the opposite of the
emulator's ``ContactInfo.force``, which acts on the platform), with a length
of :data:`ARROW_SCALE` = 1 cm per N (5 N → 5 cm).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._checks import as_array, as_scalar
from ..errors import ConfigurationError

__all__ = [
    "ARROW_SCALE",
    "COMPRESSION_THICKNESS",
    "RAMP",
    "check_force_range",
    "force_colours",
    "leg_radius_scales",
]

COMPRESSION_THICKNESS = 1.8
"""Radius of a leg in compression over that of a leg in tension [-]."""

ARROW_SCALE = 0.01
"""Length of the contact-force arrow per newton [m/N]: 1 cm per N."""

RAMP = np.array([
    (0.0, 0.0, 1.0),   # 0: blue
    (0.0, 1.0, 1.0),   # ¼: cyan
    (0.0, 0.85, 0.0),  # ½: green
    (1.0, 0.9, 0.0),   # ¾: yellow
    (1.0, 0.0, 0.0),   # 1: red
])
"""The colour stops (RGB in [0, 1]) at 0, ¼, ½, ¾ and 1 of the force range."""
RAMP.setflags(write=False)


def check_force_range(force_range: Any) -> float:
    """``force_range`` [N] as a float > 0, else ConfigurationError."""
    value = as_scalar(force_range, "force_range")
    if not value > 0.0:
        raise ConfigurationError(f"force_range must be > 0 N, got {value!r}",
                                 key="force_range")
    return value


def force_colours(forces: Any, force_range: float) -> np.ndarray:
    """RGB colours (n, 3) in [0, 1] of leg forces ``forces`` (n,) [N] (see the
    module doc): |f| / ``force_range`` [N] on the blue → red ramp, clipped."""
    f = as_array(forces, "forces", (None,))
    x = np.clip(np.abs(f) / check_force_range(force_range), 0.0, 1.0) * (len(RAMP) - 1)
    k = np.minimum(x.astype(int), len(RAMP) - 2)
    w = (x - k)[:, None]
    out: np.ndarray = (1.0 - w) * RAMP[k] + w * RAMP[k + 1]
    return out


def leg_radius_scales(forces: Any) -> np.ndarray:
    """Radius factors (n,) of legs with forces ``forces`` (n,) [N]:
    :data:`COMPRESSION_THICKNESS` where f < 0 (compression), 1 elsewhere."""
    f = as_array(forces, "forces", (None,))
    return np.where(f < 0.0, COMPRESSION_THICKNESS, 1.0)
