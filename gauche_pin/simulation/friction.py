"""Coulomb friction in stick and slip: the elasto-plastic "bristle" (RR-1003 §2.5-2.9).

Each contact point carries a tangential spring of stiffness ``k_t`` [N/m] and
a damper ``c_t`` [N·s/m] between the point and an *anchor*: the material
point of the other body where the contact stuck. The anchor is stored in the
frame of the body it belongs to, so that it moves with that body. Every
physics step, for a point in contact with the friction limit L = μ·F_n [N]:

* the trial deflection is the current position minus the anchor, projected
  on the tangent plane: ``s = P_t (x − a)``, and the trial force
  ``G = k_t s + c_t ṡ`` (ṡ the tangential relative velocity);
* **stick** when ``|G| ≤ L``: the force on the point is ``−G``;
* **slip** when ``|G| > L``: the force is ``−L·G/|G|`` (magnitude exactly
  μ·F_n). When the spring alone exceeds the limit (``k_t|s| > L``) the anchor
  is moved so that the spring carries the whole force: ``s ← (L/k_t)·G/|G|``
  and the damper drops out. When only the damper pushed it over the limit the
  anchor stays;
* when ``L = 0`` (no normal force) the anchor is released and the next
  contact re-anchors at its first point;
* **static friction** (one slot, :meth:`BristleFriction.update_point`'s
  ``static_limit``): a stuck slot holds up to μ_s·F_n > μ·F_n, then slips
  at μ·F_n until its force falls back to μ·F_n, when it sticks again. With a
  compliance in the loop this is stick-slip at low speed.

Energy (the element never creates it). The stored energy is
``U = Σ ½ k_t |s|²`` [J] (:meth:`BristleFriction.energy`). While stuck the
element is a spring, which gives back exactly what it stored, in parallel
with a damper, which only takes: ``P + dU/dt = −c_t|ṡ|² ≤ 0`` (P the power
of the friction force on the point). An anchor only ever moves towards the
point: it moves only when ``k_t|s| > L`` and then leaves ``|s| = L/k_t``,
less than the trial ``|s|``, so each move lowers U, and a release sets it to
0; what leaves U this way is the work of slip, dissipated. In slip caused by
the damper alone the anchor is held and the force is the spring plus the
excess ``E = k_t s − L·Ĝ``, which satisfies
``E·ṡ ≤ (k_t|s| − L)(|G| − k_t|s|)/c_t ≤ 0``: a capped, still dissipative
damper. Hence ``P + dU/dt ≤ 0`` in continuous time.

Time stepping. With semi-implicit Euler (v += dt·F/m, then x += dt·v) on a
body of mass m, the discrete energy is non-increasing too when the damper
covers the spring's one-step overshoot: for N slots stuck in parallel
``N·c_t²·dt/m − 2·c_t + k_t·dt < 0`` (so ``N·c_t·dt/m < 2``, the explicit
damper's own stability limit), and for a slip that turns to stick
``c_t + k_t·dt ≥ 2√(k_t·m)``. For m = 3 kg and dt = 1 ms: k_t = 2e4 N/m
with c_t = 490 N·s/m (N ≤ 12), or k_t = 5e3 N/m with c_t = 240 N·s/m
(N ≤ 24). ``tests/test_contacts.py`` checks it to round-off.

The element is vectorised over N slots (:meth:`BristleFriction.update`) and has
a float fast path for one slot (:meth:`BristleFriction.update_point`) for the
single-point contacts; both apply the same law.
"""

from __future__ import annotations

import math

import numpy as np

from .._checks import as_positive
from ..errors import ConfigurationError, InputShapeError, NonFiniteError

__all__ = ["BristleFriction"]


