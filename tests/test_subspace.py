"""Canonical bases of degenerate subspaces (gauche_pin.analysis.subspace), and
the reproduction document's independence of the basis LAPACK picks.

The decompositions are replaced by perturbed ones that are just as valid,
V·Q for a random orthogonal Q inside each cluster of equal eigenvalues or
singular values (a random sign for a simple one), the way another CPU, BLAS
kernel or thread count may return them. Seeded randomness only.
"""

from __future__ import annotations

import difflib
import pickle
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from scipy.linalg import expm

import gauche_pin as gp
from gauche_pin import families
from gauche_pin.analysis import quantities as qt
from gauche_pin.analysis import reproduction as rp
from gauche_pin.analysis import singularity as sg
from gauche_pin.analysis import subspace as ss
from gauche_pin.analysis.plots import REPORT_FIGURES
from gauche_pin.analysis.report_cases import report_cases
from gauche_pin.errors import ConfigurationError, GauchePinError, NonFiniteError
from gauche_pin.kinematics import inverse_jacobian
from gauche_pin.poses import pose_from_coordinates

SEED = 1003
REAL_SVD = ss._svd
REAL_EIGH = ss._eigh


def random_orthogonal(rng: np.random.Generator, k: int) -> np.ndarray:
    """A random (k, k) orthogonal matrix, reflections included."""
    Q, R = np.linalg.qr(rng.normal(size=(k, k)))
    Q = Q * np.sign(np.diag(R))
    if rng.random() < 0.5:
        Q[:, 0] = -Q[:, 0]
    return Q


def groups(values: np.ndarray, scale: float) -> list[np.ndarray]:
    """Consecutive values equal within 1e-12·scale: what a decomposition may
    mix (a subset of the clusters the canonical bases are built on)."""
    cuts = np.flatnonzero(np.abs(np.diff(values)) > 1e-12 * scale) + 1
    return np.split(np.arange(len(values)), cuts)


class Perturbed:
    """``_svd`` and ``_eigh`` returning another valid decomposition."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.mixed = 0  # clusters of two or more vectors rotated

    def _mix(self, c: np.ndarray) -> np.ndarray:
        Q = random_orthogonal(self.rng, len(c))
        self.mixed += len(c) > 1
        return Q

    def svd(self, A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        U, s, Vt = REAL_SVD(A)
        U, Vt = U.copy(), Vt.copy()
        # The rows of Vt beyond len(s) have singular value 0.
        full = np.concatenate([s, np.zeros(len(Vt) - len(s))])
        for c in groups(full, float(s[0]) if len(s) and s[0] > 0 else 1.0):
            Q = self._mix(c)
            Vt[c] = Q.T @ Vt[c]
            if c[-1] < len(s):  # U·S·Vt unchanged
                U[:, c] = U[:, c] @ Q
        return U, s, Vt

    def eigh(self, A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        w, V = REAL_EIGH(A)
        V = V.copy()
        for c in groups(w, max(float(np.abs(w).max()), 1.0)):
            V[:, c] = V[:, c] @ self._mix(c)
        return w, V


def perturb(monkeypatch: pytest.MonkeyPatch, seed: int) -> Perturbed:
    p = Perturbed(seed)
    monkeypatch.setattr(ss, "_svd", p.svd)
    monkeypatch.setattr(ss, "_eigh", p.eigh)
    return p


def without_canonical_bases(monkeypatch: pytest.MonkeyPatch) -> None:
    """The decompositions' vectors as they come (the code before the fix)."""
    def basis(V: Any, order: Any = None, tol: float = 0.0) -> np.ndarray:
        return np.array(V, dtype=float)

    def sign(v: Any, order: Any = None, tol: float = 0.0) -> np.ndarray:
        return np.array(v, dtype=float)

    monkeypatch.setattr(ss, "canonical_basis", basis)
    monkeypatch.setattr(ss, "canonical_sign", sign)


def random_subspace(rng: np.random.Generator, n: int, k: int) -> np.ndarray:
    return np.linalg.qr(rng.normal(size=(n, k)))[0]


# -- the rule ----------------------------------------------------------------------------


def test_canonical_basis_depends_on_the_subspace_only() -> None:
    rng = np.random.default_rng(SEED)
    for n, k in ((6, 1), (6, 2), (6, 3), (6, 5), (4, 4)):
        V = random_subspace(rng, n, k)
        C = ss.canonical_basis(V, ss.TWIST_ORDER if n == 6 else None)
        for _ in range(3):
            other = ss.canonical_basis(V @ random_orthogonal(rng, k),
                                       ss.TWIST_ORDER if n == 6 else None)
            np.testing.assert_allclose(other, C, atol=1e-13)
        np.testing.assert_allclose(C.T @ C, np.eye(k), atol=1e-14)
        np.testing.assert_allclose(C @ C.T, V @ V.T, atol=1e-14)  # the same span
        # Echelon form in the priority order: a generic subspace keeps the
        # first k axes; vector j is positive along axis j, zero along those
        # before it.
        order = ss.TWIST_ORDER if n == 6 else tuple(range(n))
        for j in range(k):
            assert C[order[j], j] > 0.01
            np.testing.assert_allclose(C[list(order[:j]), j], 0.0, atol=1e-14)


