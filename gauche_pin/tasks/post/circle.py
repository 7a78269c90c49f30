"""A circle fitted to points: the crank's unknown centre and radius (RR-1003 §2.8)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ..._checks import as_array, readonly
from ...errors import GeometryError, InputShapeError

__all__ = ["Circle", "fit_circle"]


@dataclasses.dataclass(frozen=True, eq=False)
class Circle:
    """A fitted circle (§2.8): ``center`` (2,) [m], ``radius`` [m], and the
    ``rms`` of the points' distances to it [m]."""

    center: np.ndarray
    radius: float
    rms: float


def fit_circle(points: Any) -> Circle:
    """Geometric least-squares circle through points (the crank of §2.8).

    Minimises Σ (|p_i − c| − r)² with :func:`scipy.optimize.least_squares`,
    from the algebraic (Kåsa) fit 2 c·p + (r² − |c|²) = |p|².

    Args:
        points: (n, 2) points [m], n ≥ 3, not all on a line.

    Raises:
        InputShapeError, NonFiniteError: malformed points, fewer than 3.
        GeometryError: collinear points.
    """
    from scipy.optimize import least_squares

    P = as_array(points, "points", (None, 2))
    if len(P) < 3:
        raise InputShapeError("points", P.shape, "(N ≥ 3, 2)")
    origin = P.mean(axis=0)
    X = P - origin
    A = np.column_stack((2.0 * X, np.ones(len(X))))
    sol, _, rank, sv = np.linalg.lstsq(A, (X**2).sum(axis=1), rcond=None)
    if rank < 3 or sv[-1] <= 1e-9 * sv[0]:
        raise GeometryError("the points are collinear: no circle fits them "
                            f"(singular values {sv.tolist()})")
    x0 = np.array((sol[0], sol[1], math.sqrt(max(sol[2] + sol[0] ** 2 + sol[1] ** 2, 0.0))))

    def residual(x: np.ndarray) -> np.ndarray:
        return np.asarray(np.hypot(X[:, 0] - x[0], X[:, 1] - x[1]) - x[2])

    res = least_squares(residual, x0, method="lm", xtol=1e-14, ftol=1e-14)
    c, r = res.x[:2], abs(float(res.x[2]))
    return Circle(readonly(origin + c), r, math.sqrt(float(np.mean(residual(res.x) ** 2))))
