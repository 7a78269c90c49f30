"""Geometry: the main gauche, the report's families, validation, immutability."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import gauche_pin as gp
from gauche_pin.families import PRINTED_TABLE_CM

CM = 1e-2


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def test_main_gauche_reconciled_points(geometry: gp.Geometry) -> None:
    A = geometry.base_points / CM
    B = geometry.platform_points / CM
    # REPRODUCTION.md: A1/A6 at (±9.758, 9.098) cm; joints 3.57 cm below C.
    np.testing.assert_allclose(A[0, :2], [9.758, 9.098], atol=5e-4)
    np.testing.assert_allclose(A[5, :2], [-9.758, 9.098], atol=5e-4)
    np.testing.assert_allclose(B[:, 2], -3.57, atol=1e-12)
    np.testing.assert_allclose(A[:, 2], 0.0, atol=0)
    # Every other point rounds to the printed table.
    np.testing.assert_allclose(A[1:5, :2], PRINTED_TABLE_CM[1:5, :2], atol=5e-3)
    np.testing.assert_allclose(B[:, :2], PRINTED_TABLE_CM[:, 2:], atol=5e-3)
    # Exactly 3-fold symmetric: leg 1 = Rz(120°)·leg 3, leg 5 = Rz(-120°)·leg 3.
    np.testing.assert_allclose(_rz(2 * np.pi / 3) @ A[2], A[0], atol=1e-12)
    np.testing.assert_allclose(_rz(-2 * np.pi / 3) @ B[2], B[4], atol=1e-12)
    np.testing.assert_allclose(geometry.nominal_pose.translation, [0, 0, 0.5099])
    assert geometry.damper_stiffness == 8e4
    # Symmetric platform: all six nominal lengths equal.
    rho = geometry.nominal_leg_lengths
    np.testing.assert_allclose(rho, rho[0], atol=1e-15)


def test_main_gauche_as_printed(printed: gp.Geometry) -> None:
    np.testing.assert_allclose(printed.base_points[:, :2] / CM, PRINTED_TABLE_CM[:, :2],
                               atol=1e-12)
    np.testing.assert_allclose(printed.platform_points[:, :2] / CM, PRINTED_TABLE_CM[:, 2:],
                               atol=1e-12)
    assert np.all(printed.platform_points[:, 2] == 0.0)
    np.testing.assert_allclose(printed.nominal_pose.translation, [0, 0, 0.40])


def test_geometry_is_immutable(geometry: gp.Geometry) -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        geometry.name = "x"  # type: ignore[misc]
    with pytest.raises(ValueError):
        geometry.base_points[0, 0] = 1.0
    pose = geometry.nominal_pose
    pose.translation = np.zeros(3)
    np.testing.assert_allclose(geometry.nominal_pose.translation, [0, 0, 0.5099])


def test_replace_gives_a_new_validated_platform(geometry: gp.Geometry) -> None:
    B = geometry.platform_points.copy()
    B[:, 2] = 0.0
    g2 = dataclasses.replace(geometry, platform_points=B, name="flat")
    assert g2 != geometry
    assert g2.name == "flat"
    assert np.all(g2.platform_points[:, 2] == 0)
    assert geometry == gp.main_gauche()
    assert hash(geometry) == hash(gp.main_gauche())
    B[1] = B[0]
    with pytest.raises(gp.GeometryError, match="platform joints of legs 1 and 2 coincide"):
        dataclasses.replace(geometry, platform_points=B)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"base_points": np.zeros((5, 3))}, gp.InputShapeError, r"\(6, 3\)"),
        ({"base_points": np.full((6, 3), np.nan)}, gp.NonFiniteError, "base_points"),
        ({"legs": gp.MAIN_GAUCHE_LEGS.replace(stroke=(0.1, 0.2))}, gp.GeometryError,
         "outside the stroke"),
        ({"legs": (0.35, 0.6)}, gp.GeometryError, "LegSpec"),
        ({"family": "hexapod"}, gp.GeometryError, "unknown family"),
        ({"nominal_pose": np.diag([1.0, 1.0, -1.0, 1.0])}, gp.NotARotationError, "SO"),
    ],
)
def test_geometry_validation(geometry: gp.Geometry, kwargs: dict, error: type,
                             match: str) -> None:
    with pytest.raises(error, match=match):
        dataclasses.replace(geometry, **kwargs)


def test_two_legs_on_the_same_line_are_rejected(geometry: gp.Geometry) -> None:
    A = geometry.base_points.copy()
    B = geometry.platform_points.copy()
    A[1], B[1] = A[0], B[0]
    with pytest.raises(gp.GeometryError, match="same line"):
        dataclasses.replace(geometry, base_points=A, platform_points=B, family="general")


def test_ssm_mirrors_legs_like_the_main_gauche_table(printed: gp.Geometry) -> None:
    g = gp.ssm(printed.base_points[:3, :2], printed.platform_points[:3, :2], 0.40)
    np.testing.assert_allclose(g.base_points, printed.base_points, atol=1e-15)
    np.testing.assert_allclose(g.platform_points, printed.platform_points, atol=1e-15)
    with pytest.raises(gp.GeometryError, match="coincide"):
        gp.ssm([[0.0, 0.1], [0.1, 0.0], [0.05, -0.1]], [[0.03, 0.07], [0.07, -0.01],
                                                        [0.04, -0.06]], 0.4)


TSSM = dict(R=0.15, r=0.08, u=np.radians(50.0), v=np.radians(12.0), height=0.40)


def _printed_squared_lengths(x0: float, y0: float, z0: float, psi: float) -> np.ndarray:
    """ρ_i² written out in §5.1.2 for a TSSM translated and turned about z."""
    R, r, u, v = TSSM["R"], TSSM["r"], TSSM["u"], TSSM["v"]
    c, s = np.cos, np.sin
    s1 = R * R + r * r
    q = x0 * x0 + y0 * y0 + z0 * z0
    return np.array([
        -(2 * c(psi - u + v) * R * r + 2 * c(u - v) * R * y0 - 2 * c(psi) * r * y0
          - 2 * s(u - v) * R * x0 + 2 * s(psi) * r * x0 - s1 - q),
        -(2 * c(psi + u - v) * R * r + 2 * c(u - v) * R * y0 - 2 * c(psi) * r * y0
          + 2 * s(u - v) * R * x0 + 2 * s(psi) * r * x0 - s1 - q),
        2 * c(psi + 2 * u + v) * R * r - 2 * c(psi + u) * r * y0 - 2 * c(u + v) * R * y0
        + 2 * s(psi + u) * r * x0 - 2 * s(u + v) * R * x0 + s1 + q,
        -2 * c(psi + u - v) * R * r - 2 * c(psi + u) * r * y0 + 2 * c(v) * R * y0
        + 2 * s(psi + u) * r * x0 - 2 * s(v) * R * x0 + s1 + q,
        -(2 * c(psi - u + v) * R * r + 2 * c(psi - u) * r * y0 - 2 * c(v) * R * y0
          - 2 * s(psi - u) * r * x0 - 2 * s(v) * R * x0 - s1 - q),
        2 * c(psi - 2 * u - v) * R * r - 2 * c(psi - u) * r * y0 - 2 * c(u + v) * R * y0
        + 2 * s(psi - u) * r * x0 + 2 * s(u + v) * R * x0 + s1 + q,
    ])


@pytest.mark.parametrize("pose", [(0.01, -0.02, 0.40, 0.3), (0.05, 0.03, 0.35, -0.8),
                                  (-0.04, 0.0, 0.45, 1.2)])
def test_tssm_matches_the_reports_closed_forms(pose: tuple[float, ...]) -> None:
    g = gp.tssm(**TSSM)
    x0, y0, z0, psi = pose
    P = gp.pose_from_coordinates([x0, y0, z0, psi, 0.0, 0.0])
    rho = gp.inverse_kinematics(g, P)
    np.testing.assert_allclose(rho**2, _printed_squared_lengths(*pose), atol=1e-15)
    # §5.1.2: det(Jinv)·Πρ_i is proportional to the printed determinant.
    A, B = g.base_points, g.platform_points
    xa1, xa3, ya3, xa4, ya4 = A[0, 0], A[2, 0], A[2, 1], A[3, 0], A[3, 1]
    y1, x3, y3 = B[0, 1], B[2, 0], B[2, 1]
    det_printed = (np.cos(psi) * x3 * xa1
                   * (x3 * ya3 - x3 * ya4 + xa3 * y1 - xa3 * y3 - xa4 * y1 + xa4 * y3)
                   * (y1 - y3) * (ya3 - ya4) * z0**3)
    ratio = np.linalg.det(gp.inverse_jacobian(g, P)) * np.prod(rho) / det_printed
    assert ratio == pytest.approx(8.0, rel=1e-12)


def test_tssm_and_mssm_coincidences() -> None:
    g = gp.tssm(**TSSM)
    assert g.family == "tssm"
    for i, j in ((0, 1), (2, 3), (4, 5)):
        np.testing.assert_array_equal(g.platform_points[i], g.platform_points[j])
    m = gp.mssm(0.15, 0.08, np.radians(60.0), 0.4)
    assert m.family == "mssm"
    for i, j in ((5, 0), (1, 2), (3, 4)):
        np.testing.assert_allclose(m.base_points[i], m.base_points[j], atol=1e-15)
    # u = 60°: both triangles equilateral.
    tri = m.base_points[[0, 1, 3]]
    sides = np.linalg.norm(tri - np.roll(tri, 1, axis=0), axis=1)
    np.testing.assert_allclose(sides, sides[0], rtol=1e-12)
    with pytest.raises(gp.GeometryError, match="TSSM base joints of legs 1 and 6 coincide"):
        gp.tssm(0.15, 0.08, np.radians(50.0), 0.0, 0.4)
    with pytest.raises(gp.GeometryError, match="radii"):
        gp.tssm(-0.15, 0.08, 0.5, 0.2, 0.4)


def test_regular_layout_has_three_zero_singular_values_at_zero_angles() -> None:
    g = gp.regular(0.15, 0.07, 0.40)
    np.testing.assert_allclose(np.diff(np.unwrap(np.arctan2(g.base_points[:, 1],
                                                            g.base_points[:, 0]))), np.pi / 3)
    # §5.4.1.1: singular of dimension 4 (three zero eigenvalues) wherever C is,
    # as long as the Euler angles are zero.
    for xyz in ([0, 0, 0.4], [0.03, -0.02, 0.37]):
        J = gp.inverse_jacobian(g, pin.SE3(np.eye(3), np.array(xyz, dtype=float)))
        s = np.linalg.svd(J, compute_uv=False)
        assert np.sum(s < 1e-12 * s[0]) == 3
    # Two similar planar hexagons are architecturally singular: away from zero
    # angles one null direction remains.
    tilted = gp.pose_from_coordinates([0.02, 0.01, 0.4, 0.5, 0.3, -0.2])
    s = np.linalg.svd(gp.inverse_jacobian(g, tilted), compute_uv=False)
    assert np.sum(s < 1e-12 * s[0]) == 1


def test_ssm_family_requires_a_mirror_plane(geometry: gp.Geometry) -> None:
    rng = np.random.default_rng(3)
    with pytest.raises(gp.GeometryError, match="symmetric"):
        dataclasses.replace(geometry, base_points=rng.uniform(-0.1, 0.1, (6, 3)))
    g = dataclasses.replace(geometry, base_points=rng.uniform(-0.1, 0.1, (6, 3)),
                            family="general")
    assert g.family == "general"
    assert gp.regular(0.15, 0.07, 0.4, base_offset=0.1, platform_offset=0.37).family == "general"
    # A twist of 30° makes the layout chiral (a mirror reverses the twist).
    assert gp.regular(0.15, 0.07, 0.4, platform_offset=np.pi / 6).family == "general"
    assert gp.regular(0.15, 0.07, 0.4, base_offset=0.2, platform_offset=0.2).family == "ssm"


def test_equal_geometries_hash_equal_and_internals_are_read_only(geometry: gp.Geometry) -> None:
    B = geometry.platform_points.copy()
    A = geometry.base_points.copy()
    A[:, 2] = -0.0  # compares equal to 0.0
    g2 = dataclasses.replace(geometry, base_points=A, platform_points=B)
    assert g2 == geometry and len({g2, geometry}) == 1
    with pytest.raises(ValueError):
        geometry._At[0, 0] = 1.0


@pytest.mark.parametrize(("changes", "match"), [
    ({"stroke": (0.6, 0.35)}, "min < max"),
    ({"stroke": (0.47, 0.50)}, "damper travel"),
    ({"damper_stiffness": -1.0}, "damper_stiffness"),
    ({"max_speed": 0.0}, "max_speed"),
    ({"stroke": (0.1, 0.2)}, "outside the stroke"),
])
def test_with_legs_validates_the_hardware(geometry: gp.Geometry, changes: dict,
                                          match: str) -> None:
    with pytest.raises(gp.GeometryError, match=match):
        geometry.with_legs(**changes)


def test_the_legs_hardware_is_one_object_on_the_geometry(geometry: gp.Geometry) -> None:
    """The limits live once, in geometry.legs; the geometry's own properties
    read it, and another k makes another (unequal) platform."""
    legs = geometry.legs
    assert (legs.max_speed, legs.max_force, legs.sensor_range) == (0.02, 1500.0, 300.0)
    assert geometry.stroke == legs.stroke and geometry.damper_stiffness == legs.damper_stiffness
    assert geometry.max_damper_deflection == pytest.approx(1500.0 / 8e4)
    assert legs.force_count == pytest.approx(600.0 / 4096)
    assert legs.length_count == pytest.approx(0.25 / 4095)
    assert legs.velocity_unit == pytest.approx(0.02 / 2047)
    soft = geometry.with_legs(damper_stiffness=5e4)
    assert soft.damper_stiffness == 5e4 and soft != geometry
    assert soft.max_damper_deflection == pytest.approx(1500.0 / 5e4)
    np.testing.assert_array_equal(soft.base_points, geometry.base_points)
    units, saturated = legs.velocity_units(np.array([0.0, 1e-5, -0.03, 0.02, 4.9e-6, 5e-6]))
    assert units.tolist() == [0, 1, -2047, 2047, 1, 1] and saturated.tolist() == [
        False, False, True, False, False, False]


def test_stroke_checks(geometry: gp.Geometry) -> None:
    rho = geometry.nominal_leg_lengths.copy()
    np.testing.assert_array_equal(geometry.check_stroke(rho), rho)
    rho[3] = 0.61
    with pytest.raises(gp.StrokeLimitError) as info:
        geometry.check_stroke(rho)
    assert (info.value.leg, info.value.value, info.value.limits) == (4, 0.61, (0.35, 0.60))
    assert "leg 4" in str(info.value) and "0.6" in str(info.value)
