"""Finding the contour again after losing it (RR-1003 §2.5, Figs 2.13-2.14).

"After the loss of contact the manipulator follows a path from the current
point along a direction at an angle θ to its previous direction. [...] the
search is limited to a fixed length L: if contact is not found on it, the
manipulator starts the strategy again from the current point."

:class:`ContactRecovery` is a lost-contact hook for
:class:`~gauche_pin.control.HybridForceController`: each call returns the
search velocity of the platform. The first leg of the search turns the last
direction of travel by θ towards the side where the contact was; every
further leg, after L, turns by θ again in the same sense, so that the search
winds around a sharp corner instead of leaving it.

"Its previous direction" is read from the path: the direction the tool
moved along over its last 3 mm in contact
(:attr:`~gauche_pin.control.hybrid.ContactState.travel`), not the tangent of
the last cycle, which follows the last force direction and points anywhere
when the contact breaks at a corner (the dynamic forces of the break, a
glitched reading). Before that much contact it falls back to the last
tangent. The side is the operator's sense of rotation when given (T_t =
sense·(n_plane × F_c) puts the object on the right of the travel for
``rotation_sense = 1``, on its left for -1), else the side of the last force
direction.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...control.hybrid import ContactState
from ...errors import ConfigurationError

__all__ = ["ContactRecovery"]


class ContactRecovery:
    """The search of Figs 2.13-2.14 as a lost-contact hook.

    Args:
        angle: θ, the turn of each search leg from the previous direction
            [rad], in (0, π).
        length: L, the longest search leg [m], > 0.
        speed: search speed [m/s], > 0.
        plane_normal: normal of the task plane (world axes); the directions
            turn about it.
        sense: the controller's ``rotation_sense`` (1 or -1): the object is
            on the right of the travel for 1, on its left for -1, and the
            search turns towards it; None takes the side of the last force
            direction.

    Attributes:
        legs: search legs started since the last contact loss.
    """

    def __init__(self, angle: float, length: float, speed: float,
                 plane_normal: Any = (0.0, 0.0, 1.0), sense: int | None = None) -> None:
        for key, value, ok in (("angle", angle, 0.0 < angle < math.pi),
                               ("length", length, length > 0.0),
                               ("speed", speed, speed > 0.0)):
            if not (isinstance(value, int | float) and math.isfinite(value) and ok):
                raise ConfigurationError(f"invalid recovery {key} {value!r}", key=key)
        if sense not in (None, 1, -1) or isinstance(sense, bool):
            raise ConfigurationError(f"invalid recovery sense {sense!r}: 1, -1 or None",
                                     key="sense")
        self.sense = sense
        n = np.asarray(plane_normal, dtype=float)
        if n.shape != (3,) or not np.all(np.isfinite(n)) or np.linalg.norm(n) < 1e-9:
            raise ConfigurationError(f"plane_normal must be a finite non-zero 3-vector, got "
                                     f"{plane_normal!r}", key="plane_normal")
        self.angle = float(angle)
        self.length = float(length)
        self.speed = float(speed)
        self.plane_normal = n / np.linalg.norm(n)
        self._since: float | None = None
        self._origin = np.zeros(3)
        self._direction = np.zeros(3)
        self._sense = 1.0
        self.legs = 0

    def __call__(self, state: ContactState) -> np.ndarray:
        """The search velocity [m/s] for this cycle of lost contact."""
        position = state.pose.translation
        if self._since != state.since:  # a new loss: the first leg (Fig. 2.13)
            self._since = state.since
            previous = self._in_plane(state.travel)
            if previous is None:
                previous = self._in_plane(state.tangent)
            towards = self._in_plane(state.normal)
            if previous is None:  # no motion to turn from: go back towards the contact
                previous = towards if towards is not None else np.zeros(3)
                self._direction = previous
            else:
                if self.sense is not None:
                    side = -float(self.sense)  # T_t × F_c = −sense·n_plane
                else:
                    side = 1.0 if towards is None else float(
                        np.cross(previous, towards) @ self.plane_normal)
                self._sense = 1.0 if side >= 0.0 else -1.0
                self._direction = self._turn(previous)
            self._origin = position.copy()
            self.legs = 1
        elif float(np.linalg.norm(position - self._origin)) >= self.length:
            # No contact along L: again from the current point (Fig. 2.14).
            self._direction = self._turn(self._direction)
            self._origin = position.copy()
            self.legs += 1
        return self.speed * self._direction

    def _in_plane(self, v: np.ndarray) -> np.ndarray | None:
        w = v - float(v @ self.plane_normal) * self.plane_normal
        norm = float(np.linalg.norm(w))
        return w / norm if norm > 1e-9 else None

    def _turn(self, d: np.ndarray) -> np.ndarray:
        """``d`` turned by θ about the plane normal, in the search's sense."""
        a = self._sense * self.angle
        return math.cos(a) * d + math.sin(a) * np.cross(self.plane_normal, d)
