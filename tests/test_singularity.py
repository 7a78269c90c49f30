"""Tests of gauche_pin.analysis.singularity (RR-1003 chapter 5).

Truths used here are independent of the code under test: lines built by
construction, closed-form witnesses, J⁻¹·t = 0 checked directly, and the
report's printed matrices (§5.4).

The report's TSSM/MSSM examples (§5.4.2, §5.4.3) print J⁻¹ only, not the
geometry or the pose. Both were back-solved from the printed matrices and
live in :mod:`gauche_pin.analysis.report_cases` (moments about C:
m_i = (A_i − C) × n_i is linear in C once the base joints are known; the
platform joints are the intersections of the leg pairs; the rotation is a
Kabsch fit). Here each case's defining condition, its printed J⁻¹ and its
classification are checked independently. Findings:

* the TSSM base is the §3.2.3 joint table *as printed*, the MSSM base is
  (±9.700, 9.100) and (0, −13.300) cm, and both platforms are the same
  isosceles triangle (0, 7.3), (±4.822, −5.480) cm. The platform angle
  u = asin(4.822/7.3) = 41.3° differs from the base's, so ``families.tssm``
  and ``families.mssm`` (one u for both, eqs 5.7-5.14) cannot re-create the
  printed cases; they are built with :class:`Geometry` directly, legs in the
  printed row order;
* the poses come out with round angles, e.g. (47°, 48°, 0°) for 3c,
  ψ = φ = −140° for the first TSSM 5a, θ = 90° for the second, and (40°, 40°,
  40°) with z0 = 9.412, −21.218 and 1.206 cm, the three roots of the MSSM
  5a cubic (§5.4.3.2). Each pose is then refined so that its defining
  condition holds exactly.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import gauche_pin as gp
from gauche_pin import families
from gauche_pin.analysis import report_cases as rc
from gauche_pin.analysis import singularity as sg
from gauche_pin.analysis.report_cases import PLATFORM_TRIANGLE, world_legs
from gauche_pin.errors import (
    ConfigurationError,
    GauchePinError,
    InputShapeError,
    NonFiniteError,
    NotARotationError,
)
from gauche_pin.kinematics import inverse_jacobian

CM = 1e-2

# -- helpers ------------------------------------------------------------------------------


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def line(point: np.ndarray, direction: np.ndarray) -> np.ndarray:
    d = unit(np.asarray(direction, dtype=float))
    return np.concatenate([d, np.cross(point, d)])


def same_line(a: np.ndarray, b: np.ndarray, tol: float = 1e-7) -> bool:
    """Equal as lines (up to sign); a and b unit-direction Plücker vectors."""
    return min(np.abs(a - b).max(), np.abs(a + b).max()) < tol


def on_line(X: np.ndarray, L: np.ndarray, tol: float = 1e-9) -> bool:
    return float(np.linalg.norm(np.cross(X, L[:3]) - L[3:])) < tol


def in_plane(X: np.ndarray, Y: np.ndarray, n1: np.ndarray, n2: np.ndarray) -> float:
    """Signed volume: zero iff X lies in the plane through Y spanned by n1, n2."""
    return float(np.linalg.det(np.array([X - Y, n1, n2])))


def through(X: np.ndarray, A: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Zero iff the line (A, n) passes through X."""
    return np.cross(X - A, n)


def same_rows(J: np.ndarray, P: np.ndarray) -> float:
    """Largest |difference| between J and the printed P [cm moments]."""
    return float(np.abs((J - P) * [1, 1, 1, 100, 100, 100]).max())


def case(key: str) -> rc.ReportCase:
    (c,) = [c for c in rc.report_cases() if c.key == key]
    return c


@pytest.fixture(scope="module")
def report_tssm() -> gp.Geometry:
    return rc.report_tssm()


@pytest.fixture(scope="module")
def report_mssm() -> gp.Geometry:
    return rc.report_mssm()


# -- Plücker lines, rank --------------------------------------------------------------------


