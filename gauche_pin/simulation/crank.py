"""A crank turned by the platform (RR-1003 §2.8, Figs 2.34-2.35).

The platform holds the crank's handle and must turn the crank without
knowing where its centre is (§2.8: contour following along a circle; "in
fact it is the robot that turns around a fixed point").

Model. The handle is a point ``handle`` of the platform frame. The crank
turns about a fixed world axis ``axis`` (unit) through the world point
``centre``, with radius ``radius``. With ρ the handle's distance to the axis,
z its offset along the axis and e_r, e_θ the radial and tangential unit
vectors, the handle is held on the circle by a stiff spring and damper
towards the circle's nearest point, in the radial and axial directions:

    F_c = −k ((ρ − r) e_r + z a) − c (ρ̇ e_r + ż a)                  [N]

Along the circle the handle is free but for the crank's bearing friction: a
Coulomb torque ``friction_torque`` τ_c [N·m] in stick and slip, i.e. a
:class:`~gauche_pin.simulation.friction.BristleFriction` on the arc length
``s = r·θ`` with the limit τ_c / r, plus an optional viscous torque
``viscous``·θ̇. The tangential force on the handle is f·(r/ρ)·e_θ, the exact
gradient of the arc length, so the model stays passive. The crank itself is
massless.

Info: ``point`` the handle (world), ``force`` the force on the platform,
``normal`` the radial direction (±e_r) of the constraint force, ``feature``
0, ``mu`` 0 (the crank's friction is a torque), ``penetration`` the distance
from the handle to the circle. :attr:`Crank.angle` is the crank's rotation
(unwrapped).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._checks import as_array, as_positive, readonly
from ..errors import ConfigurationError, GeometryError
from .contact import Contact
from .friction import BristleFriction

__all__ = ["Crank"]

_MIN_RHO = 1e-3
"""Smallest handle distance to the axis, as a fraction of the radius: nearer,
the crank angle is undefined and :meth:`Crank.wrench` raises."""

_TWO_PI = 2.0 * math.pi


class Crank(Contact):
    """A crank whose handle the platform holds (§2.8; see the module doc).

    Args:
        centre: (3,) a world point of the crank axis [m].
        radius: crank radius r [m], > 0; default 5 cm.
        handle: (3,) handle point in the platform frame [m]; default C.
        axis: (3,) direction of the crank axis, world (normalised) [-]; default +z.
        stiffness: k of the radial/axial constraint spring [N/m]; default 1e5.
        damping: c of the constraint damper [N·s/m]; default 550, about 0.5 ×
            critical for a 3 kg platform.
        friction_torque: Coulomb friction torque τ_c of the bearing [N·m], ≥ 0;
            default 0.1 (2 N at the handle for r = 5 cm).
        viscous: viscous friction torque per angular speed [N·m·s/rad], ≥ 0;
            default 0.
        k_t: stiffness of the stick spring along the arc [N/m]; default 2e4.
        c_t: its damping [N·s/m]; default 490 (critical for 3 kg).

    State: the unwrapped angle and the friction anchor; :meth:`reset` clears them.
    """

    def __init__(
        self,
        centre: Any,
        radius: float = 0.05,
        handle: Any = (0.0, 0.0, 0.0),
        axis: Any = (0.0, 0.0, 1.0),
        stiffness: float = 1e5,
        damping: float = 550.0,
        friction_torque: float = 0.1,
        viscous: float = 0.0,
        k_t: float = 2e4,
        c_t: float = 490.0,
    ) -> None:
        super().__init__()
        self.centre = readonly(as_array(centre, "centre", (3,)))
        self.radius = as_positive(radius, "radius")
        self.handle = readonly(as_array(handle, "handle", (3,)))
        a = as_array(axis, "axis", (3,))
        na = float(np.linalg.norm(a))
        if not na > 1e-9:
            raise ConfigurationError(f"axis has norm {na:.3g}, must exceed 1e-9", key="axis")
        self.axis = readonly(a / na)
        self.stiffness = as_positive(stiffness, "stiffness")
        self.damping = as_positive(damping, "damping", allow_zero=True)
        self.friction_torque = as_positive(friction_torque, "friction_torque", allow_zero=True)
        self.viscous = as_positive(viscous, "viscous", allow_zero=True)
        self.friction = BristleFriction(1, as_positive(k_t, "k_t"), as_positive(c_t, "c_t",
                                                                      allow_zero=True))
        # Orthonormal (e1, e2, axis): the angle is measured from e1 about the axis.
        helper = np.eye(3)[int(np.argmin(np.abs(self.axis)))]
        e1 = helper - (helper @ self.axis) * self.axis
        e1 /= np.linalg.norm(e1)
        self._e1 = tuple(e1.tolist())
        self._e2 = tuple(np.cross(self.axis, e1).tolist())
        self._a = tuple(self.axis.tolist())
        self._c = tuple(self.centre.tolist())
        self._h = tuple(self.handle.tolist())
        self._theta: float | None = None  # unwrapped handle angle [rad]
        self._theta0 = 0.0
        self._u = 0.0

    def reset(self) -> None:
        super().reset()
        self.friction.reset()
        self._theta = None
        self._theta0 = 0.0
        self._u = 0.0

    @property
    def angle(self) -> float:
        """Rotation of the crank since the first step after construction or
        :meth:`reset`, unwrapped, right-handed about the axis [rad] (0 before).

        While the friction sticks the crank stays at its anchor (the handle
        only deflects the stick spring), so this is the anchor's angle; without
        friction it is the handle's angle."""
        if self._theta is None:
            return 0.0
        arc = self.radius * self._theta - float(self.friction.deflections[0, 0])
        return arc / self.radius - self._theta0

    def potential_energy(self) -> float:
        """½ k |distance to the circle|² + the stick spring's energy [J]."""
        return self._u + self.friction.point_energy(0)

    def _wrench(self, H: np.ndarray, twist: list[float], dt: float) -> np.ndarray:
        """Wrench (F, M about C) on the platform, world axes [N, N·m]."""
        (r00, r01, r02, tx), (r10, r11, r12, ty), (r20, r21, r22, tz), _ = H.tolist()
        vx, vy, vz, wx, wy, wz = twist
        hx, hy, hz = self._h
        ax = r00 * hx + r01 * hy + r02 * hz  # C → handle, world axes
        ay = r10 * hx + r11 * hy + r12 * hz
        az = r20 * hx + r21 * hy + r22 * hz
        px, py, pz = tx + ax, ty + ay, tz + az
        cx, cy, cz = self._c
        kx, ky, kz = self._a
        dx, dy, dz = px - cx, py - cy, pz - cz
        z = dx * kx + dy * ky + dz * kz
        qx, qy, qz = dx - z * kx, dy - z * ky, dz - z * kz
        rho = math.sqrt(qx * qx + qy * qy + qz * qz)
        r = self.radius
        if not rho > _MIN_RHO * r:
            raise GeometryError(f"crank handle at {rho:.3g} m from the axis, below "
                                f"{_MIN_RHO:g} × radius = {_MIN_RHO * r:.3g} m: the crank "
                                "angle is undefined")
        erx, ery, erz = qx / rho, qy / rho, qz / rho
        etx, ety, etz = ky * erz - kz * ery, kz * erx - kx * erz, kx * ery - ky * erx
        e1, e2 = self._e1, self._e2
        phi = math.atan2(qx * e2[0] + qy * e2[1] + qz * e2[2],
                         qx * e1[0] + qy * e1[1] + qz * e1[2])
        if self._theta is None:
            self._theta = self._theta0 = phi
        else:
            step = (phi - self._theta + math.pi) % _TWO_PI - math.pi
            self._theta += step
        theta = self._theta
        # Handle velocity (world).
        ux = vx + wy * az - wz * ay
        uy = vy + wz * ax - wx * az
        uz = vz + wx * ay - wy * ax
        rho_dot = erx * ux + ery * uy + erz * uz
        z_dot = kx * ux + ky * uy + kz * uz
        g = r / rho  # d(r θ)/d(handle) = (r/ρ) e_θ
        s_dot = g * (etx * ux + ety * uy + etz * uz)
        k, c = self.stiffness, self.damping
        fr_ = -k * (rho - r) - c * rho_dot  # radial constraint force [N]
        fz = -k * z - c * z_dot  # axial [N]
        f_arc, _, _, sliding = self.friction.update_point(
            0, (r * theta, 0.0, 0.0), (s_dot, 0.0, 0.0), self.friction_torque / r)
        f_arc -= self.viscous / (r * r) * s_dot
        ft = g * f_arc
        Fx = fr_ * erx + fz * kx + ft * etx
        Fy = fr_ * ery + fz * ky + ft * ety
        Fz = fr_ * erz + fz * kz + ft * etz
        self._u = 0.5 * k * ((rho - r) ** 2 + z * z)
        sign = 1.0 if fr_ > 0.0 else -1.0
        nx, ny, nz = sign * erx, sign * ery, sign * erz
        fn = Fx * nx + Fy * ny + Fz * nz
        tx_, ty_, tz_ = Fx - fn * nx, Fy - fn * ny, Fz - fn * nz
        self._set_info((px, py, pz), (Fx, Fy, Fz), (nx, ny, nz), abs(fn),
                       math.sqrt(tx_ * tx_ + ty_ * ty_ + tz_ * tz_),
                       math.sqrt((rho - r) ** 2 + z * z), sliding, 0, 0.0)
        return np.array((Fx, Fy, Fz, ay * Fz - az * Fy, az * Fx - ax * Fz, ax * Fy - ay * Fx))