def test_axes_nearly_orthogonal_to_the_subspace_are_skipped() -> None:
    # span{e4, e0 + 1e-9·e3}: ω_x (axis 3) projects to 1e-9 < √tol, skipped.
    V = np.zeros((6, 2))
    V[4, 0] = 1.0
    V[[0, 3], 1] = 1.0, 1e-9
    V[:, 1] /= np.linalg.norm(V[:, 1])
    C = ss.canonical_basis(V[:, ::-1], ss.TWIST_ORDER)
    np.testing.assert_allclose(C[:, 0], np.eye(6)[4], atol=1e-15)  # ω_y first
    np.testing.assert_allclose(C[:, 1], V[:, 1], atol=1e-15)  # then v_x
    # A 1-D subspace: the sign makes the first component above √tol positive.
    v = np.array([1e-12, -0.6, 0.8, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(ss.canonical_basis(-v[:, None])[:, 0], -v / np.linalg.norm(v))
    np.testing.assert_allclose(ss.canonical_sign(v), -v)
    np.testing.assert_allclose(ss.canonical_sign(-v, order=(2, 1, 0, 3, 4, 5)), v)
    assert ss.canonical_basis(np.zeros((6, 0))).shape == (6, 0)


def test_clusters_and_eigh() -> None:
    got = ss.clusters([1.0, 1.0 + 1e-12, 2.0, 2.0, 3.0])
    assert [c.tolist() for c in got] == [[0, 1], [2, 3], [4]]
    assert [c.tolist() for c in ss.clusters([1.0, 1.1], tol=0.2)] == [[0, 1]]
    rng = np.random.default_rng(SEED + 1)
    Q = random_orthogonal(rng, 5)
    A = Q @ np.diag([1.0, 1.0, 2.0, 3.0, 3.0]) @ Q.T
    A = (A + A.T) / 2
    w, V = ss.eigh(A)
    np.testing.assert_allclose(A @ V, V * w, atol=1e-13)
    np.testing.assert_allclose(V.T @ V, np.eye(5), atol=1e-14)
    for seed in range(3):
        p = Perturbed(seed)
        ww, U = p.eigh(A)
        assert p.mixed == 2
        for c in ss.clusters(ww):
            np.testing.assert_allclose(ss.canonical_basis(U[:, c]), V[:, c], atol=1e-12)


def test_bad_input_raises_typed_errors() -> None:
    V = np.eye(6)[:, :2]
    with pytest.raises(ConfigurationError, match="permutation"):
        ss.canonical_basis(V, order=(0, 1, 2))
    with pytest.raises(ConfigurationError, match="orthonormal"):
        ss.canonical_basis(2.0 * V)
    with pytest.raises(ConfigurationError, match="tol"):
        ss.canonical_basis(V, tol=0.0)
    with pytest.raises(NonFiniteError):
        ss.null_space(np.full((6, 6), np.nan))
    # No axis projects above √0.99 onto this line: the basis cannot be built.
    with pytest.raises(ss.SubspaceError, match="found 0 of 1") as info:
        ss.canonical_basis(np.full((4, 1), 0.5), tol=0.99)
    err = info.value
    assert isinstance(err, GauchePinError) and isinstance(err, ArithmeticError)
    assert (err.dimension, err.found) == (1, 0)
    assert str(pickle.loads(pickle.dumps(err))) == str(err)


# -- the cases of the documents: clean and well-conditioned ---------------------------------


def case_null_spaces() -> list[tuple[str, np.ndarray]]:
    """(name, scaled Jinv) of every singular case of docs/reproduction.md."""
    out = []
    for case in report_cases():
        J = inverse_jacobian(case.geometry, pose_from_coordinates(case.coordinates))
        J[:, 3:] /= sg.characteristic_length(case.geometry)
        out.append((case.key, J))
    return out


def test_canonical_null_spaces_are_well_conditioned() -> None:
    """A rotation of the null space by 1e-8 moves its canonical basis by
    little more (the kept projections are far from √tol), for every singular
    case of the report and for the stiffness's degenerate pairs."""
    rng = np.random.default_rng(SEED + 2)
    eps = 1e-8
    spaces = []
    for name, J in case_null_spaces():
        N = ss.null_space(J, order=ss.TWIST_ORDER)
        assert N.shape[1] == (3 if name == "ssm_regular" else 1), name
        spaces.append((name, N))
    g = gp.main_gauche()
    d = np.array([1, 1, 1, 1e2, 1e2, 1e2])
    for where, pose in (("nominal", g.nominal_pose), ("psi50", gp.report_pose(0, 0, 50.99, 50))):
        K = qt.stiffness(g, pose)
        w, U = ss.eigh(d[:, None] * K * d[None, :], order=ss.TWIST_ORDER)
        for c in ss.clusters(w):
            spaces.append((f"K {where} {w[c[0]]:.4g}", U[:, c]))
    assert [N.shape[1] for name, N in spaces if name.startswith("K")] == [2, 1, 1, 2] * 2
    for name, N in spaces:
        S = rng.normal(size=(6, 6))
        R = expm(eps * (S - S.T))
        moved = ss.canonical_basis(R @ N, ss.TWIST_ORDER)
        shift = float(np.abs(moved - ss.canonical_basis(N, ss.TWIST_ORDER)).max())
        assert shift < 200 * eps, (name, shift)


def test_regular_ssm_null_twists_are_rotations_about_x_y_z() -> None:
    """§5.4.1.1: the three rotations about the common point, about axes
    parallel to x, y and z whatever the SVD's basis."""
    g = families.regular(0.15, 0.0627, 0.45)
    pose = gp.report_pose(0.0, 0.0, 45.0, 0.0, 0.0, 0.0)
    common = sg.classify(g, pose).point
    expected = None
    for seed in range(4):
        with pytest.MonkeyPatch.context() as mp:
            perturb(mp, seed)
            twists = sg.null_twists(g, pose)
        axes = np.array([t.axis for t in twists])
        np.testing.assert_allclose(axes, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(twists[0].point, common, atol=1e-12)
        np.testing.assert_allclose(twists[1].point, common, atol=1e-12)
        stack = np.array([t.twist for t in twists])
        if expected is None:
            expected = stack
        np.testing.assert_allclose(stack, expected, atol=1e-13)


def test_stiffness_modes_are_canonical() -> None:
    """The nominal pairs 35.05 ×2 and 135166 ×2: the first vector of each
    pair has ω_x > 0 and no ω_y, the second ω_y > 0, whatever LAPACK gives."""
    g = gp.main_gauche()
    ref = qt.stiffness_modes(g, g.nominal_pose).twists
    for j in (0, 4):
        assert ref[3, j] > 0 and abs(ref[4, j]) < 1e-12
        assert ref[4, j + 1] > 0 and abs(ref[3, j + 1]) < 1e-12
    for seed in range(3):
        with pytest.MonkeyPatch.context() as mp:
            p = perturb(mp, seed)
            modes = qt.stiffness_modes(g, g.nominal_pose)
        assert p.mixed == 2
        np.testing.assert_allclose(modes.twists, ref, atol=1e-12 * np.abs(ref).max())
    with pytest.MonkeyPatch.context() as mp:
        perturb(mp, 0)
        without_canonical_bases(mp)
        raw = qt.stiffness_modes(g, g.nominal_pose).twists
    assert np.abs(raw[:, :2] - ref[:, :2]).max() > 1e-3


# -- the document ----------------------------------------------------------------------------


def figure_data() -> list[np.ndarray]:
    g = gp.main_gauche()
    return [f.compute(g).rounded().values for f in REPORT_FIGURES]


def render() -> str:
    figures = [(f.number, f.caption, f"figures/{f.filename}") for f in REPORT_FIGURES]
    return rp.render(rp.checks(), figures)


def changed(a: str, b: str) -> list[str]:
    return [x for x in difflib.unified_diff(a.splitlines(), b.splitlines(), n=0, lineterm="")
            if x[:1] in "+-" and x[:3] not in ("+++", "---")]


def run(monkeypatch: pytest.MonkeyPatch, seed: int, make: Callable[[], Any]) -> tuple[Any, int]:
    with monkeypatch.context() as mp:
        p = perturb(mp, seed)
        return make(), p.mixed


def test_the_document_does_not_depend_on_the_decompositions_basis(
        monkeypatch: pytest.MonkeyPatch) -> None:
    baseline, figures = render(), figure_data()
    for seed in (SEED, SEED + 1):
        (text, data), mixed = run(monkeypatch, seed, lambda: (render(), figure_data()))
        assert mixed >= 10  # degenerate clusters were really mixed
        assert changed(baseline, text) == []
        assert text == baseline
        for a, b in zip(figures, data, strict=True):
            np.testing.assert_array_equal(a, b)
    # Without the canonical bases the same perturbations change the text:
    # the test can fail.
    raws = []
    for seed in (SEED, SEED + 1):
        with monkeypatch.context() as mp:
            without_canonical_bases(mp)
            raw, _ = run(mp, seed, render)
        raws.append(raw)
        diff = changed(baseline, raw)
        assert any("ssm_regular: number of null twists" in x for x in diff)
    assert raws[0] != raws[1]
