"""Singular configurations: leg lines, Grassmann geometry and null twists
(RR-1003 chapter 5).

A pose is singular when the six leg lines are linearly dependent as lines
of space, that is when the inverse Jacobian J⁻¹ (rows (n_i, CB_i × n_i),
the lines' Plücker coordinates with moments about C) loses rank (§5.1).
This module gives:

* the leg lines' Plücker coordinates (:func:`plucker_lines`) and their rank
  (:func:`line_rank`);
* the Grassmann-geometry type of the dependency (:func:`classify`, §5.1,
  §5.2, §5.4), with its geometric witness (common point, common plane,
  lines met by every line, axis and pitch of the complex);
* the null twists of J⁻¹, the motions with zero leg speeds (§5.4), as axis,
  pitch and point (:func:`null_twists`);
* indices of the distance to a singularity (:func:`singularity_indices`,
  §5.3).

**Conventions.** A line is the 6-vector (p, q): a direction p and its
moment q = X × p about a reference point (X any point of the line); lines
are normalised so that |p| = 1, and then |q| is the distance [m] from the
reference point. Two lines meet (or are parallel) iff their reciprocal
product p₁·q₂ + q₁·p₂ is zero (§5.1.1). A twist (v, ω) of the platform at
C [m/s, rad/s] makes leg i move at n_i·v + (CB_i × n_i)·ω, the reciprocal
product of leg line i with the screw (ω, v): a null twist of J⁻¹ *is* a
screw reciprocal to every leg line.

**Types** (the numbering of Merlet's part 2 that chapter 5 uses, after
Hunt's line geometry), by the rank r of the smallest dependent family of
lines:

* r = 5, the lines span a linear complex, whose reciprocal is one screw S:
  ``"5a"`` general complex (S has a non-zero pitch: the Fichter singularity
  §5.4.1.2, the TSSM and MSSM cases of §5.4.2.4 and §5.4.3.2) or ``"5b"``
  special (singular) complex, S is a line that every line meets (Hunt's
  MSSM configuration, §5.4.3.1);
* r = 4, a linear congruence, whose reciprocal is a pencil of screws
  containing two, one or infinitely many lines (or none): ``"4a"`` elliptic
  congruence (no real line met by all), ``"4b"`` hyperbolic congruence, all
  the lines meet two skew lines (§5.4.2.3), ``"4c"`` parabolic congruence,
  the two lines coincide, ``"4d"`` degenerate congruence, every line lies in
  a plane or passes through a point of that plane (§5.4.2.2). §5.1.2 calls
  "4c" the case of five lines meeting two skew lines, which §5.4.2.3 (and
  Hunt) calls 4b; this module follows §5.4 and Hunt;
* r = 3: ``"3a"`` two flat pencils sharing a line, ``"3b"`` a regulus,
  ``"3c"`` all the lines pass through one point (§5.4.2.1), ``"3d"`` all the
  lines lie in one plane;
* r = 2: ``"2"`` two lines (a flat pencil when they meet); r = 1: ``"1"``
  one line repeated.

A family of six independent lines is ``"regular"``.

**Numerics.** Moments are divided by a length L (the platform radius for a
platform) before any rank decision so that the units [m] do not bias it;
a singular value σ counts as zero when σ ≤ tol·σ_max. The witness tests
(is a screw a line, does a quadratic form vanish) compare normalised
quadratic values, in [0, 1], with √tol. Exact data work with the default
tol = 1e-9; the report's printed matrices (five digits) need about 1e-4.
Every basis and sign returned (null twists, reciprocal screws, axes, lines
met, plane normals) is canonical (:mod:`.subspace`): a function of the
lines, not of the basis LAPACK happens to pick on a given machine.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from typing import Any

import numpy as np

from .._checks import as_array, as_positive, as_scalar, readonly
from ..errors import ConfigurationError, NonFiniteError, NotALineError
from ..geometry import Geometry
from ..kinematics import inverse_jacobian
from ..kinematics._kernels import pose_matrix_fast
from . import subspace
from .quantities import characteristic_length, manipulability_of

__all__ = [
    "DEFAULT_TOLERANCE",
    "MAX_SEARCH_LINES",
    "PLUCKER_TOLERANCE",
    "TYPES",
    "LineSetClass",
    "NotALineError",
    "NullTwist",
    "SingularityIndices",
    "characteristic_length",
    "classify",
    "line_rank",
    "lines_from_points",
    "normalize_lines",
    "null_twists",
    "null_twists_of",
    "plucker_lines",
    "reciprocal_product",
    "singularity_indices",
    "translate_lines",
]

DEFAULT_TOLERANCE = 1e-9
"""Default relative tolerance on singular values (σ ≤ tol·σ_max is zero)."""

MAX_SEARCH_LINES = 12
"""Largest number of lines for which :func:`classify` searches every subset
for the smallest dependent family (2^N subsets)."""

TYPES: tuple[str, ...] = ("regular", "5a", "5b", "4a", "4b", "4c", "4d",
                          "3a", "3b", "3c", "3d", "2", "1")
"""Every type name :func:`classify` returns (see the module docstring)."""

PLUCKER_TOLERANCE = 1e-4
"""Largest accepted |p·q| / (|p|·|q|) for a raw 6-vector given as a line
(five-digit printed data reach 1e-5); the residue is projected out."""


# -- lines ------------------------------------------------------------------------------


def _tolerance(tol: Any) -> float:
    t = as_scalar(tol, "tol")
    if not 0.0 < t < 1.0:
        raise ConfigurationError(f"tol must be in (0, 1), got {t!r}", key="tol")
    return t


def _length(length: Any) -> float:
    return as_positive(length, "length", "m")


def normalize_lines(lines: Any) -> np.ndarray:
    """Validated (N, 6) lines (p, q) with unit directions |p| = 1.

    Args:
        lines: (N, 6) or (6,) rows (p, q): direction p (any non-zero length)
            and moment q [m × length of p] about some reference point.

    Returns:
        (N, 6) with each row divided by |p|, so that q is in [m].

    Raises:
        InputShapeError, NonFiniteError: bad array.
        NotALineError: |p| = 0 (lines at infinity are not accepted) or
            |p·q| > PLUCKER_TOLERANCE·|p|·|q| (the Plücker condition,
            §5.1.1); a smaller residue is removed (q ← q − (p·q)p/|p|²).
    """
    arr = lines
    if np.ndim(arr) == 1:
        arr = np.asarray(arr)[None]
    L = as_array(arr, "lines", (None, 6))
    if len(L) == 0:
        raise NotALineError(0, 0.0, 1.0, "number of lines")
    p, q = L[:, :3], L[:, 3:]
    pn = np.linalg.norm(p, axis=1)
    qn = np.linalg.norm(q, axis=1)
    scale = float(np.abs(L).max())
    bad = np.flatnonzero(pn <= 1e-12 * scale)
    if len(bad):
        i = int(bad[0])
        raise NotALineError(i, float(pn[i]), 1e-12 * scale, "|direction|")
    with np.errstate(invalid="ignore", divide="ignore"):
        plucker = np.where(qn > 0.0, np.abs(np.einsum("ij,ij->i", p, q)) / (pn * qn), 0.0)
    bad = np.flatnonzero(plucker > PLUCKER_TOLERANCE)
    if len(bad):
        i = int(bad[0])
        raise NotALineError(i, float(plucker[i]), PLUCKER_TOLERANCE,
                            "Plücker condition |p·q|/(|p||q|)")
    out = L / pn[:, None]
    out[:, 3:] -= np.einsum("ij,ij->i", out[:, :3], out[:, 3:])[:, None] * out[:, :3]
    return out


def lines_from_points(P: Any, Q: Any) -> np.ndarray:
    """(N, 6) unit lines through P_i and Q_i, moments about the origin [m].

    Args:
        P: (N, 3) or (3,) first points [m].
        Q: (N, 3) or (3,) second points [m], distinct from P.
    """
    Pa = as_array(np.atleast_2d(np.asarray(P, dtype=float)), "P", (None, 3))
    Qa = as_array(np.atleast_2d(np.asarray(Q, dtype=float)), "Q", (len(Pa), 3))
    d = Qa - Pa
    n = np.linalg.norm(d, axis=1)
    bad = np.flatnonzero(n <= 1e-12 * max(1.0, float(np.abs(Pa).max())))
    if len(bad):
        i = int(bad[0])
        raise NotALineError(i, float(n[i]), 1e-12, "distance between the two points [m]")
    u = d / n[:, None]
    return np.hstack([u, np.cross(Pa, u)])


def translate_lines(lines: Any, point: Any) -> np.ndarray:
    """Lines (N, 6) with their moments moved to ``point`` [m].

    A moment q about the current origin becomes q − point × p about
    ``point`` (given in the current frame).
    """
    L = as_array(np.atleast_2d(np.asarray(lines, dtype=float)), "lines", (None, 6))
    c = as_array(point, "point", (3,))
    out = L.copy()
    out[:, 3:] -= np.cross(c, L[:, :3])
    return out


def reciprocal_product(a: Any, b: Any) -> np.ndarray:
    """p_a·q_b + q_a·p_b of screws or lines (…, 6) [m]: zero for two lines
    that meet or are parallel; the virtual power of a wrench on a twist when
    one is written (force, moment) and the other (ω, v) (§5.1.1)."""
    A = np.asarray(a, dtype=float)
    B = np.asarray(b, dtype=float)
    return np.asarray(np.einsum("...i,...i->...", A[..., :3], B[..., 3:])
                      + np.einsum("...i,...i->...", A[..., 3:], B[..., :3]))


def _pose_lines(geometry: Geometry, pose: Any) -> tuple[np.ndarray, np.ndarray]:
    """(Jinv, C) at a validated pose; raises if a leg has zero length."""
    H = pose_matrix_fast(pose)
    J = inverse_jacobian(geometry, H)
    if not np.isfinite(J).all():
        raise NonFiniteError("inverse Jacobian (a leg of zero length?)", J)
    return J, H[:3, 3].copy()


def plucker_lines(geometry: Geometry, pose: Any, about: Any = None) -> np.ndarray:
    """The six leg lines (6, 6): row i is (n_i, m_i), world axes.

    n_i is the unit vector from A_i to B_i; m_i is its moment [m] about
    ``about`` (a world point [m]); by default about the platform centre C,
    so that the rows are those of the inverse Jacobian, m_i = CB_i × n_i
    (§4.1.1). ``about=(0, 0, 0)`` takes the moments about the base origin.
    """
    J, c = _pose_lines(geometry, pose)
    if about is None:
        return J
    o = as_array(about, "about", (3,))
    return translate_lines(J, o - c)


def _scaled(lines: np.ndarray, length: float) -> np.ndarray:
    out = lines.copy()
    out[:, 3:] /= length
    return out


def _default_length(lines: np.ndarray) -> float:
    d = float(np.linalg.norm(lines[:, 3:], axis=1).max())
    return d if d > 1e-12 else 1.0


def line_rank(lines: Any, tol: float = DEFAULT_TOLERANCE, length: float | None = None) -> int:
    """Rank of a set of lines (N, 6), as the number of singular values of
    [p, q/L] above tol·σ_max.

    Args:
        lines: (N, 6) lines (p, q), moments [m] about any common point.
        tol: relative tolerance on the singular values.
        length: L [m]; default the largest distance of a line from the
            moments' reference point (1 m if every line passes through it).
    """
    L = normalize_lines(lines)
    ell = _default_length(L) if length is None else _length(length)
    s = np.linalg.svd(_scaled(L, ell), compute_uv=False)
    return int(np.count_nonzero(s > _tolerance(tol) * s[0]))


# -- classification ---------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class LineSetClass:
    """Grassmann-geometry class of a set of lines (§5.1, §5.4).

    Points, planes and lines are in the frame of the input lines, the
    origin being the moments' reference point (the base frame for
    ``classify(geometry, pose)``). Arrays are read-only.

    Attributes:
        type: one of :data:`TYPES`.
        rank: rank of the whole set (6 for a regular platform pose).
        lines: 0-based indices of the lines forming the degenerate variety
            (every line in the span of the smallest dependent family); all
            the lines for ``"regular"``.
        variety_rank: rank of that variety (the digit of ``type``).
        point: (3,) [m] the common point (3c), the point of the plane every
            other line passes through (4d), the centre of a flat pencil (2);
            None when it does not apply or lies at infinity.
        plane: (4,) (n, d): unit normal n and offset d [m] of the plane
            n·X = d holding the lines (3d, 4d, 2), n_z > 0 (n_x > 0 for a
            vertical plane, then n_y); None otherwise.
        lines_met: lines (6,) met by every line of the variety: the line of
            a special complex (5b), the two skew lines (4b), the double
            line (4c), the common line of the two pencils (3a).
        pitch: pitch [m/rad] of the complex's reciprocal screw (5a; 0 for
            5b); None below rank 5.
        axis: (6,) the complex's axis as a unit line (5a, 5b); None
            otherwise.
        reciprocal: (6 − variety_rank, 6) an orthonormal basis (in the
            scaled coordinates) of the screws (s, s₀) reciprocal to the
            variety, unscaled back to [1, m]: the canonical basis of
            :mod:`.subspace`, whose axes are taken in the order s_x, s_y,
            s_z, s₀_x, s₀_y, s₀_z (the null twists' order ω, v), so that it
            does not depend on the SVD's choice. The signs of ``axis`` and
            ``lines_met`` follow from it.
        singular_values: (min(N, 6),) of the scaled set [p, q/L].
        length: L [m].
        tol: the relative tolerance used.
    """

    type: str
    rank: int
    lines: tuple[int, ...]
    variety_rank: int
    point: np.ndarray | None
    plane: np.ndarray | None
    lines_met: tuple[np.ndarray, ...]
    pitch: float | None
    axis: np.ndarray | None
    reciprocal: np.ndarray
    singular_values: np.ndarray
    length: float
    tol: float

    @property
    def singular(self) -> bool:
        """True when the set has rank below 6: for the six legs of a
        platform, a singular pose."""
        return self.rank < 6


def _klein(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Reciprocal-product Gram matrix of the columns of a and b (scaled)."""
    return np.asarray(a[:3].T @ b[3:] + a[3:].T @ b[:3])


def _span(S: np.ndarray, tau: float, tol: float) -> tuple[int, np.ndarray, np.ndarray]:
    """(rank, row-space basis (6, r), null-space basis (6, 6 − r)) of the
    scaled lines S, σ ≤ tau counting as zero: the canonical bases of
    :mod:`.subspace`, the null space (scaled twists (v, L·ω)) in the order
    ω_x, ω_y, ω_z, v_x, v_y, v_z."""
    r, rows, null, _ = subspace.svd_subspaces(S, tol, subspace.TWIST_ORDER, zero=tau)
    return r, rows, null


def _unscale(X: np.ndarray, length: float) -> np.ndarray:
    out = np.array(X, dtype=float)
    out[3:] *= length
    return out


def _as_line(v: np.ndarray, length: float) -> np.ndarray:
    """A scaled 6-vector (near a line) back to a unit line [1, m]."""
    u = _unscale(v, length)
    n = float(np.linalg.norm(u[:3]))
    if n <= 1e-12 * float(np.linalg.norm(u)):
        return u / float(np.linalg.norm(u))  # a line at infinity (0, q)
    u = u / n
    u[3:] -= (u[:3] @ u[3:]) * u[:3]  # enforce p·q = 0
    return u


def _common_point(lines: np.ndarray) -> np.ndarray | None:
    """The point X with X × p_i = q_i for every (unit) line, or None."""
    rows = []
    for p in lines[:, :3]:
        rows.append(np.array([[0.0, p[2], -p[1]], [-p[2], 0.0, p[0]], [p[1], -p[0], 0.0]]))
    A = np.vstack(rows)
    b = lines[:, 3:].reshape(-1)
    if np.count_nonzero(np.linalg.svd(lines[:, :3], compute_uv=False) > 1e-6) < 2:
        return None  # parallel lines: the point is at infinity
    X, *_ = np.linalg.lstsq(A, b, rcond=None)
    return np.asarray(X)


def _common_plane(lines: np.ndarray) -> np.ndarray | None:
    """(n, d) of the plane n·X = d holding every (unit) line, or None."""
    P = lines[:, :3]
    X0 = np.cross(P, lines[:, 3:])  # the point of each line nearest the origin
    # The plane's normal is orthogonal to every direction and every chord.
    M = np.vstack([P, X0[1:] - X0[0]])
    # The sign: n_z > 0 (n_x > 0 for a vertical plane, then n_y).
    n, s = subspace.least_singular_vector(M, (2, 0, 1))
    if s[1] < 1e-6 * max(1.0, s[0]):
        return None  # parallel collinear lines: no unique plane
    return np.concatenate([n, [float(np.mean(X0 @ n))]])


def _pencil(l1: np.ndarray, l2: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(centre, plane) of the flat pencil of two meeting unit lines."""
    both = np.vstack([l1, l2])
    return _common_point(both), _common_plane(both)




def _classify_rank5(N: np.ndarray, L: float, wtol: float) -> dict[str, Any]:
    S = N[:, 0]
    screw = np.concatenate([S[3:], S[:3]])  # (ω, v) → (s, s₀), scaled
    q = float(2.0 * screw[:3] @ screw[3:]) / float(screw @ screw)
    axis = _as_line(screw, L)
    if abs(q) <= wtol:
        return {"type": "5b", "lines_met": (axis,), "pitch": 0.0, "axis": axis}
    s, s0 = screw[:3], screw[3:] * L
    pitch = float(s @ s0) / float(s @ s)
    return {"type": "5a", "pitch": pitch, "axis": axis}


def _classify_rank4(N: np.ndarray, L: float, wtol: float) -> dict[str, Any]:
    screws = np.vstack([N[3:], N[:3]])  # columns (s, s₀), scaled, orthonormal
    G = _klein(screws, screws)
    lam, E = subspace.eigh(G, wtol, scale=1.0)  # ascending; |λ| ≤ 1; canonical
    small = np.abs(lam) <= wtol
    if small.all():  # every screw of the pencil is a line: two meeting lines
        a, b = (_as_line(screws @ E[:, k], L) for k in (0, 1))
        centre, plane = _pencil(a, b)
        return {"type": "4d", "point": centre, "plane": plane}
    if small.any():
        k = int(np.argmin(np.abs(lam)))
        return {"type": "4c", "lines_met": (_as_line(screws @ E[:, k], L),)}
    if lam[0] * lam[1] < 0.0:
        x = math.sqrt(-lam[0] / (lam[1] - lam[0]))
        y = math.sqrt(lam[1] / (lam[1] - lam[0]))
        d1 = screws @ (y * E[:, 0] + x * E[:, 1])
        d2 = screws @ (y * E[:, 0] - x * E[:, 1])
        return {"type": "4b", "lines_met": (_as_line(d1, L), _as_line(d2, L))}
    return {"type": "4a"}


def _classify_rank3(lines: np.ndarray, U: np.ndarray, L: float, wtol: float
                    ) -> dict[str, Any]:
    G = _klein(U, U)
    lam, E = subspace.eigh(G, wtol, scale=1.0)
    nonzero = np.abs(lam) > wtol
    count = int(np.count_nonzero(nonzero))
    if count == 0:  # a totally isotropic 3-space: a bundle or a planar field
        sd = np.linalg.svd(lines[:, :3], compute_uv=False)
        dir_rank = int(np.count_nonzero(sd > wtol * sd[0]))
        if dir_rank == 2:
            return {"type": "3d", "plane": _common_plane(lines)}
        return {"type": "3c", "point": _common_point(lines) if dir_rank == 3 else None}
    if count == 3:
        return {"type": "3b"}
    k = int(np.argmin(np.abs(lam)))
    return {"type": "3a", "lines_met": (_as_line(U @ E[:, k], L),)}


def _classify_rank2(lines: np.ndarray) -> dict[str, Any]:
    a, b = lines[0], lines[-1]
    for cand in lines[1:]:
        if np.linalg.norm(cand - a) > 1e-6 and np.linalg.norm(cand + a) > 1e-6:
            b = cand
            break
    if abs(float(reciprocal_product(a, b))) > 1e-6 * max(1.0, float(np.abs(lines).max())):
        return {"type": "2"}
    centre, plane = _pencil(a, b)
    return {"type": "2", "point": centre, "plane": plane}


def _variety(S: np.ndarray, tau: float, tol: float) -> tuple[int, list[int]]:
    """(rank, indices) of the variety of the smallest dependent family of
    the scaled lines S, closed under the lines in its span; (N, all) when
    the lines are independent."""
    n = len(S)
    if n > MAX_SEARCH_LINES:
        r, _, _ = _span(S, tau, tol)
        return r, list(range(n))
    best: list[int] | None = None
    best_rank = n
    for k in range(2, n + 1):
        for subset in itertools.combinations(range(n), k):
            r, B, _ = _span(S[list(subset)], tau, tol)
            if r >= k:
                continue
            residual = np.linalg.norm(S - (S @ B) @ B.T, axis=1)
            closure = [int(i) for i in np.flatnonzero(residual <= tau)]
            if best is None or len(closure) > len(best):
                best, best_rank = closure, r
        if best is not None:
            return best_rank, best
    return min(n, 6), list(range(n))


def _classify_lines(lines: np.ndarray, tol: float, L: float, search: bool) -> LineSetClass:
    S = _scaled(lines, L)
    sv = np.linalg.svd(S, compute_uv=False)
    tau = tol * float(sv[0])
    wtol = math.sqrt(tol)
    rank = int(np.count_nonzero(sv > tau))
    if search:
        vrank, idx = _variety(S, tau, tol)
    else:
        vrank, idx = rank, list(range(len(lines)))
    sub = lines[idx]
    r, U, N = _span(S[idx], tau, tol)
    fields: dict[str, Any]
    if vrank == 6 or (len(lines) >= 6 and rank == 6):
        fields = {"type": "regular"}
    elif r == 5:
        fields = _classify_rank5(N, L, wtol)
    elif r == 4:
        fields = _classify_rank4(N, L, wtol)
    elif r == 3:
        fields = _classify_rank3(sub, U, L, wtol)
    elif r == 2:
        fields = _classify_rank2(sub)
    else:
        fields = {"type": "1"}
    recip = np.vstack([N[3:], N[:3]]).T if N.size else np.zeros((0, 6))
    recip = np.array([_unscale(v, L) for v in recip]).reshape(-1, 6)
    met = tuple(readonly(m) for m in fields.get("lines_met", ()))
    return LineSetClass(
        type=fields["type"],
        rank=rank,
        lines=tuple(idx),
        variety_rank=r,
        point=readonly(fields.get("point")),
        plane=readonly(fields.get("plane")),
        lines_met=tuple(m for m in met if m is not None),
        pitch=fields.get("pitch"),
        axis=readonly(fields.get("axis")),
        reciprocal=readonly(recip),  # type: ignore[arg-type]
        singular_values=readonly(sv),  # type: ignore[arg-type]
        length=L,
        tol=tol,
    )


def _translated(c: LineSetClass, origin: np.ndarray) -> LineSetClass:
    """The class with its witnesses moved from moments about ``origin`` to
    moments about the frame's origin (points shifted by ``origin``)."""
    def line(x: np.ndarray | None) -> np.ndarray | None:
        if x is None:
            return None
        out = np.array(x)
        out[3:] += np.cross(origin, x[:3])
        return readonly(out)

    plane = None
    if c.plane is not None:
        plane = np.array(c.plane)
        plane[3] += float(plane[:3] @ origin)
    recip = np.array(c.reciprocal)
    if recip.size:
        recip[:, 3:] += np.cross(origin, recip[:, :3])
    return dataclasses.replace(
        c,
        point=None if c.point is None else readonly(c.point + origin),
        plane=readonly(plane),
        lines_met=tuple(x for x in (line(m) for m in c.lines_met) if x is not None),
        axis=line(c.axis),
        reciprocal=readonly(recip),  # type: ignore[arg-type]
    )


def classify(lines_or_geometry: Any, pose: Any = None, *, tol: float = DEFAULT_TOLERANCE,
             length: float | None = None, search: bool = True) -> LineSetClass:
    """Grassmann-geometry class of a set of lines or of a platform's legs at
    a pose (§5.1, §5.4).

    The smallest dependent family of lines is searched (every subset, for up
    to :data:`MAX_SEARCH_LINES` lines), closed with every line in its span;
    its rank and type name the singularity (e.g. four legs through one
    point: ``"3c"`` even though the six legs have rank 5, §5.4.2.1). Without
    any dependency, six or more lines are ``"regular"`` and fewer lines are
    classified by their span.

    Args:
        lines_or_geometry: (N, 6) lines (p, q) (p of any non-zero length,
            moments q [m] about the frame's origin), or a
            :class:`~gauche_pin.geometry.Geometry`.
        pose: the platform pose, with a geometry (SE3 or 4×4); witnesses are
            then in the base frame [m].
        tol: relative tolerance on singular values (√tol for the witness
            tests); about 1e-4 for five-digit data.
        length: L [m] dividing the moments; default the platform radius
            (:func:`characteristic_length`) or, for raw lines, the largest
            distance of a line from the origin.
        search: if True (default), name the smallest dependent family; if
            False, classify the span of all the lines (e.g. the six legs of
            Hunt's MSSM pose as ``"5b"`` although four of them are coplanar,
            or five TSSM legs as the ``"4b"`` congruence of §5.4.2.3 although
            four of them already form a ``"3a"``).

    Raises:
        InputShapeError, NonFiniteError, NotALineError: bad lines.
        NotARotationError, InvalidPoseError: bad pose.
        ConfigurationError: tol outside (0, 1), length ≤ 0, or a geometry
            without a pose.
    """
    t = _tolerance(tol)
    if isinstance(lines_or_geometry, Geometry):
        if pose is None:
            raise ConfigurationError("classify(geometry, pose): the pose is missing",
                                     key="pose")
        J, c = _pose_lines(lines_or_geometry, pose)
        L = characteristic_length(lines_or_geometry) if length is None else _length(length)
        return _translated(_classify_lines(J, t, L, search), c)
    if pose is not None:
        raise ConfigurationError("classify(lines): a pose only goes with a Geometry",
                                 key="pose")
    lines = normalize_lines(lines_or_geometry)
    L = _default_length(lines) if length is None else _length(length)
    return _classify_lines(lines, t, L, search)


# -- null twists ------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class NullTwist:
    """A twist of the platform with zero leg speeds (§5.4), world axes.

    Attributes:
        twist: (6,) (v, ω) at C, |(v, ω)| = 1 [m, rad] (any multiple is a
            null twist too). Its sign and, in a null space of several
            dimensions, the basis are canonical (:mod:`.subspace`): see
            :func:`null_twists_of`.
        axis: (3,) unit direction of the screw axis (of v for a pure
            translation).
        pitch: ω·v/|ω|² [m/rad]; ∞ for a pure translation; 0 for a pure
            rotation. The lead per turn is 2π·pitch.
        point: (3,) [m] the point of the axis nearest C, base frame (C
            itself for a pure translation).
    """

    twist: np.ndarray
    axis: np.ndarray
    pitch: float
    point: np.ndarray

    @property
    def lead(self) -> float:
        """Translation per turn, 2π·pitch [m] (the report's "pas", §5.4.1.2)."""
        return 2.0 * math.pi * self.pitch


def _null_twist(t: np.ndarray, centre: np.ndarray, wtol: float) -> NullTwist:
    t = t / float(np.linalg.norm(t))
    v, w = t[:3], t[3:]
    wn = float(np.linalg.norm(w))
    if wn <= wtol * float(np.linalg.norm(v)):
        axis, pitch, point = v / float(np.linalg.norm(v)), math.inf, centre.copy()
    else:
        axis = w / wn
        pitch = float(w @ v) / wn**2
        point = centre + np.cross(w, v) / wn**2
    for a in (t, axis, point):
        a.setflags(write=False)
    return NullTwist(t, axis, pitch, point)


def null_twists_of(Jinv: Any, *, center: Any = (0.0, 0.0, 0.0), length: float = 0.1,
                   tol: float = DEFAULT_TOLERANCE) -> list[NullTwist]:
    """Null twists of a given inverse Jacobian (6, 6) (rows (n_i, CB_i × n_i),
    moments [m]); C is at ``center`` [m] (base frame).

    The moment columns are divided by ``length`` [m] before the SVD; a
    singular value below tol·σ_max spans a null twist. With several, they
    are an orthonormal basis, in the scaled coordinates (v, L·ω), of the null
    space: any combination is a null twist.

    The basis is the canonical one of :func:`.subspace.canonical_basis`, the
    axes taken in the order ω_x, ω_y, ω_z, v_x, v_y, v_z (scaled
    coordinates): twist j has a positive component along its axis and none
    (at most √tol) along the axes before it. It depends on the null space
    only, not on the SVD's choice: the three rotations about the common
    point of the 60°-regular SSM (§5.4.1.1) come out about axes parallel to
    x, y and z, and a single null twist has the sign that makes its first
    component above √tol in that order positive (ω_z for Fichter's screw
    about z).
    """
    J = as_array(Jinv, "Jinv", (6, 6))
    c = as_array(center, "center", (3,))
    L = _length(length)
    t = _tolerance(tol)
    Js = J.copy()
    Js[:, 3:] /= L
    N = subspace.null_space(Js, t, subspace.TWIST_ORDER)
    out = []
    for k in range(N.shape[1]):
        x = N[:, k].copy()
        x[3:] /= L  # back to (v, ω) [m, rad]
        out.append(_null_twist(x, c, math.sqrt(t)))
    return out


def null_twists(geometry: Geometry, pose: Any, tol: float = DEFAULT_TOLERANCE
                ) -> list[NullTwist]:
    """The twists (v, ω) of C with zero leg speeds at ``pose``, Jinv·t = 0
    (§5.4): empty at a regular pose; one at a complex singularity (the
    Fichter screw, §5.4.1.2), three for the 60°-regular SSM at zero Euler
    angles (§5.4.1.1).

    Args:
        geometry: the platform.
        pose: SE3 or 4×4 pose.
        tol: a singular value of Jinv (moment columns divided by the
            platform radius) below tol·σ_max is zero.
    """
    J, c = _pose_lines(geometry, pose)
    return null_twists_of(J, center=c, length=characteristic_length(geometry), tol=tol)


# -- distance to a singularity ----------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class SingularityIndices:
    """Distance-to-singularity indices at a pose (§5.3).

    Attributes:
        manipulability: |det Jinv| [m³] (§5.3), zero on a singularity.
        min_singular_value: smallest singular value of Jinv with its moment
            columns divided by ``length`` (dimensionless).
        condition_number: σ_max/σ_min of that scaled Jinv (∞ when singular).
        rank: number of singular values above DEFAULT_TOLERANCE·σ_max.
        length: the scaling length [m] (the platform radius by default).
    """

    manipulability: float
    min_singular_value: float
    condition_number: float
    rank: int
    length: float


def singularity_indices(geometry: Geometry, pose: Any, length: float | None = None
                        ) -> SingularityIndices:
    """|det Jinv|, the smallest singular value and the condition number of
    Jinv at ``pose`` (§5.3), moments scaled by ``length`` [m] (default the
    platform radius, :func:`characteristic_length`)."""
    J, _ = _pose_lines(geometry, pose)
    L = characteristic_length(geometry) if length is None else _length(length)
    Js = J.copy()
    Js[:, 3:] /= L
    s = np.linalg.svd(Js, compute_uv=False)
    cond = math.inf if s[-1] <= 0.0 else float(s[0] / s[-1])
    return SingularityIndices(
        manipulability=float(manipulability_of(J)[0]),
        min_singular_value=float(s[-1]),
        condition_number=cond,
        rank=int(np.count_nonzero(s > DEFAULT_TOLERANCE * s[0])),
        length=L,
    )