def test_plucker_lines_are_jinv_rows_and_move_with_the_origin(geometry: gp.Geometry) -> None:
    pose = gp.report_pose(2.0, -3.0, 48.0, 10.0, 5.0, -7.0)
    L = sg.plucker_lines(geometry, pose)
    np.testing.assert_allclose(L, inverse_jacobian(geometry, pose), atol=1e-15)
    L0 = sg.plucker_lines(geometry, pose, about=np.zeros(3))
    A = geometry.base_points
    B = A + 0.3 * L0[:, :3]
    np.testing.assert_allclose(L0, sg.lines_from_points(A, B), atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(L0[:, :3], axis=1), 1.0)
    np.testing.assert_allclose(np.einsum("ij,ij->i", L0[:, :3], L0[:, 3:]), 0.0, atol=1e-15)
    np.testing.assert_allclose(sg.translate_lines(L0, pose.translation), L, atol=1e-14)


def test_line_rank_is_independent_of_the_moment_origin() -> None:
    rng = np.random.default_rng(0)
    P = rng.normal(size=(6, 3))
    L = sg.lines_from_points(P, P + rng.normal(size=(6, 3)))
    for origin in (np.zeros(3), np.array([5.0, -3.0, 2.0])):
        M = sg.translate_lines(L, origin)
        assert sg.line_rank(M) == 6
        assert sg.line_rank(M[:4]) == 4
        M2 = np.vstack([M[:4], -M[1]])  # the same line, reversed
        assert sg.line_rank(M2) == 4
    assert sg.reciprocal_product(L[0], L[0]) == pytest.approx(0.0, abs=1e-15)


# -- Fichter --------------------------------------------------------------------------------


