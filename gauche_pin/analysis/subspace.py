"""Canonical bases of degenerate null spaces and eigenspaces.

A null space of dimension k > 1, or the eigenvectors of a cluster of k
equal eigenvalues, is a subspace: any orthonormal basis of it is as good as
another, and LAPACK returns whichever its kernel (CPU, BLAS, thread count)
happens to produce. Even a single vector comes with an arbitrary sign.
Whatever prints or compares such vectors would change from machine to
machine; the functions here return one basis that depends on the subspace
only.

**The rule** (:func:`canonical_basis`). Let P = V·Vᵀ be the orthogonal
projector onto the subspace S (V any orthonormal basis of it: P does not
depend on which). Take the coordinate axes e_k in a stated priority order
and, for each in turn, its projection r = P·e_k minus its components along
the basis vectors already chosen (Gram-Schmidt, orthogonalised twice). If
|r| > √tol the axis is kept, and r/|r| is the next basis vector; otherwise
the axis is skipped (it is nearly orthogonal to what remains of S). The
first dim S kept axes give the basis. Hence:

* the basis is orthonormal and spans S;
* **sign**: vector j has a positive component along the axis it comes
  from, and components of at most √tol along every axis before it in the
  order; for a 1-D subspace (a single null vector, a simple eigenvalue)
  this is the unit vector whose first component above √tol, in the order,
  is positive;
* it is a continuous function of S except where some |r| crosses √tol, and
  a rounding error δ of P moves it by at most δ/√tol (√tol = 3.2e-5 for the
  default tol = 1e-9).

For twists (v, ω) the order is :data:`TWIST_ORDER`: ω_x, ω_y, ω_z, then v_x,
v_y, v_z, so that the rotations about a point come out as rotations about
axes parallel to x, y and z through it (the 60°-regular SSM of §5.4.1.1).

**Clusters** (:func:`clusters`). Sorted eigenvalues (or singular values)
λ_i and λ_{i+1} belong to one cluster when |λ_{i+1} − λ_i| ≤ tol·scale, the
scale being by default the largest |λ| (a backward-stable solver errs by
about 1e-16 of it); a null space is the cluster of singular values
σ ≤ tol·σ_max.

The vectors are not rounded here (they stay null or eigenvectors to full
precision); whatever prints them rounds them (see
:mod:`.reproduction`). :func:`_svd` and :func:`_eigh` are the only calls
to LAPACK's decompositions, so that a test can replace them with a
perturbed one (an arbitrary orthogonal change of basis inside each
cluster) and check that nothing downstream changes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .._checks import as_array, as_scalar
from ..errors import ConfigurationError, SubspaceError

__all__ = [
    "DEFAULT_TOLERANCE",
    "TWIST_ORDER",
    "SubspaceError",
    "canonical_basis",
    "canonical_sign",
    "clusters",
    "eigh",
    "least_singular_vector",
    "null_space",
    "svd_subspaces",
]

DEFAULT_TOLERANCE = 1e-9
"""Default relative tolerance: of the largest |eigenvalue| or singular value
for clusters and null spaces; its square root for skipping an axis."""

TWIST_ORDER: tuple[int, ...] = (3, 4, 5, 0, 1, 2)
"""The priority order of the axes of a twist (v, ω) (or of (v, L·ω)): the
rotations ω_x, ω_y, ω_z first, then the translations v_x, v_y, v_z."""


def _svd(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """LAPACK's full SVD, A = U·diag(s)·Vt, s descending."""
    U, s, Vt = np.linalg.svd(A, full_matrices=True)
    return U, s, Vt


