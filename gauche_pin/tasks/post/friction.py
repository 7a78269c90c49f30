"""Friction coefficient per edge of a contour's polygon (RR-1003 §2.7).

"The polygonal approximation gives the unit normal N of each of its
segments. Considering the points of the filtered contour on one segment and
the mean direction D of the contact force, the mean friction coefficient is
μ_m = tan(asin‖N ∧ D‖) (2.1), the friction cone's angle asin‖N ∧ D‖ (2.2);
the extreme directions give μ_max and μ_min (2.3, 2.4)." Valid only with
enough points on the segment (Figs 2.32-2.33 print their number).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ..._checks import as_array
from ...errors import InputShapeError
from ..log import RunLog
from .polygon import Polygon, assign_points
from .stats import contact_mask

__all__ = ["EdgeFriction", "edge_friction"]


@dataclasses.dataclass(frozen=True)
class EdgeFriction:
    """The friction estimate of one polygon edge (§2.7, Figs 2.32-2.33).

    Attributes:
        edge: the edge index.
        n_points: the points used.
        mu: μ_m = tan(asin‖N × D‖), D the mean force direction (eq. 2.1).
        mu_min, mu_max: the same for the points' smallest and largest cone
            angle (eqs 2.3-2.4).
        cone_angle: asin‖N × D‖ [rad] (eq. 2.2).
        enough: ``n_points ≥ min_points`` (§2.7: valid only with many points).
    """

    edge: int
    n_points: int
    mu: float
    mu_min: float
    mu_max: float
    cone_angle: float
    enough: bool


def edge_friction(polygon: Polygon, data: RunLog | tuple[Any, Any], *, min_points: int = 20,
                  max_distance: float | None = None, corner_margin: float = 1e-3,
                  contact_threshold: float | None = None) -> list[EdgeFriction]:
    """Estimate the friction coefficient of every edge (§2.7, eqs 2.1-2.4).

    Args:
        polygon: the contour's model, normals N.
        data: a run log (its contact samples' ``u, v`` [m] and ``fu, fv``
            [N]) or ``(points (n, 2) [m], forces (n, 2))`` in tracing order.
        min_points: fewest points for a trusted estimate (flag ``enough``).
        max_distance, corner_margin: which points lie on an edge [m], see
            :func:`assign_points`; the corners' forces are left out.
        contact_threshold: [N], for a log (default its metadata's).

    Friction drags the object along the tool's motion, so each direction's
    tangential part is signed by the direction of its pass along the edge
    (each run of consecutive samples on the edge, from its first to its last
    point) before the mean: an edge traced both ways keeps its friction. The
    sample-to-sample motion would not do: the estimated trace jitters by
    about 0.1 mm while it advances by 6 µm a sample, so its local direction
    is noise, and signing by it biased μ low by 10-20 % (measured on the
    wood's faces). ‖N × D‖ is sign-free, μ ≥ 0, and μ_min ≤ μ ≤ μ_max unless
    some point's friction opposes its motion.
    """
    if isinstance(data, RunLog):
        mask = contact_mask(data, contact_threshold)
        points, forces = data.stack("u", "v")[mask], data.stack("fu", "fv")[mask]
    else:
        points = as_array(data[0], "points", (None, 2))
        forces = as_array(data[1], "forces", (len(points), 2))
    norm = np.hypot(*forces.T)
    keep = norm > 0.0
    points, D = points[keep], forces[keep] / norm[keep, None]
    if len(points) == 0:
        raise InputShapeError("points with a non-zero force", (0, 2), "(N ≥ 1, 2)")
    labels = assign_points(polygon, points, max_distance, corner_margin)
    out = []
    for k, (n, t) in enumerate(zip(polygon.normals, polygon.directions, strict=True)):
        idx = labels == k
        count = int(idx.sum())
        if count == 0:
            out.append(EdgeFriction(k, 0, *(4 * (math.nan,)), False))
            continue
        sign = _pass_directions(points, idx, t)
        tangent = (D[idx] @ t) * sign  # along the motion: > 0
        mean = (float(np.mean(-(D[idx] @ n))), float(tangent.mean()))  # (into the object, along)
        cone = math.asin(min(abs(mean[1]) / math.hypot(*mean), 1.0))  # ‖N × D‖, eq. 2.2
        angles = np.arcsin(np.clip(np.abs(tangent), 0.0, 1.0))  # each point's cone angle
        out.append(EdgeFriction(k, count, math.tan(cone), math.tan(float(angles.min())),
                                math.tan(float(angles.max())), cone, count >= min_points))
    return out


def _pass_directions(points: np.ndarray, on_edge: np.ndarray, tangent: np.ndarray,
                     min_pass: float = 1e-3) -> np.ndarray:
    """±1 for each sample on an edge: the direction, along ``tangent``, of
    the pass (run of consecutive samples on the edge) it belongs to.

    A pass advancing less than ``min_pass`` [m] (a brief return to the edge,
    or the first contact pressing in) has no trustworthy direction of its
    own: it takes that of the nearest longer pass.
    """
    idx = np.flatnonzero(on_edge)
    runs = np.split(np.arange(len(idx)), np.flatnonzero(np.diff(idx) > 1) + 1)
    advance = np.array([float((points[idx[r[-1]]] - points[idx[r[0]]]) @ tangent)
                        for r in runs])
    long = np.flatnonzero(np.abs(advance) >= min_pass)
    if len(long) == 0:
        long = np.array([int(np.argmax(np.abs(advance)))])
    signs = np.empty(len(idx))
    for j, run in enumerate(runs):
        nearest = long[np.argmin(np.abs(long - j))]
        signs[run] = 1.0 if advance[nearest] >= 0.0 else -1.0
    return signs
