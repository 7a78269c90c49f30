"""The contact interface of the physics (RR-1003 §2.5-2.9 environments).

A :class:`Contact` is an environment element touching the platform: the
fixed tool point against an object on the platform, a crank, a peg in a hole.
Once per physics step the simulator calls :meth:`Contact.wrench` with the
platform pose and twist; the contact returns the wrench it applies to the
platform and records the ground truth of the step in :attr:`Contact.info`.

Conventions (all SI):

* the pose ``T`` maps platform-frame coordinates to world (base) coordinates;
  the platform centre C is its origin;
* ``twist`` is (v_C, ω) in **world** axes [m/s, rad/s]: the velocity of the
  platform point at C and the angular velocity;
* the returned wrench is (F [N], M [N·m]) applied **to the platform**,
  reduced at C, in world axes.

Contacts are penalty contacts with Coulomb friction in stick and slip
(:mod:`gauche_pin.simulation.friction`). Whatever the motion they:

* never create energy: the normal force is a spring plus a damper that is
  clamped at zero (never pulls), and friction is an elasto-plastic element
  whose slip only dissipates;
* bound penetration: the normal stiffness makes the depth at a force F equal
  to F / k_n (plus the damper's share while moving), reported in
  :attr:`ContactInfo.penetration`;
* report the true contact force and point, for tests and as the emulator's
  ground truth.
"""

from __future__ import annotations

import abc
import dataclasses
import math
from typing import Any

import numpy as np
import pinocchio as pin

from .._checks import as_array, as_scalar
from ..errors import ConfigurationError, NonFiniteError
from ..kinematics._kernels import pose_matrix_fast

__all__ = ["NO_CONTACT", "Contact", "ContactInfo", "check_twist_dt"]


@dataclasses.dataclass(frozen=True)
class ContactInfo:
    """Ground truth of a contact over the last physics step.

    Attributes:
        active: whether anything touched.
        point: (3,) contact point in world coordinates [m] (the force-weighted
            mean when several points touch; NaN when not active).
        force: (3,) total force the environment applies to the platform,
            world axes [N].
        normal: (3,) unit normal of the touched surface pointing towards the
            platform side, i.e. the direction of the normal force on the
            platform, world axes (NaN when not active).
        normal_force: magnitude of the normal component of ``force`` [N].
        tangential_force: magnitude of the tangential component [N].
        penetration: largest penetration depth [m].
        sliding: True when friction is saturated (slip), False when stuck.
        feature: which edge / face / part is touched (``-1``: none); its meaning
            is documented by each contact class.
        mu: friction coefficient of the touched feature.
    """

    active: bool
    point: np.ndarray
    force: np.ndarray
    normal: np.ndarray
    normal_force: float
    tangential_force: float
    penetration: float
    sliding: bool
    feature: int
    mu: float


_NAN3 = np.full(3, np.nan)
_NAN3.setflags(write=False)
_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)

NO_CONTACT = ContactInfo(False, _NAN3, _ZERO3, _NAN3, 0.0, 0.0, 0.0, False, -1, 0.0)
"""The :class:`ContactInfo` of a step without contact."""


class Contact(abc.ABC):
    """An environment element in contact with the platform (see the module doc).

    Subclasses implement :meth:`_wrench` on validated inputs and record their
    ground truth with :meth:`_set_info` (the :class:`ContactInfo` arrays are
    only built when :attr:`info` is read, keeping the physics step lean).
    """

    def __init__(self) -> None:
        self._info: ContactInfo | None = NO_CONTACT
        self._raw: tuple[Any, ...] = ()

    @property
    def info(self) -> ContactInfo:
        """Ground truth of the last physics step."""
        if self._info is None:
            self._info = self._make_info()
        return self._info

    @info.setter
    def info(self, value: ContactInfo) -> None:
        self._info = value

    def _set_info(self, point: tuple[float, float, float], force: tuple[float, float, float],
                  normal: tuple[float, float, float], normal_force: float,
                  tangential_force: float, penetration: float, sliding: bool, feature: int,
                  mu: float) -> None:
        """Record an active contact (floats; arrays are made on demand)."""
        self._raw = (point, force, normal, normal_force, tangential_force, penetration,
                     sliding, feature, mu)
        self._info = None

    def _make_info(self) -> ContactInfo:
        point, force, normal, fn, ft, pen, sliding, feature, mu = self._raw
        return ContactInfo(True, np.array(point, dtype=float), np.array(force, dtype=float),
                           np.array(normal, dtype=float), fn, ft, pen, sliding, feature, mu)

    def wrench(self, T: pin.SE3, twist: np.ndarray, dt: float) -> np.ndarray:
        """Wrench (6,) (F [N], M about C [N·m], world axes) on the platform.

        Called once per physics step, in time order; the contact updates its
        friction state (stick anchors) and :attr:`info`.

        Args:
            T: platform pose (platform frame → world).
            twist: (v_C, ω) of the platform in world axes [m/s, rad/s].
            dt: the physics step [s].

        Raises:
            NonFiniteError, InputShapeError, NotARotationError: bad pose or twist.
            ConfigurationError: dt ≤ 0.
        """
        return self._wrench(pose_matrix_fast(T), check_twist_dt(twist, dt), float(dt))

    @abc.abstractmethod
    def _wrench(self, H: np.ndarray, twist: list[float], dt: float) -> np.ndarray:
        """:meth:`wrench` on validated inputs: H the pose's 4×4 homogeneous
        matrix, ``twist`` six floats (v_C, ω) in world axes, dt > 0 [s]. The
        simulator calls it directly with its own (always valid) state."""

    def reset(self) -> None:
        """Forget the friction state (called when the emulator resets)."""
        self.info = NO_CONTACT

    def potential_energy(self) -> float:
        """Elastic energy stored in the contact springs [J] (normal and
        friction), for energy-balance checks."""
        return 0.0


def check_twist_dt(twist: Any, dt: Any) -> list[float]:
    """Validate the twist (6,) and the step dt > 0 of :meth:`Contact.wrench`
    quickly; return the twist as floats."""
    tw = twist.tolist() if isinstance(twist, np.ndarray) and twist.shape == (6,) else None
    if tw is None:
        tw = as_array(twist, "twist", (6,)).tolist()
    elif not math.isfinite(sum(tw)):
        raise NonFiniteError("twist", twist)
    if not (isinstance(dt, float | int) and math.isfinite(dt) and dt > 0.0):
        x = as_scalar(dt, "dt")
        if not x > 0.0:
            raise ConfigurationError(f"dt = {x!r} s must be > 0", key="dt")
    return tw
