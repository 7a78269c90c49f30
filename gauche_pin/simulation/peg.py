"""Peg-in-hole assembly with 10 µm clearance (RR-1003 §2.9, Figs 2.37-2.43).

The peg is fixed on the platform and inserted horizontally, along the world
x axis (§2.9: "by convention the insertion direction is x"), into a hole
fixed in the world; both a cube (§2.9.1) and a cylinder (§2.9.2) are
assembled with clearances of about 10 µm. The orientations are assumed close
enough for the passive compliance of the platform (its dampers, not this
class) to correct them.

Geometry. The peg's axis is the platform x axis through the platform point
``tip`` (its tip face centre); the peg extends a length ``length`` behind the
tip. Its section is a square of half side ``size`` (``shape="cube"``) or a
disc of radius ``size`` (``shape="cylinder"``). The hole is fixed in the
world: entrance centre ``entrance``, axis +x, a 45° chamfer of ``chamfer`` at
the entrance, a depth ``depth`` (blind hole; None: through hole) and a section
``clearance`` larger than the peg's (half size ``size + clearance/2``).

Contacts. Points sampled on the peg, the rims of ``n_stations`` sections along
the peg (the tip, ..., the rear) with ``n_rim`` points each, plus the tip
face centre, are each a penalty contact against the hole's surfaces. In hole
coordinates (u the depth from the entrance, the lateral offset σ from the
axis along a side's normal for the cube, ρ the radial distance for the
cylinder; H the hole's half size, b the chamfer), a point's depth into the
block next to the opening is the distance to the nearest of three planes:

    p = min(u,  (σ + u − H − b)/√2,  σ − H)     face, chamfer, bore wall

and into a blind hole's bottom ``p = u − depth`` (tip points). Features
(``info.feature``): 0 face, 1 chamfer, 2 bore wall, 3 bottom. Each
(point, side) is a slot with its own normal spring-damper
``F_n = max(0, k p + c ṗ)`` and its own
:class:`~gauche_pin.simulation.friction.BristleFriction` anchor (held in the
world, on the hole). The cube's sides y and z are separate slots, so a peg
edge in a bore corner touches both walls; beyond a corner of the mouth, where
both sides see the face, the face counts twice.

Stiffness. With N slots pressing in one direction the contact stiffness is
N·k; semi-implicit Euler with step dt is stable for N·k < 4m/dt² and
discretely passive (the stepped energy never increases) for N·k < m/dt² with
``damping = k·dt`` (m the platform mass: 3 kg and dt = 1 ms give 3e6 N/m, 15
slots at the default 2e5 N/m; a flat tip on the bottom presses with
``n_rim + 1`` = 9). The bristles' limits are in
:mod:`~gauche_pin.simulation.friction`.

The slots are sampled: a cylinder's rim with ``n_rim`` points sees a lateral
offset e as at least e·cos(π/n_rim) (92 % for 8 points).
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from .._checks import as_array, as_positive, readonly
from ..errors import ConfigurationError
from ..kinematics._kernels import pose_matrix_fast
from .contact import NO_CONTACT, Contact, ContactInfo
from .friction import BristleFriction

__all__ = ["BORE", "BOTTOM", "CHAMFER", "FACE", "PegInHole"]

FACE, CHAMFER, BORE, BOTTOM = 0, 1, 2, 3
"""Feature codes of :attr:`ContactInfo.feature` for the hole's surfaces."""

_SQRT_HALF = math.sqrt(0.5)
_GX = np.array((1.0, _SQRT_HALF, 0.0, 1.0))  # ∇p·x of the face, chamfer, bore, bottom
_GL = np.array((0.0, _SQRT_HALF, 1.0, 0.0))  # ∇p·(lateral unit)