class BristleFriction:
    """Elasto-plastic Coulomb friction for N contact slots (see the module doc).

    Args:
        n_points: number of slots N (contact points) [-], ≥ 1.
        k_t: tangential (bristle) stiffness per slot [N/m], > 0.
        c_t: tangential damping per slot [N·s/m], ≥ 0.

    Attributes:
        n_points: N.
        k_t: [N/m].
        c_t: [N·s/m].
    """

    def __init__(self, n_points: int = 1, k_t: float = 2e4, c_t: float = 0.0) -> None:
        if isinstance(n_points, bool) or not isinstance(n_points, int | np.integer):
            raise ConfigurationError(f"n_points = {n_points!r} must be an integer ≥ 1",
                                     key="n_points")
        if n_points < 1:
            raise ConfigurationError(f"n_points = {n_points} must be ≥ 1", key="n_points")
        self.n_points = int(n_points)
        self.k_t = as_positive(k_t, "k_t")
        self.c_t = as_positive(c_t, "c_t", allow_zero=True)
        # One row per slot: anchor (3) then the deflection s after the last update (3) [m].
        self._state = np.zeros((self.n_points, 6))
        self._anchor = self._state[:, :3]
        self._s = self._state[:, 3:]
        self._attached = np.zeros(self.n_points, dtype=bool)
        self._slipping = [False] * self.n_points  # slipped on the last update (update_point)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Release every anchor (stored energy 0)."""
        self._attached[:] = False
        self._s[:] = 0.0
        self._slipping = [False] * self.n_points

    @property
    def attached(self) -> np.ndarray:
        """(N,) whether each slot holds an anchor (a copy)."""
        return self._attached.copy()

    @property
    def anchors(self) -> np.ndarray:
        """(N, 3) anchors in the caller's body frame [m], NaN where released (a copy)."""
        a = self._anchor.copy()
        a[~self._attached] = np.nan
        return a

    @property
    def deflections(self) -> np.ndarray:
        """(N, 3) tangential spring deflections s after the last update [m] (a copy)."""
        return self._s.copy()

    def energy(self) -> float:
        """Elastic energy stored in the bristle springs, Σ ½ k_t |s|² [J]."""
        s = self._s
        return 0.5 * self.k_t * float(np.einsum("ij,ij->", s, s))

    # ------------------------------------------------------------ vectorised
    def update(
        self,
        position: np.ndarray,
        velocity: np.ndarray,
        limit: np.ndarray,
        normal: np.ndarray | None = None,
        index: np.ndarray | None = None,
        validate: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Advance the slots one step and return their friction forces.

        Args:
            position: (M, 3) current positions of the contact points in the
                anchors' frame [m].
            velocity: (M, 3) their velocities relative to the anchors' body, same
                frame [m/s].
            limit: (M,) friction limits μ·F_n [N], ≥ 0; 0 releases the slot.
            normal: (M, 3) unit contact normals (the component along them is
                removed), or None for no projection.
            index: (M,) the slots these rows belong to; every other slot is
                released. None means all N slots in order (M = N).
            validate: check shapes and values (the contacts pass False on
                inputs they built themselves).

        Returns:
            (force (M, 3) on the points [N], sliding (M,) bool).
        """
        if not validate:
            return self._law(np.arange(self.n_points) if index is None else index,
                             position, velocity, limit, normal, index is not None)
        x = np.asarray(position, dtype=float)
        v = np.asarray(velocity, dtype=float)
        L = np.asarray(limit, dtype=float)
        m = x.shape[0] if x.ndim == 2 else -1
        if x.ndim != 2 or x.shape[1] != 3 or v.shape != x.shape or L.shape != (m,):
            raise InputShapeError("position/velocity/limit", x.shape, "(M, 3), (M, 3), (M,)")
        if normal is not None:
            normal = np.asarray(normal, dtype=float)
            if normal.shape != x.shape:
                raise InputShapeError("normal", normal.shape, f"({m}, 3)")
        if index is None:
            if m != self.n_points:
                raise InputShapeError("position", x.shape, f"({self.n_points}, 3)")
            idx = np.arange(m)
        else:
            idx = np.asarray(index, dtype=np.intp)
            if idx.shape != (m,):
                raise InputShapeError("index", idx.shape, f"({m},)")
            if m and (idx.min() < 0 or idx.max() >= self.n_points or np.unique(idx).size < m):
                raise ConfigurationError(f"index must hold distinct slots in [0, "
                                         f"{self.n_points}), got {idx.tolist()}", key="index")
        check = x.sum() + v.sum() + L.sum() + (0.0 if normal is None else normal.sum())
        if not math.isfinite(check):
            raise NonFiniteError("friction inputs", (x, v, L, normal))
        if (L < 0.0).any():
            raise ConfigurationError(f"friction limit must be ≥ 0 N, got min {L.min():.6g} N",
                                     key="limit")
        return self._law(idx, x, v, L, normal, index is not None)

    def _law(self, idx: np.ndarray, x: np.ndarray, v: np.ndarray, L: np.ndarray,
             n: np.ndarray | None, release_others: bool) -> tuple[np.ndarray, np.ndarray]:
        """The stick/slip law on validated rows (see the module doc). Written
        for few numpy calls: the contacts call it every physics step."""
        k, c = self.k_t, self.c_t
        m = idx.size
        att = self._attached.take(idx)
        state = self._state.take(idx, axis=0)  # (anchor, old s) rows
        if release_others:
            self._attached[:] = False
            self._s[:] = 0.0
        anchor = state[:, :3]
        if np.count_nonzero(att) < m:
            fresh = ~att
            anchor[fresh] = x[fresh]
        Y = np.empty((2, m, 3))  # trial deflection s and slip velocity, then projected
        np.subtract(x, anchor, out=Y[0])
        Y[1] = v
        if n is not None:
            d = np.einsum("kij,ij->ki", Y, n)
            Y -= d[:, :, None] * n
        s = Y[0]
        G = Y[1] * c
        G += k * s
        g2 = np.einsum("ij,ij->i", G, G)
        L2 = L * L
        slip = g2 > L2
        force = np.negative(G, out=G)
        if np.count_nonzero(slip):
            g2 += 1e-300  # no 0/0: where |G| = 0 there is no slip
            r = np.minimum(L / np.sqrt(g2), 1.0)
            force = (force.T * r).T
            # The anchor moves only when the spring alone exceeds the limit; it
            # then carries the whole force −L·G/|G|.
            move = np.einsum("ij,ij->i", s, s)
            move *= k * k
            move = (move > L2) & slip
            s = np.where(move[:, None], force * (-1.0 / k), s)
        on = L > 0.0
        if np.count_nonzero(on) < m:
            off = ~on
            force[off] = 0.0
            s[off] = 0.0
            slip &= on
        np.subtract(x, s, out=anchor)
        state[:, 3:] = s
        self._state[idx] = state
        self._attached[idx] = on
        return force, slip

    # ------------------------------------------------------------- one slot
    def update_point(
        self,
        i: int,
        position: tuple[float, float, float],
        velocity: tuple[float, float, float],
        limit: float,
        normal: tuple[float, float, float] | None = None,
        rebase: tuple[float, float, float] | None = None,
        static_limit: float | None = None,
    ) -> tuple[float, float, float, bool]:
        """Float fast path of :meth:`update` for slot ``i`` alone (the other
        slots are untouched). Inputs are trusted (validated by the caller).

        Args:
            i: the slot.
            position, velocity, limit, normal: as one row of :meth:`update`;
                ``limit`` is the kinetic limit μ·F_n [N].
            rebase: if given, the anchor is then moved so that the deflection
                is kept relative to this new contact position [m] (the contact
                point migrated over the other body without slipping, e.g. a
                tool rolling round a corner).
            static_limit: μ_s·F_n ≥ ``limit`` [N]: a stuck slot holds until
                its force exceeds this, then slips at ``limit`` and sticks
                again once its force falls to ``limit`` (stick-slip). None:
                ``limit`` (one coefficient). Passive too: a break moves the
                anchor towards the point, from |s| ≤ μ_s·F_n/k_t to
                μ·F_n/k_t.

        Returns:
            (F_x, F_y, F_z) force on the point [N] and whether it slides.
        """
        state = self._state
        if limit <= 0.0:
            if self._attached[i]:
                self._attached[i] = False
                state[i] = 0.0
            self._slipping[i] = False
            return 0.0, 0.0, 0.0, False
        x0, x1, x2 = position
        if self._attached[i]:
            a0, a1, a2, _, _, _ = state[i].tolist()
            s0, s1, s2 = x0 - a0, x1 - a1, x2 - a2
        else:
            s0 = s1 = s2 = 0.0
            self._attached[i] = True
        v0, v1, v2 = velocity
        if normal is not None:
            n0, n1, n2 = normal
            d = s0 * n0 + s1 * n1 + s2 * n2
            s0, s1, s2 = s0 - d * n0, s1 - d * n1, s2 - d * n2
            d = v0 * n0 + v1 * n1 + v2 * n2
            v0, v1, v2 = v0 - d * n0, v1 - d * n1, v2 - d * n2
        k, c = self.k_t, self.c_t
        g0, g1, g2 = k * s0 + c * v0, k * s1 + c * v1, k * s2 + c * v2
        g = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
        hold = limit if static_limit is None or self._slipping[i] else static_limit
        if g <= hold:
            f0, f1, f2, slip = -g0, -g1, -g2, False
        else:
            r = limit / g
            f0, f1, f2, slip = -g0 * r, -g1 * r, -g2 * r, True
            if k * math.sqrt(s0 * s0 + s1 * s1 + s2 * s2) > limit:
                s0, s1, s2 = -f0 / k, -f1 / k, -f2 / k
        if rebase is not None:
            x0, x1, x2 = rebase
        state[i] = (x0 - s0, x1 - s1, x2 - s2, s0, s1, s2)
        self._slipping[i] = slip
        return f0, f1, f2, slip

    def point_energy(self, i: int) -> float:
        """Elastic energy stored in slot ``i`` [J]."""
        _, _, _, s0, s1, s2 = self._state[i].tolist()
        return 0.5 * self.k_t * (s0 * s0 + s1 * s1 + s2 * s2)
