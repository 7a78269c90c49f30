"""A fixed tool point against a planar object on the platform (RR-1003 §2.5-2.7).

In the contour-following experiments of §2.5 a grinder tip is fixed in space
and the manipulator moves an object fixed on its platform so that the tip
sweeps the object's contour: a contactor coil, a wooden block and a flat
spanner (§2.5.1). The tool holder is rather compliant (§2.5.1), and the
friction differs from edge to edge (§2.5, §2.7: a magnet on the coil, a
sawn face on the block, a coil face with almost no friction).

Model. The object is an :class:`Outline`, a simple polygon in the platform
x-y plane extruded over a z band of the platform frame (a right prism); the
tool is a sphere of radius ``r_tool`` whose centre is fixed in the world.
With d the distance from the tool centre to the prism (negative when the
centre is inside), the penetration is ``pen = r_tool − d``; the normal points
from the nearest prism point towards the tool centre, which rounds the
polygon's convex corners and the prism's rims naturally. The normal force is
``F_n = max(0, k_n·pen + c_n·d(pen)/dt)`` (a spring and a damper that never
pulls) and friction is a :class:`~gauche_pin.simulation.friction.BristleFriction`
with the touched feature's μ. Round a corner μ blends the two edges' values
with the normal's angle, and round a rim the edge's and the cap's, so that it
changes continuously with the contact normal (a jump would let the stick
spring, loaded under the low limit, release energy under the high one).
The friction acts between the object's anchor and the tool's material point
at the contact (stuck on at the previous step), so its force and moment are
those at the contact point.

Signs. The tool pushes the object away from itself, so the force on the
**platform** is along **−n** (n from the object towards the tool):
``info.normal`` is that direction (−n, in world axes), ``info.force`` the
total force on the platform, ``info.point`` the nearest point of the object
boundary (world) and the wrench's moment is ``(info.point − C) × info.force``.

Features (``info.feature``): ``0 … n−1`` the side face of edge i (from vertex
i to i+1), including its rims; ``n`` the top face (z = z_max) and ``n + 1``
the bottom face (z = z_min), both with ``Outline.mu_cap``.

A point in a re-entrant corner touches both walls; this model pushes it off
the nearest one only (the penalty is the distance to the whole outline,
which stays a potential, so the model remains passive).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin

from .._checks import as_array, as_positive, readonly
from ..errors import ConfigurationError
from ..kinematics._kernels import pose_matrix_fast
from .contact import NO_CONTACT, Contact
from .friction import BristleFriction
from .outline import Closest, Outline, PrismPoint, contactor_coil, flat_spanner, wooden_block
from .surface import Surface

__all__ = [
    "Closest",
    "Outline",
    "PlanarObjectContact",
    "PrismPoint",
    "contactor_coil",
    "flat_spanner",
    "wooden_block",
]


class PlanarObjectContact(Contact):
    """The fixed spherical tool against an :class:`Outline` on the platform (§2.5).

    Args:
        outline: the object (platform frame).
        tool_position: (3,) world position of the tool-sphere centre [m].
        r_tool: tool (grinder tip) radius [m], default 2 mm.
        k_n: normal stiffness [N/m]; default 2e4, the compliant tool holder of
            §2.5.1 (5 N ↔ 0.25 mm).
        c_n: normal damping [N·s/m]; default 343 = 0.7 × critical for a 3 kg
            platform, 2·0.7·√(k_n·3 kg).
        k_t: tangential (bristle) stiffness [N/m], default 2e4.
        c_t: tangential damping [N·s/m]; default 490 = critical for 3 kg,
            2√(k_t·3 kg), which keeps the stepped slip/stick discretely passive.
        surface: the object's imperfections (a
            :class:`~gauche_pin.simulation.surface.Surface` of ``outline``:
            texture, friction map, static friction, magnets); None, or one
            with none, is the ideal outline (the same arithmetic as without).

    The sign conventions and features are in the module doc. State: the
    friction anchor and the tool's contact point; :meth:`reset` clears them.
    """

    def __init__(
        self,
        outline: Outline,
        tool_position: Any,
        r_tool: float = 2e-3,
        k_n: float = 2e4,
        c_n: float = 343.0,
        k_t: float = 2e4,
        c_t: float = 490.0,
        surface: Surface | None = None,
    ) -> None:
        super().__init__()
        if not isinstance(outline, Outline):
            raise ConfigurationError(f"outline must be an Outline, got {type(outline).__name__}",
                                     key="outline")
        if surface is not None and (not isinstance(surface, Surface)
                                    or surface.outline is not outline):
            raise ConfigurationError("surface must be a Surface of this outline",
                                     key="surface")
        self.outline = outline
        self.surface = None if surface is None or surface.params.is_ideal else surface
        self.tool_position = readonly(as_array(tool_position, "tool_position", (3,)))
        self.r_tool = as_positive(r_tool, "r_tool")
        self.k_n = as_positive(k_n, "k_n")
        self.c_n = as_positive(c_n, "c_n", allow_zero=True)
        self.friction = BristleFriction(1, as_positive(k_t, "k_t"), as_positive(c_t, "c_t",
                                                                      allow_zero=True))
        self._tool = tuple(self.tool_position.tolist())
        # How far beyond the ideal outline's box the tool may still feel the
        # object: its radius, the texture's height, a magnet's reach.
        reach = self.r_tool
        if self.surface is not None:
            reach += float(np.abs(self.surface.height).max())
            if self.surface.has_magnets:
                reach += 10.0 * self.surface.params.magnet_range
        self._reach = reach
        self._static = 1.0 if self.surface is None else self.surface.params.static_ratio
        self._b: tuple[float, float, float] | None = None  # tool point stuck on, world [m]
        self._pen = 0.0

    def reset(self) -> None:
        super().reset()
        self.friction.reset()
        self._b = None
        self._pen = 0.0

    def potential_energy(self) -> float:
        """½ k_n pen² + the bristle's ½ k_t |s|² [J]."""
        return 0.5 * self.k_n * self._pen * self._pen + self.friction.point_energy(0)

    def penetration_at(self, T: pin.SE3) -> float:
        """Penetration [m] the tool would have at pose T (≤ 0: apart), without
        touching the contact's state (for an integrator's event location)."""
        (r00, r01, r02, tx), (r10, r11, r12, ty), (r20, r21, r22, tz), _ = \
            pose_matrix_fast(T).tolist()
        dx, dy, dz = (p - q for p, q in zip(self._tool, (tx, ty, tz), strict=True))
        shape = self.outline if self.surface is None else self.surface
        d = shape._prism(r00 * dx + r10 * dy + r20 * dz, r01 * dx + r11 * dy + r21 * dz,
                         r02 * dx + r12 * dy + r22 * dz)[0]
        return self.r_tool - d

    def _no_contact(self) -> np.ndarray:
        if self._b is not None:
            self.friction.update_point(0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
            self._b = None
        self._pen = 0.0
        self.info = NO_CONTACT
        return np.zeros(6)

    def _wrench(self, H: np.ndarray, twist: list[float], dt: float) -> np.ndarray:
        """Wrench (F, M about C) on the platform, world axes [N, N·m]."""
        (r00, r01, r02, tx), (r10, r11, r12, ty), (r20, r21, r22, tz), _ = H.tolist()
        vx, vy, vz, wx, wy, wz = twist
        ol = self.outline
        r = self.r_tool
        px, py, pz = self._tool
        dx, dy, dz = px - tx, py - ty, pz - tz
        X = r00 * dx + r10 * dy + r20 * dz  # tool centre, platform frame [m]
        Y = r01 * dx + r11 * dy + r21 * dz
        Z = r02 * dx + r12 * dy + r22 * dz
        xmin, xmax, ymin, ymax = ol._bbox
        m = self._reach
        if (X < xmin - m or X > xmax + m or Y < ymin - m or Y > ymax + m
                or Z < ol.z_min - m or Z > ol.z_max + m):
            return self._no_contact()
        surface = self.surface
        if surface is None:
            d, nx, ny, nz, Qx, Qy, Qz, feature, mu = ol._prism(X, Y, Z)
            pull = 0.0
        else:
            d, nx, ny, nz, Qx, Qy, Qz, feature, mu = surface._prism(X, Y, Z)
            pull = surface.magnet_pull(feature, d - r)
        pen = r - d
        if pen <= 0.0:
            if pull == 0.0:
                return self._no_contact()
            return self._pull_only(H, pull, nx, ny, nz, Qx, Qy, Qz)
        # World normal (object → tool) and contact point.
        Nx = r00 * nx + r01 * ny + r02 * nz
        Ny = r10 * nx + r11 * ny + r12 * nz
        Nz = r20 * nx + r21 * ny + r22 * nz
        ax, ay, az = r00 * Qx + r01 * Qy + r02 * Qz, r10 * Qx + r11 * Qy + r12 * Qz, \
            r20 * Qx + r21 * Qy + r22 * Qz  # C → contact point, world axes
        cx, cy, cz = tx + ax, ty + ay, tz + az
        # Velocity of the object's material point at the contact, world.
        ux = vx + wy * az - wz * ay
        uy = vy + wz * ax - wx * az
        uz = vz + wx * ay - wy * ax
        pen_rate = Nx * ux + Ny * uy + Nz * uz  # d(pen)/dt [m/s]
        fn = self.k_n * pen + self.c_n * pen_rate
        if fn < 0.0:
            fn = 0.0
        # Friction: the tool's material point b (stuck on at the last step)
        # seen from the object, against the object's anchor (platform frame).
        bx, by, bz = self._b if self._b is not None else (cx, cy, cz)
        ex, ey, ez = bx - tx, by - ty, bz - tz
        pos = (r00 * ex + r10 * ey + r20 * ez, r01 * ex + r11 * ey + r21 * ez,
               r02 * ex + r12 * ey + r22 * ez)
        vel = (-(r00 * ux + r10 * uy + r20 * uz), -(r01 * ux + r11 * uy + r21 * uz),
               -(r02 * ux + r12 * uy + r22 * uz))  # tool relative to object, platform
        static = None if self._static == 1.0 else self._static * mu * fn
        f0, f1, f2, sliding = self.friction.update_point(0, pos, vel, mu * fn, (nx, ny, nz),
                                                         (Qx, Qy, Qz), static)
        self._b = (cx, cy, cz) if fn > 0.0 else None
        # Force on the platform: −fn·N (the tool pushes the object away) minus
        # the friction on the tool, rotated to world.
        # A magnet pulls the object towards the tool (+N).
        Fx = (pull - fn) * Nx - (r00 * f0 + r01 * f1 + r02 * f2)
        Fy = (pull - fn) * Ny - (r10 * f0 + r11 * f1 + r12 * f2)
        Fz = (pull - fn) * Nz - (r20 * f0 + r21 * f1 + r22 * f2)
        self._pen = pen
        self._set_info((cx, cy, cz), (Fx, Fy, Fz), (-Nx, -Ny, -Nz), fn,
                       math.sqrt(f0 * f0 + f1 * f1 + f2 * f2), pen, sliding, feature, mu)
        return np.array((Fx, Fy, Fz, ay * Fz - az * Fy, az * Fx - ax * Fz, ax * Fy - ay * Fx))


    def _pull_only(self, H: np.ndarray, pull: float, nx: float, ny: float, nz: float,
                   Qx: float, Qy: float, Qz: float) -> np.ndarray:
        """The wrench of a magnet's pull across a gap: no contact (the info
        says so, and the friction is released), a force ``pull`` [N] on the
        object towards the tool at the nearest surface point."""
        self._no_contact()
        (r00, r01, r02, _), (r10, r11, r12, _), (r20, r21, r22, _), _ = H.tolist()
        Nx = r00 * nx + r01 * ny + r02 * nz
        Ny = r10 * nx + r11 * ny + r12 * nz
        Nz = r20 * nx + r21 * ny + r22 * nz
        ax, ay, az = r00 * Qx + r01 * Qy + r02 * Qz, r10 * Qx + r11 * Qy + r12 * Qz, \
            r20 * Qx + r21 * Qy + r22 * Qz
        Fx, Fy, Fz = pull * Nx, pull * Ny, pull * Nz
        return np.array((Fx, Fy, Fz, ay * Fz - az * Fy, az * Fx - ax * Fz, ax * Fy - ay * Fx))
