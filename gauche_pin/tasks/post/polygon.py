"""Polygonal model of a traced contour, friction per edge, crank circle (RR-1003 §2.6-2.8).

§2.6 built the polygon from an image chain (PASTIS). Here, on the ordered
chain of contact points: (1) **split** (Ramer-Douglas-Peucker) at the point
farthest from the chord while it is beyond ``tolerance`` (a closed chain is
first cut at the point farthest from the centroid and the one farthest from
that); (2) **merge** the adjacent pieces whose union fits one line best
while its largest residual is within ``tolerance`` (a start in mid-edge
leaves no vertex); (3) **refine**: a total-least-squares line per edge (on
its points within ``tolerance``), vertices at consecutive lines'
intersections, points reassigned to their nearest edge, until the vertices settle;
an edge with fewer than ``min_points`` points, or whose points all stay
within ``tolerance`` of the polygon without it (a bevel cut at a noisy
corner), is dropped.

Conventions. Edge k runs from vertex k to vertex k+1. A closed polygon is
counter-clockwise, like :class:`~gauche_pin.simulation.outline.Outline`, and
its ``normals`` are outward: the tangent turned by −90°, ``(t_y, −t_x)``. An
open chain keeps its points' order and the same right-hand normal.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from typing import Any

import numpy as np

from ..._checks import as_array, as_positive, as_scalar, readonly
from ...errors import ConfigurationError, GeometryError, InputShapeError

__all__ = ["Polygon", "ReferencePath", "assign_points", "fit_polygon", "reference_trajectory"]

_Line = tuple[np.ndarray, np.ndarray]  # (point on the line, unit direction)


@dataclasses.dataclass(frozen=True, eq=False)
class Polygon:
    """A polygonal approximation of a contour (§2.6, Fig. 2.31).

    Attributes:
        vertices: (m, 2) for a closed polygon of m edges, (m + 1, 2) for an
            open chain [m]; edge k goes from vertex k to vertex k + 1.
        closed: whether the last vertex joins the first.
        labels: (n,) the edge of each fitted point, −1 beyond ``tolerance``.
        rms: (m,) rms distance of each edge's points to it [m].
        tolerance: the fit's tolerance [m].
    """

    vertices: np.ndarray
    closed: bool
    labels: np.ndarray
    rms: np.ndarray
    tolerance: float

    @property
    def n_edges(self) -> int:
        """Number of edges m."""
        return len(self.vertices) - (0 if self.closed else 1)

    @property
    def starts(self) -> np.ndarray:
        """(m, 2) first vertex of each edge [m]."""
        return self.vertices[: self.n_edges]

    @property
    def ends(self) -> np.ndarray:
        """(m, 2) last vertex of each edge [m]."""
        return np.roll(self.vertices, -1, axis=0) if self.closed else self.vertices[1:]

    @property
    def lengths(self) -> np.ndarray:
        """(m,) edge lengths [m]."""
        return np.hypot(*(self.ends - self.starts).T)

    @property
    def perimeter(self) -> float:
        """Total edge length [m]."""
        return float(self.lengths.sum())

    @property
    def directions(self) -> np.ndarray:
        """(m, 2) unit tangents, from start to end."""
        return (self.ends - self.starts) / self.lengths[:, None]

    @property
    def normals(self) -> np.ndarray:
        """(m, 2) unit normals ``(t_y, −t_x)``: outward for a closed polygon."""
        return self.directions[:, ::-1] * (1.0, -1.0)

    @property
    def inward_normals(self) -> np.ndarray:
        """(m, 2) the opposite of :attr:`normals`."""
        return -self.normals

    def edge_points(self, edge: int) -> np.ndarray:
        """Indices of the fitted points labelled with ``edge``."""
        return np.flatnonzero(self.labels == edge)


def fit_polygon(points: Any, *, closed: bool = True, tolerance: float = 0.5e-3,
                min_points: int = 3, max_iterations: int = 10) -> Polygon:
    """Fit a polygon to ordered contour points (§2.6), see the module's method.

    Args:
        points: (n, 2) contact points in their tracing order [m], n ≥ 3.
        closed: the chain goes once round the object.
        tolerance: largest distance of a point to its edge [m], > 0: a few
            times the points' noise, below the smallest feature.
        min_points: fewest points an edge may keep (≥ 2).
        max_iterations: refinement passes at most.

    Raises:
        InputShapeError, NonFiniteError: malformed points, fewer than 3.
        ConfigurationError: a non-positive tolerance, ``min_points < 2``.
        GeometryError: the points are collinear for a closed polygon, or
            fewer than 3 (closed) or 1 (open) edges keep enough points.
    """
    P = as_array(points, "points", (None, 2))
    if len(P) < 3:
        raise InputShapeError("points", P.shape, "(N ≥ 3, 2)")
    tol = as_positive(tolerance, "tolerance", "m")
    if min_points < 2:
        raise ConfigurationError(f"min_points = {min_points} must be ≥ 2", key="min_points")
    if closed and _max_residual(P) <= tol:
        raise GeometryError(f"the points lie within {_max_residual(P):.3g} m of one line "
                            f"(tolerance {tol:.3g} m), collinear: no closed polygon fits them")
    lines = [_tls(P[seg]) for seg in _merge(_split_chain(P, tol, closed), P, tol, closed)]
    prev: np.ndarray | None = None
    for _ in range(max_iterations):
        _check_count(len(lines), closed, min_points)
        V = _vertices(lines, closed, P)
        if prev is not None and np.abs(V - prev).max() <= 1e-3 * tol:
            break  # the vertices have settled
        dist, edge = _nearest_edge(P, V, closed)
        groups = [np.flatnonzero((edge == k) & (dist <= tol)) for k in range(len(lines))]
        if any(len(g) < min_points for g in groups):
            lines = [ln for ln, g in zip(lines, groups, strict=True) if len(g) >= min_points]
            prev = None
            continue
        k = _removable(lines, groups, P, tol, closed)
        if k is not None:  # e.g. a bevel cut at a noisy corner
            lines, prev = lines[:k] + lines[k + 1:], None
            continue
        lines = [_tls(P[g], ln[1]) for ln, g in zip(lines, groups, strict=True)]
        prev = V
    _check_count(len(lines), closed, min_points)
    V = _vertices(lines, closed, P)
    if closed and V[:, 0] @ np.roll(V[:, 1], -1) < np.roll(V[:, 0], -1) @ V[:, 1]:
        V = V[::-1].copy()  # clockwise (negative area) → counter-clockwise
    dist, edge = _nearest_edge(P, V, closed)
    labels = np.where(dist <= tol, edge, -1)
    m = len(V) - (0 if closed else 1)
    rms = np.array([math.sqrt(float(np.mean(dist[labels == k] ** 2))) if (labels == k).any()
                    else math.nan for k in range(m)])
    return Polygon(readonly(V), closed, readonly(labels, None), readonly(rms), tol)


@dataclasses.dataclass(frozen=True, eq=False)
class ReferencePath:
    """A polygon sampled as a reference path for the tool (§2.6).

    Attributes:
        points: (k, 2) path points [m] (object frame).
        tangents: (k, 2) unit direction of travel there.
        normals: (k, 2) unit normals, outward for a closed polygon.
        arc_length: (k,) arc length from the first point [m].
        edge: (k,) the polygon edge of each point.
    """

    points: np.ndarray
    tangents: np.ndarray
    normals: np.ndarray
    arc_length: np.ndarray
    edge: np.ndarray


def reference_trajectory(polygon: Polygon, offset: float = 0.0,
                         spacing: float = 0.5e-3) -> ReferencePath:
    """The polygon as a reference path: a position-controlled trajectory that
    the force feedback only corrects along the normal (§2.6, end).

    Args:
        polygon: the model.
        offset: shift of every edge along its normal [m] (positive outward,
            e.g. a tool radius); corners are mitred.
        spacing: largest distance between successive points [m], > 0.

    Raises:
        ConfigurationError: a non-positive spacing.
        GeometryError: the offset reverses an edge.
    """
    step = as_positive(spacing, "spacing", "m")
    d = as_scalar(offset, "offset")
    T, N, m = polygon.directions, polygon.normals, polygon.n_edges
    lines = [(a + d * n, t) for a, t, n in zip(polygon.starts, T, N, strict=True)]
    W = polygon.vertices + d * np.vstack((N, N[-1:]))[: len(polygon.vertices)]
    first = 0 if polygon.closed else 1
    W[first: m] = [_intersect(lines[k - 1], lines[k]) for k in range(first, m)]
    ends = np.roll(W, -1, axis=0) if polygon.closed else W[1:]
    length = np.einsum("ij,ij->i", ends - W[:m], T)
    if (length <= 0.0).any():
        k = int(np.argmin(length))
        raise GeometryError(f"offset {d:g} m collapses edge {k} (length "
                            f"{polygon.lengths[k]:.4g} m)")
    count = np.maximum(1, np.ceil(length / step)).astype(int)  # steps per edge
    per_edge = count + (np.arange(m) == m - 1) * (1 - int(polygon.closed))  # open: last vertex
    edge = np.repeat(np.arange(m), per_edge)
    j = np.concatenate([np.arange(c) for c in per_edge])
    P = W[edge] + ((j / count[edge]) * length[edge])[:, None] * T[edge]
    arc = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(P, axis=0).T))))
    return ReferencePath(*(readonly(a, None) for a in (P, T[edge], N[edge], arc, edge)))


def assign_points(polygon: Polygon, points: Any, max_distance: float | None = None,
                  corner_margin: float = 0.0) -> np.ndarray:
    """(n,) the edge each point lies on, −1 when farther than ``max_distance``
    [m] (default the polygon's tolerance) from every edge, or within
    ``corner_margin`` [m] of an edge's ends (its corners)."""
    P = as_array(points, "points", (None, 2))
    limit = polygon.tolerance if max_distance is None else as_positive(max_distance,
                                                                     "max_distance", "m")
    dist, edge = _nearest_edge(P, polygon.vertices, polygon.closed)
    along = np.einsum("ij,ij->i", P - polygon.starts[edge], polygon.directions[edge])
    margin = as_scalar(corner_margin, "corner_margin")
    inner = (along >= margin) & (along <= polygon.lengths[edge] - margin)
    return np.where((dist <= limit) & inner, edge, -1)


# ------------------------------------------------------------------ helpers
def _check_count(m: int, closed: bool, min_points: int) -> None:
    need = 3 if closed else 1
    if m < need:
        raise GeometryError(f"only {m} edges keep ≥ {min_points} points within tolerance; a "
                            f"{'closed' if closed else 'open'} polygon needs at least {need}")


def _tls(P: np.ndarray, like: np.ndarray | None = None) -> _Line:
    """Total-least-squares line (centroid, unit direction along the chain or ``like``)."""
    c = P.mean(axis=0)
    X = P - c
    _, vecs = np.linalg.eigh(X.T @ X)
    d = vecs[:, -1]
    ref = P[-1] - P[0] if like is None else like
    return c, (-d if d @ ref < 0.0 else d)


def _max_residual(P: np.ndarray) -> float:
    """Largest distance of the points to their total-least-squares line [m]."""
    c, d = _tls(P)
    return float(np.abs((P - c) @ np.array((-d[1], d[0]))).max())


def _rdp(P: np.ndarray, tol: float) -> list[int]:
    """Ramer-Douglas-Peucker breakpoints of an open chain (first and last included)."""
    keep = {0, len(P) - 1}
    stack = [(0, len(P) - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        chord = P[j] - P[i]
        rel = P[i + 1: j] - P[i]
        length = math.hypot(*chord)
        dist = (np.abs(rel[:, 0] * chord[1] - rel[:, 1] * chord[0]) / length if length > 0.0
                else np.hypot(*rel.T))
        k = int(np.argmax(dist))
        if dist[k] > tol:
            keep.add(i + 1 + k)
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return sorted(keep)


def _split_chain(P: np.ndarray, tol: float, closed: bool) -> list[np.ndarray]:
    """Index arrays of the split pieces, in chain order (ends shared)."""
    n = len(P)
    if not closed:
        idx = np.arange(n)
        breaks = _rdp(P, tol)
    else:
        a = int(np.argmax(np.hypot(*(P - P.mean(axis=0)).T)))
        b = (int(np.argmax(np.hypot(*(P - P[a]).T))) - a) % n
        idx = (np.arange(n + 1) + a) % n
        Q = P[idx]
        breaks = _rdp(Q[: b + 1], tol) + [b + i for i in _rdp(Q[b:], tol)[1:]]
    return [idx[p: q + 1] for p, q in itertools.pairwise(breaks)]


def _merge(segs: list[np.ndarray], P: np.ndarray, tol: float, closed: bool
           ) -> list[np.ndarray]:
    """Join the best-fitting adjacent pieces while one line fits them within tol."""
    while len(segs) > (3 if closed else 1):
        m = len(segs)
        pairs = range(m) if closed else range(m - 1)
        cost = [_max_residual(P[np.concatenate((segs[k], segs[(k + 1) % m]))]) for k in pairs]
        k = int(np.argmin(cost))
        if cost[k] > tol:
            break
        joined = np.concatenate((segs[k], segs[(k + 1) % m][1:]))
        if k + 1 < m:
            segs = [*segs[:k], joined, *segs[k + 2:]]
        else:  # the last piece and the first one
            segs = [joined, *segs[1:-1]]
    return segs


def _removable(lines: list[_Line], groups: list[np.ndarray], P: np.ndarray, tol: float,
               closed: bool) -> int | None:
    """An edge (fewest points first) whose points stay within tol of the
    polygon without it, or None."""
    if len(lines) <= (3 if closed else 1):
        return None
    for k in map(int, np.argsort([len(g) for g in groups], kind="stable")):
        trial = lines[:k] + lines[k + 1:]
        dist, _ = _nearest_edge(P[groups[k]], _vertices(trial, closed, P), closed)
        if float(dist.max()) <= tol:
            return k
    return None


def _intersect(l1: _Line, l2: _Line) -> np.ndarray:
    (c1, d1), (c2, d2) = l1, l2
    det = d1[0] * d2[1] - d1[1] * d2[0]
    if abs(det) < 1e-9:  # parallel: halfway between the lines
        return np.asarray(0.5 * (c1 + c2))
    r = c2 - c1
    return np.asarray(c1 + d1 * ((r[0] * d2[1] - r[1] * d2[0]) / det))


def _vertices(lines: list[_Line], closed: bool, P: np.ndarray) -> np.ndarray:
    inner = [_intersect(lines[k - 1], lines[k]) for k in range(0 if closed else 1, len(lines))]
    if closed:
        return np.array(inner)
    (c0, d0), (c1, d1) = lines[0], lines[-1]
    first = c0 + d0 * ((P[0] - c0) @ d0)
    last = c1 + d1 * ((P[-1] - c1) @ d1)
    return np.array([first, *inner, last])


def _nearest_edge(P: np.ndarray, V: np.ndarray, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    """(distance (n,) [m], edge (n,)) from each point to its nearest edge."""
    A = V if closed else V[:-1]
    E = (np.roll(V, -1, axis=0) if closed else V[1:]) - A
    best = np.full(len(P), np.inf)
    edge = np.zeros(len(P), dtype=int)
    for k in range(len(A)):
        rel = P - A[k]
        t = np.clip(rel @ E[k] / max(float(E[k] @ E[k]), 1e-300), 0.0, 1.0)
        d = np.hypot(*(rel - t[:, None] * E[k]).T)
        closer = d < best
        best[closer], edge[closer] = d[closer], k
    return best, edge