def _eigh(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """LAPACK's symmetric eigen-decomposition, eigenvalues ascending."""
    w, V = np.linalg.eigh(A)
    return w, V


def _tol(tol: Any) -> float:
    t = as_scalar(tol, "tol")
    if not 0.0 < t < 1.0:
        raise ConfigurationError(f"tol must be in (0, 1), got {tol!r}", key="tol")
    return t


def _order(order: Sequence[int] | None, n: int) -> list[int]:
    if order is None:
        return list(range(n))
    out = [int(k) for k in order]
    if sorted(out) != list(range(n)):
        raise ConfigurationError(f"order must be a permutation of 0..{n - 1}, got {order!r}",
                                 key="order")
    return out


def clusters(values: Any, tol: float = DEFAULT_TOLERANCE, scale: float | None = None
             ) -> list[np.ndarray]:
    """Indices of the clusters of sorted ``values`` (ascending or descending):
    consecutive values at most tol·scale apart are in one cluster.

    Args:
        values: (n,) sorted eigenvalues or singular values.
        tol: relative tolerance.
        scale: the scale of the values' rounding errors; default the largest
            |value| (1 if they are all zero).

    Returns:
        The clusters as arrays of indices, in order, covering 0..n−1.
    """
    v = as_array(values, "values", (None,))
    t = _tol(tol)
    if scale is None:
        big = float(np.abs(v).max()) if len(v) else 0.0
        scale = big if big > 0.0 else 1.0
    gap = t * float(scale)
    cuts = np.flatnonzero(np.abs(np.diff(v)) > gap) + 1
    return [np.asarray(c) for c in np.split(np.arange(len(v)), cuts)]


def canonical_basis(V: Any, order: Sequence[int] | None = None,
                    tol: float = DEFAULT_TOLERANCE) -> np.ndarray:
    """The canonical orthonormal basis (n, k) of the span of the orthonormal
    columns of ``V`` (the module docstring states the rule).

    Args:
        V: (n, k) orthonormal columns, any basis of the subspace (k may be 0).
        order: the axes' priority order, a permutation of 0..n−1 (default
            0, 1, ..., n−1; :data:`TWIST_ORDER` for twists).
        tol: an axis whose remaining projection has norm ≤ √tol is skipped.

    Raises:
        InputShapeError, NonFiniteError: ``V`` is not a finite 2-D array.
        ConfigurationError: a bad ``order`` or ``tol``, or columns of ``V``
            that are not orthonormal (|VᵀV − I| > 1e-6).
        SubspaceError: fewer than k axes kept (cannot happen for
            orthonormal V and tol < 1/n).
    """
    B = as_array(V, "V", (None, None))
    n, k = B.shape
    ax = _order(order, n)
    skip = math.sqrt(_tol(tol))
    if k == 0:
        return np.zeros((n, 0))
    err = float(np.abs(B.T @ B - np.eye(k)).max())
    if err > 1e-6:
        raise ConfigurationError(f"the columns of V must be orthonormal (|VᵀV − I| = "
                                 f"{err:.3g})", key="V")
    P = B @ B.T
    Q = np.zeros((n, k))
    found = 0
    for a in ax:
        r = P[:, a].copy()
        for _ in range(2):  # Gram-Schmidt, twice for orthogonality
            r -= Q[:, :found] @ (Q[:, :found].T @ r)
        norm = float(np.linalg.norm(r))
        if norm > skip:
            Q[:, found] = r / norm
            found += 1
            if found == k:
                return Q
    raise SubspaceError(k, found, tol)


def canonical_sign(v: Any, order: Sequence[int] | None = None,
                   tol: float = DEFAULT_TOLERANCE) -> np.ndarray:
    """``v`` (n,) or −v: the one whose first component above √tol·|v|, in
    ``order``, is positive (the sign rule of :func:`canonical_basis` for a
    1-D subspace; ``v`` keeps its norm). A zero vector is returned as is."""
    x = as_array(v, "v", (None,)).copy()
    ax = _order(order, len(x))
    limit = math.sqrt(_tol(tol)) * float(np.linalg.norm(x))
    for a in ax:
        if abs(x[a]) > limit:
            return -x if x[a] < 0.0 else x
    return x


def eigh(A: Any, tol: float = DEFAULT_TOLERANCE, scale: float | None = None,
         order: Sequence[int] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (ascending) and canonical eigenvectors of a symmetric
    matrix: within each cluster of equal eigenvalues (:func:`clusters` with
    ``tol`` and ``scale``) the :func:`canonical_basis` in ``order``; a simple
    eigenvalue's vector gets the canonical sign.

    Args:
        A: (n, n) symmetric.
        tol: relative tolerance of the clusters (and √tol to skip an axis).
        scale: see :func:`clusters` (default the largest |eigenvalue|; give
            the matrix's own scale when its eigenvalues may all be near 0).
        order: the axes' priority order (default 0..n−1).

    Returns:
        (w (n,), V (n, n)) with A·V = V·diag(w), V orthonormal.
    """
    M = as_array(A, "A", (None, None))
    w, U = _eigh(M)
    V = np.array(U)
    for c in clusters(w, tol, scale):
        V[:, c] = canonical_basis(U[:, c], order, tol)
    return np.asarray(w), V


def svd_subspaces(A: Any, tol: float = DEFAULT_TOLERANCE,
                  order: Sequence[int] | None = None,
                  row_order: Sequence[int] | None = None, *, zero: float | None = None
                  ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """The rank and canonical bases of the row space and the (right) null
    space of A (m, n).

    Args:
        A: (m, n) matrix.
        tol: singular values σ ≤ tol·σ_max count as zero; an axis is skipped
            below √tol (:func:`canonical_basis`).
        order: the priority order of the null space's axes (default 0..n−1).
        row_order: that of the row space's axes (default 0..n−1).
        zero: instead of tol·σ_max, the absolute threshold σ ≤ ``zero`` (in
            A's units), e.g. that of a larger matrix A is a part of.

    Returns:
        (rank r, row-space basis (n, r), null-space basis (n, n − r),
        singular values (min(m, n),) descending).
    """
    M = as_array(A, "A", (None, None))
    t = _tol(tol)
    _, s, Vt = _svd(M)
    if zero is None:
        zero = t * float(s[0]) if len(s) else 0.0
    r = int(np.count_nonzero(s > zero))
    rows = canonical_basis(Vt[:r].T, row_order, t)
    null = canonical_basis(Vt[r:].T, order, t)
    return r, rows, null, np.asarray(s)


def null_space(A: Any, tol: float = DEFAULT_TOLERANCE,
               order: Sequence[int] | None = None) -> np.ndarray:
    """The canonical basis (n, k) of the right null space of A (m, n), the
    singular values σ ≤ tol·σ_max counting as zero (:func:`svd_subspaces`)."""
    return svd_subspaces(A, tol, order)[2]


def least_singular_vector(A: Any, order: Sequence[int] | None = None,
                          tol: float = DEFAULT_TOLERANCE) -> tuple[np.ndarray, np.ndarray]:
    """The right singular vector (n,) of the smallest singular value of A
    (m, n), m ≥ n, with the canonical sign (:func:`canonical_sign` in
    ``order``), and the singular values (n,) descending: the best unit
    solution of A·x ≈ 0, e.g. a plane's normal from noisy data. The caller
    checks that the smallest singular value is simple."""
    M = as_array(A, "A", (None, None))
    _, s, Vt = _svd(M)
    return canonical_sign(Vt[-1], order, tol), np.asarray(s)
