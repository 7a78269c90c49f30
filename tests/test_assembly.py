"""The working assembly mode (§3.2): legs up, platform upright, universal
joints within ±90°; the mirror pose below the base has the same lengths."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_coordinates, random_poses

import gauche_pin as gp
from gauche_pin.kinematics.assembly import (
    UNIVERSAL_JOINT_LIMIT,
    assembly_mode,
    in_working_mode_batch,
)
from gauche_pin.model import build_model
from gauche_pin.model.urdf import leg_frame_rotations, urdf_text

_M = np.diag([1.0, 1.0, -1.0])  # the reflection through the base plane z = 0


def mirror(pose: pin.SE3, depth: float) -> pin.SE3:
    """The pose whose platform joints are the mirror images, through the base
    plane, of those of ``pose``: B'_i = M·B_i. The platform joints lie in the
    plane z = −``depth`` [m] of the platform frame, which the reflection S
    through that plane fixes, so R' = M·R·S and p' = M·(p − 2·depth·R·z)."""
    R, p = pose.rotation, pose.translation
    return pin.SE3(_M @ R @ _M, _M @ (p - 2.0 * depth * R[:, 2]))


@pytest.fixture(scope="module")
def depth(geometry: gp.Geometry) -> float:
    z = geometry.platform_points[:, 2]
    assert np.ptp(z) == 0.0 and np.all(geometry.base_points[:, 2] == 0.0)
    return float(-z[0])  # 3.57 cm


def test_the_workspace_is_working_and_its_mirror_below_the_base(geometry: gp.Geometry,
                                                                 depth: float) -> None:
    for pose in random_poses(100, 31, geometry):
        below = mirror(pose, depth)
        B = np.array([below.act(b) for b in geometry.platform_points])
        assert np.all(B[:, 2] < 0.0)
        # Same lengths, to the last bits: the forward kinematics cannot tell them apart.
        np.testing.assert_allclose(gp.inverse_kinematics(geometry, below),
                                   gp.inverse_kinematics(geometry, pose), rtol=1e-14)
        assert gp.leg_state(geometry, pose).assembly.working
        state = gp.leg_state(geometry, below)
        assert (state.assembly.name, state.assembly.legs) == ("below_base", (1, 2, 3, 4, 5, 6))
        assert not state.assembly.working
        assert len(geometry.out_of_stroke(state.lengths)) == 0  # the strokes alone accept it


def test_the_issue_pose_below_the_base(geometry: gp.Geometry) -> None:
    pose = pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.5]))
    mode = assembly_mode(geometry, pose)
    assert mode.name == "below_base" and mode.legs == (1, 2, 3, 4, 5, 6)
    assert mode.describe() == "below the base: legs 1, 2, 3, 4, 5, 6 point down (B_i below A_i)"
    # Each leg points 164.17° away from its nominal direction (the z axis of
    # its universal joint's frame).
    n = gp.leg_unit_vectors(geometry, pose)
    expected = np.arccos(np.einsum("ij,ij->i", n, leg_frame_rotations(geometry)[:, :, 2]))
    np.testing.assert_allclose(mode.angles, expected, atol=1e-12)
    np.testing.assert_allclose(np.degrees(mode.angles), 164.1726, atol=1e-4)


def test_an_upside_down_platform_with_its_legs_up(geometry: gp.Geometry) -> None:
    pose = pin.SE3(pin.utils.rotate("x", np.pi), np.array([0.0, 0.0, 0.45]))
    state = gp.leg_state(geometry, pose)
    assert np.all(state.platform_points[:, 2] > 0.0)  # every B_i above the base
    assert len(geometry.out_of_stroke(state.lengths)) == 0
    assert (state.assembly.name, state.assembly.legs) == ("upside_down", ())
    assert state.assembly.describe() == "upside down: the platform's z axis points down"


def test_a_leg_beyond_its_universal_joint(geometry: gp.Geometry) -> None:
    """Low and far along x, legs 1 and 2 lean the other way from their
    nominal direction: within the strokes and above the base, but beyond
    the joints' ±90°, which the closed-loop model refuses too."""
    pose = pin.SE3(np.eye(3), np.array([0.45, 0.0, 0.05]))
    state = gp.leg_state(geometry, pose)
    assert len(geometry.out_of_stroke(state.lengths)) == 0
    assert np.all(state.platform_points[:, 2] > 0.0)
    mode = state.assembly
    assert (mode.name, mode.legs) == ("joint_limit", (1, 2))
    # The angle of each leg from the z axis of its universal joint's frame.
    axes = leg_frame_rotations(geometry)[:, :, 2]
    expected = np.degrees(np.arccos(np.einsum("ij,ij->i", state.unit_vectors, axes)))
    np.testing.assert_allclose(np.degrees(mode.angles), expected, atol=1e-9)
    np.testing.assert_allclose(expected, [95.858, 93.121, 84.975, 89.051, 81.905, 80.243],
                               atol=1e-3)
    assert mode.describe() == ("beyond the universal joints' ±90°: legs 1, 2 are up to 95.86° "
                               "from the nominal direction (limit 90°)")
    model = build_model(geometry)
    with pytest.raises(gp.GeometryError, match=r"leg 1 points 95\.9° away"):
        model.closed_configuration(pose, check_limits=False)
    # Along the way there, the model refuses exactly the poses outside the mode.
    verdicts = []
    for x in np.linspace(0.0, 0.45, 10):
        step = pin.SE3(np.eye(3), np.array([x, 0.0, 0.05]))
        try:
            model.closed_configuration(step, check_limits=False)
            refused = False
        except gp.GeometryError:
            refused = True
        assert refused == (not assembly_mode(geometry, step).working), x
        verdicts.append(refused)
    assert verdicts == [False] * 4 + [True] * 6  # leg 1 passes 90° between x = 15 and 20 cm


def test_the_limits_are_the_urdf_universal_joints(geometry: gp.Geometry) -> None:
    text = urdf_text(geometry)
    for i in range(1, 7):
        for axis in ("u1", "u2"):
            joint = re.search(rf'<joint name="leg{i}_{axis}".*?</joint>', text, re.S)
            assert joint is not None
            limit = re.search(r'lower="([^"]+)" upper="([^"]+)"', joint.group(0))
            assert limit is not None
            assert (float(limit.group(1)), float(limit.group(2))) == (-UNIVERSAL_JOINT_LIMIT,
                                                                      UNIVERSAL_JOINT_LIMIT)
    # Their zero is the leg's direction at the nominal pose.
    np.testing.assert_allclose(geometry._leg_axes.T, leg_frame_rotations(geometry)[:, :, 2],
                               atol=1e-15)


def test_the_batch_agrees_with_pose_by_pose(geometry: gp.Geometry, depth: float) -> None:
    rng = np.random.default_rng(12)
    c = random_coordinates(300, 13, geometry, xy=0.5, dz=0.45, angle_deg=120.0)
    poses = [gp.pose_from_coordinates(ci) for ci in c]
    poses[::3] = [mirror(p, depth) for p in poses[::3]]
    rng.shuffle(poses)
    P = np.array([p.translation for p in poses])
    R = np.array([p.rotation for p in poses])
    single = [assembly_mode(geometry, p) for p in poses]
    names = {m.name for m in single}
    assert names == {"working", "below_base", "upside_down", "joint_limit"}, names
    np.testing.assert_array_equal(in_working_mode_batch(geometry, P, R),
                                  [m.working for m in single])