def test_fichter_null_twist(geometry: gp.Geometry) -> None:
    pose = gp.report_pose(0.0, 0.0, 50.99, 90.0, 0.0, 0.0)
    twists = sg.null_twists(geometry, pose)
    assert len(twists) == 1
    t = twists[0]
    J = inverse_jacobian(geometry, pose)
    assert np.abs(J @ t.twist).max() < 1e-14  # independent check: zero leg speeds
    assert np.linalg.norm(t.twist) == pytest.approx(1.0)
    assert abs(t.pitch) == pytest.approx(2.018 * CM, rel=1e-3)
    assert abs(t.lead) == pytest.approx(12.67 * CM, rel=1e-3)  # report §5.4.1.2
    assert abs(t.lead) == pytest.approx(12.679 * CM, rel=1e-4)  # REPRODUCTION.md
    np.testing.assert_allclose(np.abs(t.axis), [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(t.point, [0, 0, 0.5099], atol=1e-12)  # on the z axis through C
    c = sg.classify(geometry, pose)
    assert (c.type, c.rank, c.lines) == ("5a", 5, tuple(range(6)))
    assert c.pitch == pytest.approx(t.pitch, rel=1e-9)
    assert same_line(c.axis, line(np.array([0.0, 0.0, 0.5099]), [0, 0, 1]))
    # Singular wherever C is (§5.4.1.2: "quelle que soit la position"); the
    # pitch then changes a little (2.006 cm/rad at (3, −2) cm).
    off = sg.null_twists(geometry, gp.report_pose(3.0, -2.0, 50.99, 90.0, 0.0, 0.0))
    assert len(off) == 1 and abs(off[0].pitch) == pytest.approx(2.0063 * CM, rel=1e-4)


def test_fichter_printed_matrix() -> None:
    P = case("fichter").printed
    twists = sg.null_twists_of(P, center=[0, 0, 0.5099], length=0.087, tol=1e-4)
    assert len(twists) == 1
    assert abs(twists[0].pitch) == pytest.approx(2.018 * CM, rel=1e-3)
    assert sg.classify(P, tol=1e-4).type == "5a"


# -- regular poses --------------------------------------------------------------------------


def test_regular_poses(geometry: gp.Geometry) -> None:
    from conftest import random_poses

    for pose in [geometry.nominal_pose, *random_poses(8, 11, geometry)]:
        c = sg.classify(geometry, pose)
        assert (c.type, c.rank, c.singular) == ("regular", 6, False)
        assert sg.null_twists(geometry, pose) == []
        idx = sg.singularity_indices(geometry, pose)
        assert idx.rank == 6 and idx.condition_number < 100.0 and idx.min_singular_value > 0.01
    idx = sg.singularity_indices(geometry, geometry.nominal_pose)
    J = inverse_jacobian(geometry, geometry.nominal_pose)
    assert idx.manipulability == pytest.approx(abs(np.linalg.det(J)), rel=1e-12)
    Js = J * [1, 1, 1, *[1 / idx.length] * 3]
    s = np.linalg.svd(Js, compute_uv=False)
    assert idx.condition_number == pytest.approx(s[0] / s[-1], rel=1e-12)


def test_indices_fall_towards_fichter(geometry: gp.Geometry) -> None:
    values = [sg.singularity_indices(geometry, gp.report_pose(0, 0, 50.99, psi, 0, 0))
              for psi in (0.0, 45.0, 80.0, 89.0, 90.0)]
    manip = [v.manipulability for v in values]
    assert all(a > b for a, b in itertools.pairwise(manip))
    assert values[-1].manipulability < 1e-15 and values[-1].rank == 5
    assert values[-2].condition_number > 10 * values[0].condition_number


# -- the 60°-regular SSM (§5.4.1.1) ---------------------------------------------------------


def test_regular_ssm_has_three_null_twists() -> None:
    R, r = 0.15, 0.0627
    g = families.regular(R, r, 0.45)
    for xyz in ((0.0, 0.0, 45.0), (3.0, -2.0, 40.0)):
        c0 = np.array(xyz) * CM
        pose = gp.report_pose(*xyz, 0.0, 0.0, 0.0)
        twists = sg.null_twists(g, pose)
        assert len(twists) == 3
        J = inverse_jacobian(g, pose)
        for t in twists:
            assert np.abs(J @ t.twist).max() < 1e-13
            assert t.pitch == pytest.approx(0.0, abs=1e-12)  # rotations about the point
        c = sg.classify(g, pose)
        assert (c.type, c.rank, c.variety_rank) == ("3c", 3, 3)
        # All the radial legs meet at R·C/(R − r), on the line through O and C.
        np.testing.assert_allclose(c.point, R * c0 / (R - r), atol=1e-12)
        for t in twists:
            d = c.point - t.point
            assert np.linalg.norm(np.cross(d, t.axis)) < 1e-12
    # One null direction remains away from zero angles (architecture singularity).
    assert len(sg.null_twists(g, gp.report_pose(0, 0, 45, 10, 5, 0))) == 1


def test_regular_ssm_printed_matrix() -> None:
    P = case("ssm_regular").printed
    c = sg.classify(P, tol=1e-5)
    assert (c.type, c.rank) == ("3c", 3)
    # Common point on the z axis, above C (the moments are about C).
    np.testing.assert_allclose(c.point[:2], 0.0, atol=1e-9)
    assert len(sg.null_twists_of(P, tol=1e-5)) == 3


# -- constructions --------------------------------------------------------------------------


RNG_SEED = 2024


def test_lines_through_a_point() -> None:
    rng = np.random.default_rng(RNG_SEED)
    X = np.array([0.1, -0.2, 0.3])
    L = np.array([line(X, rng.normal(size=3)) for _ in range(6)])
    c = sg.classify(L)
    assert (c.type, c.rank, c.lines) == ("3c", 3, tuple(range(6)))
    np.testing.assert_allclose(c.point, X, atol=1e-12)
    assert c.plane is None


def test_lines_in_a_plane() -> None:
    rng = np.random.default_rng(RNG_SEED + 1)
    n = unit(np.array([0.3, -0.4, 1.0]))
    d = 0.25
    e1 = unit(np.cross(n, [1.0, 0, 0]))
    e2 = np.cross(n, e1)
    L = []
    for _ in range(6):
        P = d * n + rng.normal() * e1 + rng.normal() * e2
        L.append(line(P, rng.normal() * e1 + rng.normal() * e2))
    c = sg.classify(np.array(L))
    assert (c.type, c.rank) == ("3d", 3)
    sign = np.sign(c.plane[:3] @ n)
    np.testing.assert_allclose(sign * c.plane, [*n, d], atol=1e-12)


def test_lines_meeting_two_skew_lines() -> None:
    rng = np.random.default_rng(RNG_SEED + 2)
    P1, u1 = np.array([0.0, 0.0, 0.0]), unit(np.array([1.0, 0.2, 0.0]))
    P2, u2 = np.array([0.0, 0.0, 0.5]), unit(np.array([0.1, 1.0, 0.3]))
    D1, D2 = line(P1, u1), line(P2, u2)
    L = np.array([sg.lines_from_points(P1 + rng.normal() * u1, P2 + rng.normal() * u2)[0]
                  for _ in range(6)])
    assert np.abs(sg.reciprocal_product(L, D1)).max() < 1e-14
    c = sg.classify(L)
    assert (c.type, c.rank, c.variety_rank) == ("4b", 4, 4)
    assert len(c.lines_met) == 2
    for D in (D1, D2):
        assert any(same_line(m, D) for m in c.lines_met)


def test_lines_meeting_one_line_special_complex() -> None:
    rng = np.random.default_rng(RNG_SEED + 3)
    P, u = np.array([0.1, 0.2, 0.3]), unit(np.array([1.0, -1.0, 0.5]))
    D = line(P, u)
    L = np.array([line(P + rng.normal() * u, rng.normal(size=3)) for _ in range(6)])
    c = sg.classify(L)
    assert (c.type, c.rank) == ("5b", 5)
    assert c.pitch == 0.0
    assert same_line(c.lines_met[0], D) and same_line(c.axis, D)


def complex_line(S: np.ndarray, X: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A random line through X in the linear complex of the screw S = (s, s₀):
    l = (p, X × p) with p·s₀ + (X × p)·s = p·(s₀ + s × X) = 0."""
    w = S[3:] + np.cross(S[:3], X)
    return line(X, np.cross(w, rng.normal(size=3)))


def test_general_complex_of_known_pitch() -> None:
    rng = np.random.default_rng(RNG_SEED + 4)
    h = 0.037  # [m/rad]
    axis_point, s = np.array([0.2, -0.1, 0.0]), unit(np.array([0.2, 0.3, 1.0]))
    S = np.concatenate([s, np.cross(axis_point, s) + h * s])  # the complex's screw
    L = np.array([complex_line(S, rng.normal(size=3), rng) for _ in range(6)])
    assert np.abs(sg.reciprocal_product(L, S)).max() < 1e-14
    c = sg.classify(L)
    assert (c.type, c.rank) == ("5a", 5)
    assert c.pitch == pytest.approx(h, rel=1e-9)
    assert same_line(c.axis, line(axis_point, s))


def test_degenerate_and_parabolic_congruences() -> None:
    rng = np.random.default_rng(RNG_SEED + 5)
    # 4d: lines in a plane or through a point of that plane (§5.4.2.2).
    X = np.array([0.05, 0.02, 0.0])  # in the plane z = 0
    L = [line(X, rng.normal(size=3)) for _ in range(3)]
    L += [line(np.array([*rng.normal(size=2), 0.0]), [*rng.normal(size=2), 0.0])
          for _ in range(3)]
    c = sg.classify(np.array(L))
    assert (c.type, c.rank) == ("4d", 4)
    np.testing.assert_allclose(c.point, X, atol=1e-12)
    np.testing.assert_allclose(np.abs(c.plane), [0, 0, 1, 0], atol=1e-12)
    # 4c: the parabolic congruence: the lines of a complex S that meet a line
    # D of S; through each point X of D they fill the null plane of X.
    h = 0.1
    S = np.array([0.0, 0.0, 1.0, 0.0, 0.0, h])  # the z axis, pitch h
    PD, uD = np.array([0.3, 0.0, 0.0]), unit(np.array([0.0, -h, 0.3]))
    D = line(PD, uD)
    assert abs(sg.reciprocal_product(D, S)) < 1e-15  # D belongs to S
    L = np.array([complex_line(S, PD + rng.normal() * uD, rng) for _ in range(6)])
    c = sg.classify(L)
    assert (c.type, c.rank) == ("4c", 4)
    assert same_line(c.lines_met[0], D)


def test_two_pencils_and_regulus() -> None:
    rng = np.random.default_rng(RNG_SEED + 6)
    # 3a: two lines of each of two flat pencils sharing the line P1 P2, plus
    # two general lines: the four pencil lines are the smallest dependent set.
    P1, P2 = np.array([0.0, 0.0, 0.0]), np.array([0.3, 0.0, 0.0])
    n1, n2 = np.array([0.0, 0.0, 1.0]), unit(np.array([0.0, 1.0, 1.0]))
    L = [line(P1, np.cross(n1, rng.normal(size=3))) for _ in range(2)]
    L += [line(P2, np.cross(n2, rng.normal(size=3))) for _ in range(2)]
    L += [line(rng.normal(size=3), rng.normal(size=3)) for _ in range(2)]
    c = sg.classify(np.array(L))
    assert (c.type, c.rank, c.lines) == ("3a", 5, (0, 1, 2, 3))
    assert same_line(c.lines_met[0], line(P1, P2 - P1))
    # A third line of a pencil makes a smaller dependent family, the pencil.
    L3 = np.array(L[:4] + [line(P1, np.cross(n1, rng.normal(size=3)))])
    c3 = sg.classify(L3)
    assert (c3.type, c3.lines) == ("2", (0, 1, 4))
    np.testing.assert_allclose(c3.point, P1, atol=1e-12)
    np.testing.assert_allclose(np.abs(c3.plane), [0, 0, 1, 0], atol=1e-12)
    assert sg.classify(np.array(L[:4]), search=False).type == "3a"
    # 3b: rulings of the hyperboloid x² + y² − z² = 1.
    reg = [line(np.array([math.cos(a), math.sin(a), 0.0]),
                [-math.sin(a), math.cos(a), 1.0]) for a in rng.uniform(0, 2 * math.pi, 6)]
    assert sg.classify(np.array(reg)).type == "3b"


# -- the report's TSSM and MSSM cases (§5.4.2, §5.4.3) ---------------------------------------


def test_tssm_3c(report_tssm: gp.Geometry) -> None:
    """§5.4.2.1: four legs (rows 1, 2, 4, 6; the report's 1, 2, 3, 5) meet at a
    platform joint; the null twist's axis passes through it."""
    g = report_tssm

    def res(g: gp.Geometry, c: np.ndarray) -> np.ndarray:
        A, B, n = world_legs(g, c)
        return np.concatenate([through(B[0], A[1], n[1]), through(B[0], A[3], n[3])])

    c = np.array(case("tssm_3c").coordinates)
    assert np.abs(res(g, c)).max() < 1e-12  # the defining condition holds
    assert np.degrees(c[3]) == pytest.approx(47.0, abs=0.01)
    P = case("tssm_3c").printed
    pose = gp.pose_from_coordinates(c)
    assert same_rows(inverse_jacobian(g, pose), P) < 2e-3
    cl = sg.classify(g, pose)
    assert (cl.type, cl.rank, cl.lines) == ("3c", 5, (0, 1, 3, 5))
    B1 = world_legs(g, c)[1][0]
    np.testing.assert_allclose(cl.point, B1, atol=1e-12)
    (t,) = sg.null_twists(g, pose)
    assert np.linalg.norm(np.cross(B1 - t.point, t.axis)) < 1e-12  # axis through B1
    assert sg.classify(P, tol=1e-4).type == "3c"


def test_tssm_4d(report_tssm: gp.Geometry) -> None:
    """§5.4.2.2: a degenerate congruence: three legs through a platform joint
    B (rows 2-4), two legs in a plane through B (rows 1, 6)."""
    g = report_tssm

    def res(g: gp.Geometry, c: np.ndarray) -> np.ndarray:
        A, B, n = world_legs(g, c)
        return np.concatenate([through(B[1], A[3], n[3]), [in_plane(B[1], B[0], n[0], n[5])]])

    c = np.array(case("tssm_4d").coordinates)
    assert np.abs(res(g, c)).max() < 1e-12  # the defining condition holds
    P = case("tssm_4d").printed
    pose = gp.pose_from_coordinates(c)
    assert same_rows(inverse_jacobian(g, pose), P) < 2e-3
    cl = sg.classify(g, pose)
    assert (cl.type, cl.rank, cl.lines) == ("4d", 5, (0, 1, 2, 3, 5))
    A, B, _n = world_legs(g, c)
    np.testing.assert_allclose(cl.point, B[1], atol=1e-10)
    nrm, d = cl.plane[:3], cl.plane[3]
    for X in (B[0], A[0], A[5], B[1]):
        assert abs(nrm @ X - d) < 1e-10
    assert sg.classify(P, tol=1e-4).type == "4d"


def test_tssm_4b(report_tssm: gp.Geometry) -> None:
    """§5.4.2.3: five legs meet two skew lines D1 (in the plane P12 of two
    legs, through the joint B3 of two others) and D2 (in P34, through B1).
    That case forces B3 ∈ P12 and B1 ∈ P34, so those four legs already form
    two flat pencils sharing the line B1B3: the smallest dependent family is
    a 3a; the five legs span the 4b congruence the report names."""
    g = report_tssm

    def res(g: gp.Geometry, c: np.ndarray) -> np.ndarray:
        _A, B, n = world_legs(g, c)
        return np.array([in_plane(B[1], B[0], n[0], n[5]), in_plane(B[0], B[1], n[1], n[2])])

    c = np.array(case("tssm_4b").coordinates)
    assert np.abs(res(g, c)).max() < 1e-12  # the defining condition holds
    P = case("tssm_4b").printed
    pose = gp.pose_from_coordinates(c)
    assert same_rows(inverse_jacobian(g, pose), P) < 2e-3
    _A, B, n = world_legs(g, c)
    cl = sg.classify(g, pose)
    assert (cl.type, cl.rank, cl.lines) == ("3a", 5, (0, 1, 2, 5))
    assert same_line(cl.lines_met[0], sg.lines_from_points(B[0], B[1])[0])
    five = [0, 1, 2, 3, 5]
    L = sg.plucker_lines(g, pose, about=np.zeros(3))
    c5 = sg.classify(L[five], search=False)
    assert (c5.type, c5.rank) == ("4b", 4)
    D1, D2 = c5.lines_met
    assert abs(sg.reciprocal_product(D1, D2)) > 1e-3  # skew
    for D in (D1, D2):
        assert np.abs(sg.reciprocal_product(L[five], D)).max() < 1e-12
    # One passes through the joint of legs 1, 6 and lies in the plane of legs
    # 2, 3; the other the converse (the report's D1 ∈ P12 ∋ B3, D2 ∈ P34 ∋ B1).
    through_joint = {k: [D for D in (D1, D2) if on_line(B[k], D, 1e-9)] for k in (0, 1)}
    assert [len(v) for v in through_joint.values()] == [1, 1]
    for k, (i, j) in ((0, (1, 2)), (1, (0, 5))):
        (D,) = through_joint[k]
        normal = unit(np.cross(n[i], n[j]))
        assert abs(D[:3] @ normal) < 1e-9 and abs((B[k] - B[j]) @ normal) < 1e-9
    (t,) = sg.null_twists(g, pose)
    # Nearly a pure rotation: 5.7e-4 cm/rad (the printed eigenvector: 5.6e-4).
    assert t.pitch / CM == pytest.approx(5.7e-4, abs=1e-4)
    assert same_twist(t, [0.70946, -1.60728, -3.40157, -0.40208, 0.45204, -0.29753])
    # The report puts the axis through (16.97, −2.465) cm "in the platform
    # frame"; no reading of that frame reproduces it (the axis meets the
    # platform plane at a platform joint, (4.822, −5.481) cm), although the
    # twist equals the printed eigenvector. The axis meets the platform plane
    # 5e-4 cm from a platform joint.
    Rm, p = pose.rotation, pose.translation
    a_loc, x_loc = Rm.T @ t.axis, Rm.T @ (t.point - p)
    hit = x_loc - x_loc[2] / a_loc[2] * a_loc
    np.testing.assert_allclose(hit, PLATFORM_TRIANGLE[1], atol=1e-5)


def same_twist(t: sg.NullTwist, printed_column: list[float], tol: float = 2e-4) -> bool:
    """Our twist against a printed eigenvector (v [cm], ω), up to scale."""
    ours = np.asarray(t.twist) * [100, 100, 100, 1, 1, 1]
    theirs = np.asarray(printed_column)
    ours, theirs = ours / np.linalg.norm(ours), theirs / np.linalg.norm(theirs)
    return min(np.abs(ours - theirs).max(), np.abs(ours + theirs).max()) < tol


@pytest.mark.parametrize(("start", "pitch_cm", "column"), [
    # ψ = φ, §5.4.2.4 #1
    ((0.0, 0.0, 18.138, -140.0, 36.0, -140.0), -1.6400,
     [-1.28001, -4.98167, -5.17541, -0.29749, -0.59561, 1.50776]),
    # θ = 90°, §5.4.2.4 #2
    ((0.0, 3.0, 20.0999, 8.0, 90.0, 24.0), 2.5404,
     [-0.59144, 1.76645, 0.62267, -0.36349, 0.09032, -0.02634]),
])
def test_tssm_5a(report_tssm: gp.Geometry, start: tuple[float, ...], pitch_cm: float,
                 column: list[float]) -> None:
    """The two general-complex TSSM poses: one null twist, the printed
    eigenvector. (The report's axis points, (−11.62, −2.5) and (−12.55, −21.3)
    cm "in the platform frame", do not reproduce, as in the 4b case.)"""
    g = report_tssm
    c = rc.refine_pose(g, rc.report_coordinates(*start), [2], rc.det_jinv)
    assert abs(rc.det_jinv(g, c)[0]) < 1e-12
    pose = gp.pose_from_coordinates(c)
    cl = sg.classify(g, pose)
    assert (cl.type, cl.rank, cl.lines) == ("5a", 5, tuple(range(6)))
    (t,) = sg.null_twists(g, pose)
    assert cl.pitch == pytest.approx(t.pitch, rel=1e-8)
    assert t.pitch / CM == pytest.approx(pitch_cm, abs=2e-4)
    assert same_twist(t, column)


def test_mssm_5b_hunt(report_mssm: gp.Geometry) -> None:
    """§5.4.3.1: the platform plane holds two base joints (θ = atan(30/9.1)),
    so four legs lie in it (a 3d family) and all six meet the line of the
    other two platform joints: a special complex, a pure rotation about it."""
    g = report_mssm
    theta = math.degrees(math.atan2(30.0, 9.1))
    c = rc.report_coordinates(0, 0, 30, 180, theta, 180)
    np.testing.assert_allclose(c, case("mssm_5b_hunt").coordinates)
    P = case("mssm_5b_hunt").printed
    pose = gp.pose_from_coordinates(c)
    assert same_rows(inverse_jacobian(g, pose), P) < 2e-3
    _A, B, _n = world_legs(g, c)
    D = sg.lines_from_points(B[1], B[3])[0]  # through the joints of legs 2-3 and 4-5
    full = sg.classify(g, pose, search=False)
    assert (full.type, full.rank) == ("5b", 5)
    assert same_line(full.lines_met[0], D) and full.pitch == 0.0
    smallest = sg.classify(g, pose)
    assert (smallest.type, smallest.lines) == ("3d", (0, 1, 4, 5))
    (t,) = sg.null_twists(g, pose)
    assert t.pitch == pytest.approx(0.0, abs=1e-12)
    assert on_line(t.point, D, 1e-12) and same_line(line(t.point, t.axis), D)
    assert sg.classify(P, tol=1e-4, search=False).type == "5b"


@pytest.mark.parametrize(("z_cm", "pitch_cm", "gap_cm", "column"), [
    (9.4119, -0.78257, 0.352, [0.40485, -1.21058, -1.74704, 0.27615, -0.09885, 0.18663]),
    (-21.2176, 0.50184, 0.866, [-2.22339, -6.24412, 4.12326, 0.24812, 0.74205, 1.6725]),
    (1.2056, -2.51800, 2.227, [0.64531, 0.14517, 1.99242, 0.15618, -0.18961, -0.13662]),
])
def test_mssm_5a(report_mssm: gp.Geometry, z_cm: float, pitch_cm: float, gap_cm: float,
                 column: list[float]) -> None:
    """§5.4.3.2: at (ψ, θ, φ) = (40°, 40°, 40°), z0 is a root of a cubic; each
    root gives one null twist, the printed eigenvector. The report says the
    axis passes through platform joint 3 (first root) and 4 (second): it
    does not; it passes ``gap_cm`` from the nearest platform joint."""
    g = report_mssm
    c = rc.refine_pose(g, rc.report_coordinates(0, 0, z_cm, 40, 40, 40), [2], rc.det_jinv)
    assert abs(rc.det_jinv(g, c)[0]) < 1e-12
    assert c[2] / CM == pytest.approx(z_cm, abs=1e-3)
    pose = gp.pose_from_coordinates(c)
    cl = sg.classify(g, pose)
    assert (cl.type, cl.rank) == ("5a", 5)
    (t,) = sg.null_twists(g, pose)
    assert t.pitch / CM == pytest.approx(pitch_cm, abs=1e-4)
    assert cl.pitch == pytest.approx(t.pitch, rel=1e-8)
    assert same_twist(t, column)
    B = world_legs(g, c)[1]
    gaps = [np.linalg.norm(np.cross(X - t.point, t.axis)) for X in B]
    assert min(gaps) / CM == pytest.approx(gap_cm, abs=2e-3)


def test_families_mssm_hunt_pose() -> None:
    """The same Hunt condition on a :func:`families.mssm` platform: tilting
    the platform plane through the base joints A6 = A1 and A2 = A3."""
    R, r, u, z = 0.133, 0.073, math.radians(50.0), 0.30
    g = families.mssm(R, r, u, z)
    theta = -math.atan2(z, R * math.cos(u))
    pose = gp.pose_from_coordinates([0.0, 0.0, z, 0.0, theta, 0.0])
    B = g.platform_points @ pose.rotation.T + pose.translation
    full = sg.classify(g, pose, search=False)
    assert full.type == "5b"
    assert same_line(full.lines_met[0], sg.lines_from_points(B[2], B[4])[0])
    assert sg.classify(g, pose).type == "3d"


# -- bad input ------------------------------------------------------------------------------


def test_bad_input_raises_typed_errors(geometry: gp.Geometry) -> None:
    good = sg.plucker_lines(geometry, geometry.nominal_pose)
    with pytest.raises(InputShapeError, match=r"\(N, 6\)"):
        sg.classify(np.zeros((6, 5)))
    bad = good.copy()
    bad[2, 4] = np.nan
    with pytest.raises(NonFiniteError):
        sg.line_rank(bad)
    with pytest.raises(sg.NotALineError, match="line 1"):
        sg.classify(np.vstack([good[0], [0, 0, 0, 1, 0, 0]]))
    with pytest.raises(sg.NotALineError, match="Plücker"):
        sg.normalize_lines([[1, 0, 0, 1, 0, 0]])
    with pytest.raises(ConfigurationError, match="tol"):
        sg.classify(good, tol=0.0)
    with pytest.raises(ConfigurationError, match="length"):
        sg.line_rank(good, length=-1.0)
    with pytest.raises(ConfigurationError, match="pose"):
        sg.classify(geometry)
    H = np.eye(4)
    H[:3, :3] *= 1.1
    with pytest.raises(NotARotationError, match="SO\\(3\\)"):
        sg.null_twists(geometry, H)
    with pytest.raises(InputShapeError):
        sg.singularity_indices(geometry, np.eye(3))
    with pytest.raises(NonFiniteError):
        sg.null_twists_of(np.full((6, 6), np.nan))
    for exc in (InputShapeError, NonFiniteError, ConfigurationError, sg.NotALineError):
        assert issubclass(exc, GauchePinError) and issubclass(exc, ValueError)


def test_results_are_read_only(geometry: gp.Geometry) -> None:
    pose = gp.report_pose(0.0, 0.0, 50.99, 90.0, 0.0, 0.0)
    (t,) = sg.null_twists(geometry, pose)
    c = sg.classify(geometry, pose)
    for a in (t.twist, t.axis, t.point, c.axis, c.reciprocal, c.singular_values):
        with pytest.raises(ValueError):
            a[0] = 1.0
