"""Planar objects: outlines extruded over a thickness (RR-1003 §2.5-2.7).

An :class:`Outline` is a simple counter-clockwise polygon in the platform x-y
plane extruded over a z band of the platform frame, with a friction
coefficient per edge; it answers nearest-point and signed-distance queries
(vectorised over the edges, or a plain loop for a few edges). The three
objects of the report's contour-following experiments (§2.5.1) are given
with plausible dimensions, since the report gives none.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import numpy as np

from .._checks import as_array, as_scalar, readonly
from ..errors import ConfigurationError, GeometryError

__all__ = ["OUTLINES", "Closest", "Outline", "PrismPoint", "contactor_coil", "flat_spanner",
           "wooden_block"]

_TINY = 1e-12  # [m] below this the direction to the nearest point is the feature's normal


class Closest(NamedTuple):
    """Nearest boundary point of an :class:`Outline` to a 2-D point.

    Attributes:
        distance: signed distance [m], positive outside, negative inside.
        point: (2,) nearest boundary point, platform frame [m].
        edge: index of the edge holding it.
        vertex: index of the vertex when the nearest point is a vertex, else -1.
        normal: (2,) outward unit normal there: the direction from the nearest
            point to the query point outside, the opposite inside.
        mu: friction coefficient there (blended between the edges at a vertex).
    """

    distance: float
    point: np.ndarray
    edge: int
    vertex: int
    normal: np.ndarray
    mu: float


class PrismPoint(NamedTuple):
    """Nearest surface point of the extruded :class:`Outline` to a 3-D point.

    Attributes:
        distance: signed distance [m], negative inside.
        normal: (3,) outward unit normal, from the nearest point towards the
            query point (platform frame).
        point: (3,) nearest surface point, platform frame [m].
        feature: edge i (its side face and rims), or :attr:`Outline.top_feature`
            (the top face; + 1 the bottom face).
        mu: friction coefficient there (blended at corners and rims).
    """

    distance: float
    normal: np.ndarray
    point: np.ndarray
    feature: int
    mu: float


@dataclasses.dataclass(frozen=True, eq=False)
class Outline:
    """A planar object: a simple polygon extruded over a z band (platform frame).

    Args:
        vertices: (n, 2) polygon vertices in the platform x-y plane [m],
            counter-clockwise, n ≥ 3, no self-intersection, positive area.
        z_min, z_max: the object's thickness band along the platform z axis [m].
        mu: friction coefficient of each edge (edge i from vertex i to i+1),
            (n,) or one value for all [-], ≥ 0.
        mu_cap: friction coefficient of the top and bottom faces [-], ≥ 0.
        name: a label.

    Raises:
        InputShapeError, NonFiniteError: malformed arrays.
        GeometryError: fewer than 3 vertices, a zero-length edge, clockwise
            order or zero area, self-intersection, z_max ≤ z_min.
        ConfigurationError: a negative friction coefficient.
    """

    vertices: np.ndarray
    z_min: float = 0.0
    z_max: float = 0.02
    mu: Any = 0.15
    mu_cap: float = 0.3
    name: str = ""
    _A: np.ndarray = dataclasses.field(init=False, repr=False)
    _E: np.ndarray = dataclasses.field(init=False, repr=False)
    _cE: np.ndarray = dataclasses.field(init=False, repr=False)
    _il2: np.ndarray = dataclasses.field(init=False, repr=False)
    _edges_py: tuple[tuple[tuple[float, float], tuple[float, float], float], ...] = \
        dataclasses.field(init=False, repr=False)
    _edge_n: tuple[tuple[float, float], ...] = dataclasses.field(init=False, repr=False)
    _vertex_n: tuple[tuple[float, float], ...] = dataclasses.field(init=False, repr=False)
    _mu: tuple[float, ...] = dataclasses.field(init=False, repr=False)
    _bbox: tuple[float, float, float, float] = dataclasses.field(init=False, repr=False)

    def __post_init__(self) -> None:
        V = as_array(self.vertices, "vertices", (None, 2))
        n = V.shape[0]
        if n < 3:
            raise GeometryError(f"outline {self.name!r}: {n} vertices, at least 3 are needed")
        z_min = as_scalar(self.z_min, "z_min")
        z_max = as_scalar(self.z_max, "z_max")
        if not z_max > z_min:
            raise GeometryError(f"outline {self.name!r}: z_max = {z_max:.6g} m must exceed "
                                f"z_min = {z_min:.6g} m")
        if np.ndim(self.mu) == 0:
            mu = np.full(n, as_scalar(self.mu, "mu"))
        else:
            mu = as_array(self.mu, "mu", (n,))
        if (mu < 0.0).any():
            i = int(np.argmin(mu))
            raise ConfigurationError(f"mu[{i}] = {mu[i]:.6g} must be ≥ 0", key="mu")
        mu_cap = as_scalar(self.mu_cap, "mu_cap")
        if mu_cap < 0.0:
            raise ConfigurationError(f"mu_cap = {mu_cap:.6g} must be ≥ 0", key="mu_cap")
        _check_simple_polygon(V, self.name)

        E = np.roll(V, -1, axis=0) - V
        length = np.hypot(E[:, 0], E[:, 1])
        edge_n = np.column_stack((E[:, 1], -E[:, 0])) / length[:, None]  # outward for CCW
        vn = edge_n + np.roll(edge_n, 1, axis=0)  # vertex i: edges i-1 and i
        vn /= np.hypot(vn[:, 0], vn[:, 1])[:, None]
        A = V[:, 0] + 1j * V[:, 1]
        Ec = E[:, 0] + 1j * E[:, 1]
        for name, value in (
            ("vertices", readonly(V)), ("z_min", z_min), ("z_max", z_max), ("mu", readonly(mu)),
            ("mu_cap", mu_cap), ("_A", A), ("_E", Ec), ("_cE", np.conj(Ec)),
            ("_il2", 1.0 / length**2),
            ("_edges_py", tuple(((float(a.real), float(a.imag)), (float(e.real), float(e.imag)),
                                 float(il)) for a, e, il in zip(A, Ec, 1.0 / length**2,
                                                                strict=True))),
            ("_edge_n", tuple(map(tuple, edge_n.tolist()))),
            ("_vertex_n", tuple(map(tuple, vn.tolist()))),
            ("_mu", tuple(mu.tolist())),
            ("_bbox", (float(V[:, 0].min()), float(V[:, 0].max()),
                       float(V[:, 1].min()), float(V[:, 1].max()))),
        ):
            object.__setattr__(self, name, value)
        for arr in (A, Ec, self._cE, self._il2):
            arr.setflags(write=False)

    # ------------------------------------------------------------ geometry
    @property
    def n_edges(self) -> int:
        """Number of edges n (= vertices)."""
        return len(self._mu)

    @property
    def edge_normals(self) -> np.ndarray:
        """(n, 2) outward unit normals of the edges."""
        return np.array(self._edge_n)

    @property
    def edge_lengths(self) -> np.ndarray:
        """(n,) edge lengths [m]."""
        return np.abs(self._E)

    @property
    def perimeter(self) -> float:
        """Length of the outline [m]."""
        return float(np.abs(self._E).sum())

    @property
    def area(self) -> float:
        """Enclosed area [m²] (positive: counter-clockwise)."""
        return _area(self.vertices)

    @property
    def top_feature(self) -> int:
        """Feature index of the top face (z = z_max); the bottom face is this + 1."""
        return self.n_edges

    def feature_mu(self, feature: int) -> float:
        """Friction coefficient of a feature (edge index, top or bottom face)."""
        return self._mu[feature] if feature < self.n_edges else self.mu_cap

    def closest(self, point: Any) -> Closest:
        """Signed distance and nearest boundary point of a 2-D point (platform frame, [m])."""
        P = as_array(point, "point", (2,))
        d, qx, qy, nx, ny, edge, vertex, mu = self._closest(float(P[0]), float(P[1]))
        return Closest(d, np.array((qx, qy)), edge, vertex, np.array((nx, ny)), mu)

    def signed_distance(self, points: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Signed distances of many 2-D points (vectorised over points and edges).

        Args:
            points: (N, 2) points in the platform frame [m].

        Returns:
            (distance (N,) [m], positive outside; nearest (N, 2) [m]; edge (N,)).
        """
        P = as_array(points, "points", (None, 2))
        Pc = (P[:, 0] + 1j * P[:, 1])[:, None]
        t = np.clip(((Pc - self._A) * self._cE).real * self._il2, 0.0, 1.0)
        D = Pc - self._A - t * self._E
        dist = np.abs(D)
        edge = dist.argmin(axis=1)
        rows = np.arange(P.shape[0])
        d = dist[rows, edge]
        te = t[rows, edge]
        Q = self._A[edge] + te * self._E[edge]
        en = np.array(self._edge_n)
        vn = np.array(self._vertex_n)
        n = self.n_edges
        ref = np.where((te <= 0.0)[:, None], vn[edge], np.where((te >= 1.0)[:, None],
                                                                  vn[(edge + 1) % n], en[edge]))
        Dq = D[rows, edge]
        inside = (Dq.real * ref[:, 0] + Dq.imag * ref[:, 1]) < 0.0
        return np.where(inside, -d, d), np.column_stack((Q.real, Q.imag)), edge

    def _nearest_edge(self, X: float, Y: float) -> tuple[int, float, float, complex]:
        """(edge, distance, parameter t, offset point − nearest) by a plain
        loop: faster than numpy for a few edges. Same result as the
        vectorised path of :meth:`_closest` (the first edge wins ties)."""
        best = math.inf
        out = (0, 0.0, 0.0, 0j)
        for i, (a, e, il2) in enumerate(self._edges_py):
            dx, dy = X - a[0], Y - a[1]
            t = (dx * e[0] + dy * e[1]) * il2
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            dx -= t * e[0]
            dy -= t * e[1]
            d2 = dx * dx + dy * dy
            if d2 < best:
                best = d2
                out = (i, 0.0, t, complex(dx, dy))
        i, _, t, dz = out
        return i, abs(dz), t, dz

    def _closest(self, X: float, Y: float
                 ) -> tuple[float, float, float, float, float, int, int, float]:
        """Hot path of :meth:`closest` on floats: (signed distance, nearest x, y,
        outward normal x, y, edge, vertex or -1, μ). Vectorised over the edges.

        At a vertex, μ blends the two edges' coefficients with the angle of the
        normal between their normals, and the edge is the nearer in angle: μ
        then varies continuously round a corner instead of flipping between
        the edges on round-off."""
        if len(self._mu) <= _PYTHON_EDGES:
            i, d, ti, dz = self._nearest_edge(X, Y)
        else:
            D = complex(X, Y) - self._A
            t = (D * self._cE).real * self._il2
            np.maximum(t, 0.0, out=t)
            np.minimum(t, 1.0, out=t)
            D -= t * self._E
            dist = np.abs(D)
            i = int(dist.argmin())
            d = dist.item(i)
            ti = t.item(i)
            dz = D.item(i)
        if ti <= 0.0:
            vertex = i
        elif ti >= 1.0:
            vertex = (i + 1) % len(self._mu)
        else:
            vertex = -1
        rx, ry = self._edge_n[i] if vertex < 0 else self._vertex_n[vertex]
        dx, dy = dz.real, dz.imag
        inside = dx * rx + dy * ry < 0.0
        if d > _TINY:
            nx, ny = dx / d, dy / d
            if inside:
                nx, ny = -nx, -ny
        else:
            nx, ny = rx, ry
        if vertex < 0:
            return (-d if inside else d), X - dx, Y - dy, nx, ny, i, -1, self._mu[i]
        e0 = vertex - 1 if vertex else len(self._mu) - 1
        (ax, ay), (bx, by) = self._edge_n[e0], self._edge_n[vertex]
        span = math.atan2(ax * by - ay * bx, ax * bx + ay * by)
        lam = math.atan2(ax * ny - ay * nx, ax * nx + ay * ny) / span if span else 0.5
        lam = 0.0 if lam < 0.0 else 1.0 if lam > 1.0 else lam
        mu = (1.0 - lam) * self._mu[e0] + lam * self._mu[vertex]
        edge = e0 if lam < 0.5 else vertex
        return (-d if inside else d), X - dx, Y - dy, nx, ny, edge, vertex, mu

    def prism_distance(self, point: Any) -> PrismPoint:
        """Signed distance from a 3-D point (platform frame, [m]) to the object,
        the outline extruded over [z_min, z_max] (the model of the contact)."""
        P = as_array(point, "point", (3,))
        d, nx, ny, nz, qx, qy, qz, feature, mu = self._prism(*P.tolist())
        return PrismPoint(d, np.array((nx, ny, nz)), np.array((qx, qy, qz)), feature, mu)

    def _prism(self, X: float, Y: float, Z: float
               ) -> tuple[float, float, float, float, float, float, float, int, float]:
        """Hot path of :meth:`prism_distance` on floats. On a rim μ blends the
        edge's and the cap's with the normal's elevation, continuously."""
        sd, qx, qy, nx, ny, edge, _, mu = self._closest(X, Y)
        return self._prism_from(sd, qx, qy, nx, ny, edge, mu, X, Y, Z)

    def _prism_from(self, sd: float, qx: float, qy: float, nx: float, ny: float, edge: int,
                    mu: float, X: float, Y: float, Z: float
                    ) -> tuple[float, float, float, float, float, float, float, int, float]:
        """:meth:`_prism` from the in-plane answer of :meth:`_closest` (signed
        distance, nearest point, outward normal, edge, μ), which a textured
        surface (:mod:`gauche_pin.simulation.surface`) adjusts first."""
        zlo, zhi = self.z_min, self.z_max
        if Z > zhi:
            hz, zc, sz = Z - zhi, zhi, 1.0
        elif Z < zlo:
            hz, zc, sz = zlo - Z, zlo, -1.0
        else:
            hz, zc, sz = 0.0, Z, 0.0
        top = len(self._mu)
        if sd > 0.0:  # beside the object: a side face, or a rim
            if hz == 0.0:
                return sd, nx, ny, 0.0, qx, qy, Z, edge, mu
            d = math.hypot(sd, hz)
            w = math.atan2(hz, sd) * (2.0 / math.pi)  # 0 on the side, 1 on the cap
            cap = top if sz > 0.0 else top + 1
            return (d, sd * nx / d, sd * ny / d, sz * hz / d, qx, qy, zc,
                    edge if w < 0.5 else cap, (1.0 - w) * mu + w * self.mu_cap)
        if hz > 0.0:  # above or below it
            return hz, 0.0, 0.0, sz, X, Y, zc, top if sz > 0.0 else top + 1, self.mu_cap
        d_top, d_bot = zhi - Z, Z - zlo  # inside: leave through the nearest face
        if -sd <= min(d_top, d_bot):
            return sd, nx, ny, 0.0, qx, qy, Z, edge, mu
        if d_top <= d_bot:
            return -d_top, 0.0, 0.0, 1.0, X, Y, zhi, top, self.mu_cap
        return -d_bot, 0.0, 0.0, -1.0, X, Y, zlo, top + 1, self.mu_cap