class PegInHole(Contact):
    """A peg on the platform inserted along world x into a fixed hole (§2.9).

    Args:
        entrance: (3,) world position of the hole's entrance centre [m].
        shape: ``"cube"`` (square section) or ``"cylinder"``.
        size: peg half side (cube) or radius (cylinder) [m]; default 1 cm.
        length: peg length behind the tip [m]; default 4 cm.
        tip: (3,) platform-frame position of the peg's tip centre [m]; the
            peg's axis is the platform x axis through it. Default C.
        depth: hole depth [m] (blind hole), or None for a through hole;
            default 2 cm.
        chamfer: size of the 45° entrance chamfer [m], ≥ 0; default 1 mm.
        clearance: hole size minus peg size (side or diameter) [m], ≥ 0;
            default 10 µm (§2.9).
        mu: friction coefficient peg/hole [-], ≥ 0; default 0.2.
        stiffness: normal stiffness per slot [N/m]; default 2e5.
        damping: normal damping per slot [N·s/m]; default 200 (= k × 1 ms).
        k_t: tangential (bristle) stiffness per slot [N/m]; default 5e3.
        c_t: tangential damping per slot [N·s/m]; default 240 (discretely
            passive for a 3 kg platform with up to 24 slots stuck at once, see
            :mod:`~gauche_pin.simulation.friction`).
        n_rim: points per section rim (a multiple of 4 for the cube); default 8.
        n_stations: sampled sections along the peg (tip to rear), ≥ 1; default 3.

    State: one friction anchor per slot and the last step's slot depths;
    :meth:`reset` clears them.
    """

    _info: ContactInfo | None

    def __init__(
        self,
        entrance: Any,
        shape: Literal["cube", "cylinder"] = "cylinder",
        size: float = 0.01,
        length: float = 0.04,
        tip: Any = (0.0, 0.0, 0.0),
        depth: float | None = 0.02,
        chamfer: float = 1e-3,
        clearance: float = 10e-6,
        mu: float = 0.2,
        stiffness: float = 2e5,
        damping: float = 200.0,
        k_t: float = 5e3,
        c_t: float = 240.0,
        n_rim: int = 8,
        n_stations: int = 3,
    ) -> None:
        super().__init__()
        if shape not in ("cube", "cylinder"):
            raise ConfigurationError(f"shape = {shape!r} must be 'cube' or 'cylinder'",
                                     key="shape")
        self.shape = shape
        self.entrance = readonly(as_array(entrance, "entrance", (3,)))
        self.size = as_positive(size, "size")
        self.length = as_positive(length, "length", allow_zero=True)
        self.tip = readonly(as_array(tip, "tip", (3,)))
        self.depth = None if depth is None else as_positive(depth, "depth")
        self.chamfer = as_positive(chamfer, "chamfer", allow_zero=True)
        self.clearance = as_positive(clearance, "clearance", allow_zero=True)
        self.mu = as_positive(mu, "mu", allow_zero=True)
        self.stiffness = as_positive(stiffness, "stiffness")
        self.damping = as_positive(damping, "damping", allow_zero=True)
        for name, value, low in (("n_rim", n_rim, 3), ("n_stations", n_stations, 1)):
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
                raise ConfigurationError(f"{name} = {value!r} must be an integer ≥ {low}",
                                         key=name)
        if shape == "cube" and n_rim % 4:
            raise ConfigurationError(f"n_rim = {n_rim} must be a multiple of 4 for a cube",
                                     key="n_rim")
        self.n_rim, self.n_stations = int(n_rim), int(n_stations)
        self.hole_half_size = self.size + 0.5 * self.clearance
        """Half side or radius of the bore [m]."""

        rim = _rim(shape, self.size, self.n_rim)  # (n_rim, 2) lateral offsets
        lam = (np.linspace(0.0, self.length, self.n_stations) if self.n_stations > 1
               else np.zeros(1))
        pts = [np.column_stack((np.full(self.n_rim, self.tip[0] - s),
                                self.tip[1] + rim[:, 0], self.tip[2] + rim[:, 1])) for s in lam]
        pts.append(self.tip[None, :])
        self.points = readonly(np.vstack(pts))
        """(P, 3) sampled peg points, platform frame [m]: station after station
        from the tip, then the tip centre."""
        P = self.points.shape[0]
        n_side = 2 if shape == "cube" else 1
        tip_rows = np.r_[np.arange(self.n_rim), P - 1]
        n_lat = P * n_side
        # Slots: lateral (point, side) rows first, then the bottom of the tip points.
        slot_points = np.r_[np.repeat(np.arange(P), n_side),
                            tip_rows if self.depth is not None else []].astype(np.intp)
        slot_points.setflags(write=False)
        self.slot_points = slot_points
        """(S,) the sampled point of each slot (the cube's sides y, z interleaved)."""
        S = slot_points.size
        self.friction = BristleFriction(S, as_positive(k_t, "k_t"), as_positive(c_t, "c_t",
                                                                      allow_zero=True))
        self._tip_rows = tip_rows
        self._n_lat = n_lat
        self._rep = np.repeat(np.arange(P), n_side)
        # Lateral unit of each slot: the cube's y and z sides, zero for the bottom.
        self._is_y = np.zeros(S)
        self._is_z = np.zeros(S)
        if shape == "cube":
            self._is_y[0:n_lat:2] = 1.0
            self._is_z[1:n_lat:2] = 1.0
        self._m = np.empty((3, n_lat))  # face, chamfer, bore depths of the lateral slots
        self._p = np.empty(S)
        self._feat = np.full(S, BOTTOM)
        self._sgn = np.zeros(S)
        self._pen = np.zeros(S)
        self._depth_tip = -math.inf

    # ------------------------------------------------------------- state
    def reset(self) -> None:
        super().reset()
        self.friction.reset()
        self._pen[:] = 0.0
        self._depth_tip = -math.inf

    @property
    def insertion_depth(self) -> float:
        """Depth of the peg's tip centre past the hole's entrance plane at the
        last step, along +x [m] (negative before the entrance; −inf before the
        first step)."""
        return self._depth_tip

    @property
    def penetrations(self) -> np.ndarray:
        """(S,) depth of each slot into the hole's block at the last step [m]
        (0 where not touching)."""
        return self._pen.copy()

    @property
    def touching(self) -> np.ndarray:
        """(S,) whether each slot touched at the last step."""
        return self._pen > 0.0

    def potential_energy(self) -> float:
        """Σ ½ k p² over the slots + the bristles' energy [J]."""
        p = self._pen
        return 0.5 * self.stiffness * float(p @ p) + self.friction.energy()

    # ------------------------------------------------------------- physics
    def _depths(self, loc: np.ndarray, p: np.ndarray, feat: np.ndarray, sgn: np.ndarray
                ) -> np.ndarray:
        """Fill the slot depths ``p`` (S,) [m] and features ``feat`` (S,) for
        sampled points at hole coordinates ``loc`` (P, 3) = (u, w); return the
        lateral scale: 1/ρ per point (cylinder) or the side signs ``sgn`` per
        slot (cube)."""
        H, b = self.hole_half_size, self.chamfer
        m, n_lat = self._m, self._n_lat
        u = loc[:, 0]
        if self.shape == "cylinder":
            sig = np.hypot(loc[:, 1], loc[:, 2])
            m[0] = u
            lateral = 1.0 / np.maximum(sig, 1e-300)
        else:
            w = loc[:, 1:]
            sig = np.abs(w).ravel()  # (point, y side), (point, z side), ...
            np.sign(w.ravel(), out=sgn[:n_lat])
            m[0] = u.take(self._rep)
            lateral = sgn
        np.add(sig, m[0], out=m[1])
        m[1] -= H + b
        m[1] *= _SQRT_HALF
        np.subtract(sig, H, out=m[2])
        m.argmin(axis=0, out=feat[:n_lat])
        m.min(axis=0, out=p[:n_lat])
        if self.depth is not None:
            np.subtract(u.take(self._tip_rows), self.depth, out=p[n_lat:])
        return lateral

    def _gradients(self, loc: np.ndarray, lateral: np.ndarray, act: np.ndarray,
                   rows: np.ndarray, feat: np.ndarray) -> np.ndarray:
        """(M, 3) unit gradients ∇p (into the block) of the active slots."""
        g = np.empty((act.size, 3))
        g[:, 0] = _GX.take(feat)
        gl = _GL.take(feat)
        if self.shape == "cylinder":
            gl *= lateral.take(rows)
            g[:, 1] = loc[:, 1].take(rows)
            g[:, 2] = loc[:, 2].take(rows)
            g[:, 1:] *= gl[:, None]
        else:
            gl *= lateral.take(act)
            np.multiply(gl, self._is_y.take(act), out=g[:, 1])
            np.multiply(gl, self._is_z.take(act), out=g[:, 2])
        return g

    def _wrench(self, H: np.ndarray, twist: list[float], dt: float) -> np.ndarray:
        """Wrench (F, M about C) on the platform, world axes [N, N·m]."""
        vx, vy, vz, wx, wy, wz = twist
        Hm = H
        t = Hm[:3, 3]
        arm = self.points @ Hm[:3, :3].T  # C → points, world axes
        loc = arm + (t - self.entrance)  # hole coordinates (u, w)
        self._depth_tip = loc.item(-1, 0)
        if not np.maximum.reduce(loc[:, 0]) > 0.0:  # the whole peg is before the face
            return self._no_contact()
        lateral = self._depths(loc, self._p, self._feat, self._sgn)
        p = self._p
        act = (p > 0.0).nonzero()[0]
        if act.size == 0:
            return self._no_contact()
        rows = self.slot_points.take(act)
        feat = self._feat.take(act)
        g = self._gradients(loc, lateral, act, rows, feat)
        a = arm.take(rows, axis=0)
        pa = p.take(act)
        # Point velocities v + ω × a (world).
        V = a @ np.array(((0.0, wz, -wy), (-wz, 0.0, wx), (wy, -wx, 0.0)))
        V += np.array((vx, vy, vz))
        fn = np.einsum("ij,ij->i", g, V)
        fn *= self.damping
        fn += self.stiffness * pa
        np.maximum(fn, 0.0, out=fn)
        Xa = a + t
        ft, slip = self.friction.update(Xa, V, self.mu * fn, g, act, validate=False)
        ft -= (g.T * fn).T  # force on the peg at each slot (world)
        F = np.add.reduce(ft, 0)
        (_, a01, a02), (a10, _, a12), (a20, a21, _) = (a.T @ ft).tolist()  # Σ a_i f_iᵀ
        np.maximum(p, 0.0, out=self._pen)
        self._last = (Xa, ft, F, fn, g, pa, slip, feat)
        self._info = None
        Fx, Fy, Fz = F.tolist()
        return np.array((Fx, Fy, Fz, a12 - a21, a20 - a02, a01 - a10))

    def slot_depths(self, T: pin.SE3) -> np.ndarray:
        """(S,) depth of each slot into the hole's block at pose T [m] (> 0:
        touching), without touching the contact's state (for an integrator's
        event location)."""
        Hm = pose_matrix_fast(T)
        loc = self.points @ Hm[:3, :3].T + (Hm[:3, 3] - self.entrance)
        S = self.slot_points.size
        p = np.zeros(S)
        self._depths(loc, p, np.full(S, BOTTOM), np.zeros(S))
        return p

    def _make_info(self) -> ContactInfo:
        """Ground truth of the last step (built on first access)."""
        return self._build_info(*self._last)

    def _no_contact(self) -> np.ndarray:
        if self._pen.any() or self.friction.attached.any():
            self.friction.reset()
            self._pen[:] = 0.0
        self.info = NO_CONTACT
        return np.zeros(6)

    def _build_info(self, X: np.ndarray, F_i: np.ndarray, F: np.ndarray, fn: np.ndarray,
                    g: np.ndarray, pa: np.ndarray, slip: np.ndarray, feat: np.ndarray
                    ) -> ContactInfo:
        """The :class:`ContactInfo` of the active slots (world positions X,
        forces F_i on the peg, normal forces fn, gradients g, depths pa): the
        point is the mean of the touching points weighted by their normal
        forces, the normal the direction of the summed normal forces, the
        feature that of the slot pressing hardest."""
        total = float(np.add.reduce(fn))
        point = (fn @ X) / total if total > 0.0 else np.add.reduce(X, 0) / X.shape[0]
        nx, ny, nz = (fn @ g).tolist()
        nn = math.sqrt(nx * nx + ny * ny + nz * nz)
        if nn > 0.0:
            k = int(fn.argmax())
            nx, ny, nz = -nx / nn, -ny / nn, -nz / nn
        else:
            k = int(pa.argmax())
            nx, ny, nz = (-g[k]).tolist()
        Fx, Fy, Fz = F.tolist()
        f_n = Fx * nx + Fy * ny + Fz * nz
        tx, ty, tz = Fx - f_n * nx, Fy - f_n * ny, Fz - f_n * nz
        return ContactInfo(True, point, np.array((Fx, Fy, Fz)), np.array((nx, ny, nz)),
                           abs(f_n), math.sqrt(tx * tx + ty * ty + tz * tz),
                           float(pa.max()), bool(np.count_nonzero(slip)), int(feat[k]), self.mu)


def _rim(shape: str, size: float, n: int) -> np.ndarray:
    """(n, 2) lateral offsets of the rim points of a section [m]."""
    if shape == "cylinder":
        th = np.arange(n) * (2.0 * math.pi / n)
        return size * np.column_stack((np.cos(th), np.sin(th)))
    per = n // 4  # points per side, starting at a corner, counter-clockwise
    s = np.linspace(-size, size, per, endpoint=False)
    sides = [np.column_stack((s, np.full(per, -size))),
             np.column_stack((np.full(per, size), s)),
             np.column_stack((-s, np.full(per, size))),
             np.column_stack((np.full(per, -size), -s))]
    return np.vstack(sides)