_PYTHON_EDGES = 8
"""Outlines with at most this many edges use a plain loop for the nearest edge."""


def _area(V: np.ndarray) -> float:
    x, y = V[:, 0], V[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _cross(ax: np.ndarray, ay: np.ndarray, bx: np.ndarray, by: np.ndarray) -> np.ndarray:
    return ax * by - ay * bx


def _check_simple_polygon(V: np.ndarray, name: str) -> None:
    """Raise GeometryError unless V is a simple counter-clockwise polygon."""
    n = V.shape[0]
    E = np.roll(V, -1, axis=0) - V
    length = np.hypot(E[:, 0], E[:, 1])
    scale = float(np.abs(V).max()) or 1.0
    eps = 1e-12 * scale
    if (length <= eps).any():
        e = int(np.argmin(length))
        raise GeometryError(f"outline {name!r}: edge {e} has length {length[e]:.3g} m "
                            f"(must exceed {eps:.1g} m)")
    # Consecutive edges must not fold back onto each other.
    En = np.roll(E, -1, axis=0)
    cr = _cross(E[:, 0], E[:, 1], En[:, 0], En[:, 1])
    dot = E[:, 0] * En[:, 0] + E[:, 1] * En[:, 1]
    fold = (np.abs(cr) <= eps * (length * np.roll(length, -1)) / scale) & (dot < 0.0)
    if fold.any():
        f = int(np.argmax(fold))
        raise GeometryError(f"outline {name!r}: edge {(f + 1) % n} folds back onto edge {f}")
    # Non-adjacent edge pairs must not touch.
    i, j = np.triu_indices(n, 2)
    keep = ~((i == 0) & (j == n - 1))
    i, j = i[keep], j[keep]
    P1, P2 = V[i], V[i] + E[i]
    Q1, Q2 = V[j], V[j] + E[j]

    def orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
        return _cross(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1], c[:, 0] - a[:, 0], c[:, 1] - a[:, 1])

    def on_segment(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
        lo, hi = np.minimum(a, b) - eps, np.maximum(a, b) + eps
        return ((c >= lo) & (c <= hi)).all(axis=1)

    tol = eps * scale
    d1, d2 = orient(Q1, Q2, P1), orient(Q1, Q2, P2)
    d3, d4 = orient(P1, P2, Q1), orient(P1, P2, Q2)
    proper = (((d1 > tol) & (d2 < -tol)) | ((d1 < -tol) & (d2 > tol))) & (
        ((d3 > tol) & (d4 < -tol)) | ((d3 < -tol) & (d4 > tol)))
    touch = (
        ((np.abs(d1) <= tol) & on_segment(Q1, Q2, P1))
        | ((np.abs(d2) <= tol) & on_segment(Q1, Q2, P2))
        | ((np.abs(d3) <= tol) & on_segment(P1, P2, Q1))
        | ((np.abs(d4) <= tol) & on_segment(P1, P2, Q2))
    )
    bad = proper | touch
    if bad.any():
        k = int(np.argmax(bad))
        raise GeometryError(f"outline {name!r} is self-intersecting: edges {i[k]} and {j[k]} "
                            "cross or touch")
    area = _area(V)
    if not area > eps * scale:
        raise GeometryError(f"outline {name!r}: signed area {area:.6g} m² must be positive "
                            "(vertices counter-clockwise)")


# ------------------------------------------------------------------ presets
def contactor_coil() -> Outline:
    """The bobbin of an electromechanical contactor coil (§2.5.1.1, Fig. 2.15).

    The report gives no dimensions. This is a plausible bobbin seen from
    above: two 5 mm flanges 45 mm apart, 36 mm wide, joined by the 26 mm wide
    winding, which leaves a 5 mm deep re-entrant notch on each side, plus a
    6 × 8 mm terminal tab on the right flange: 51 × 36 mm overall, sixteen
    sharp corners, centred on the platform centre, 25 mm high (z ∈ [0, 0.025] m).

    Friction (§2.5, §2.7): the left end face (edge 15) carries the magnet,
    μ = 0.6 (the report mentions a magnet on two edges; the spec keeps one);
    the top of the winding (edge 12, enamelled wire) is almost frictionless,
    μ = 0.02, as the face where §2.7 measured μ ≈ 0 (Fig. 2.19); the moulded
    plastic elsewhere μ = 0.15.
    """
    mm = 1e-3
    v = np.array([
        (-22.5, -18.0), (-17.5, -18.0), (-17.5, -13.0), (17.5, -13.0), (17.5, -18.0),
        (22.5, -18.0), (22.5, 4.0), (28.5, 4.0), (28.5, 12.0), (22.5, 12.0), (22.5, 18.0),
        (17.5, 18.0), (17.5, 13.0), (-17.5, 13.0), (-17.5, 18.0), (-22.5, 18.0),
    ]) * mm
    v[:, 0] -= 3.0 * mm  # centre the 51 mm length on C
    mu = np.full(16, 0.15)
    mu[15] = 0.6   # magnet
    mu[12] = 0.02  # enamelled winding
    return Outline(v, 0.0, 0.025, mu, 0.15, "contactor coil")


def wooden_block() -> Outline:
    """The wooden parallelepiped of §2.5.1.2: a 60 × 40 mm section, 30 mm high.

    The report gives no dimensions. Planed faces μ = 0.3; the right end face
    (edge 1, x = +30 mm) is the sawn one, rough, μ = 0.7 (§2.7). Centred on the
    platform centre, z ∈ [0, 0.03] m.
    """
    mm = 1e-3
    v = np.array([(-30.0, -20.0), (30.0, -20.0), (30.0, 20.0), (-30.0, 20.0)]) * mm
    return Outline(v, 0.0, 0.03, (0.3, 0.7, 0.3, 0.3), 0.3, "wooden block")


def flat_spanner() -> Outline:
    """An open-ended flat spanner (§2.5.1.3), 150 mm long, 5 mm thick.

    The report gives no dimensions. A 16 mm wide handle with chamfered end,
    flaring into a 32 mm head whose jaw opening is 13 mm wide (a 13 mm nut)
    and 20 mm deep, with the jaw's re-entrant corners; steel μ = 0.15. Centred
    on the platform centre (x ∈ [−75, 75] mm, so a fixed tool can trace it within
    the ±8 cm workspace), z ∈ [0, 0.005] m.
    """
    mm = 1e-3
    v = np.array([
        (-72.0, -8.0), (45.0, -8.0), (52.0, -16.0), (70.0, -16.0), (75.0, -11.0),
        (75.0, -6.5), (57.0, -6.5), (55.0, -4.5), (55.0, 4.5), (57.0, 6.5), (75.0, 6.5),
        (75.0, 11.0), (70.0, 16.0), (52.0, 16.0), (45.0, 8.0), (-72.0, 8.0), (-75.0, 5.0),
        (-75.0, -5.0),
    ]) * mm
    return Outline(v, 0.0, 0.005, 0.15, 0.15, "flat spanner")


OUTLINES = {"contactor_coil": contactor_coil, "wooden_block": wooden_block,
            "flat_spanner": flat_spanner}
"""The objects of §2.5.1 by name (their outlines document the dimensions)."""
