"""URDF, loop sidecar and the Pinocchio closed-loop model."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_poses

import gauche_pin as gp
from gauche_pin.model import (
    MassProperties,
    build_model,
    load_model,
    loops_text,
    model_file,
    urdf_text,
)


@pytest.fixture(scope="module")
def cl() -> gp.model.ClosedLoopModel:
    return load_model()


def test_committed_files_equal_the_generator_output() -> None:
    g = gp.main_gauche()
    assert model_file("main_gauche.urdf").read_text() == urdf_text(g, robot_name="main_gauche")
    assert model_file("main_gauche.loops.toml").read_text() == loops_text(g, "main_gauche.urdf")


def test_model_structure(cl: gp.model.ClosedLoopModel) -> None:
    m = cl.model
    assert (m.nq, m.nv) == (31, 30)
    assert m.joints[cl.platform_joint].shortname() == "JointModelFreeFlyer"
    assert [m.names[j] for j in cl.jack_joints] == [f"leg{k}_jack" for k in range(1, 7)]
    assert all(m.joints[j].shortname() == "JointModelPZ" for j in cl.jack_joints + cl.damper_joints)
    assert [m.frames[f].name for f in cl.tip_frames] == [f"leg{k}_tip" for k in range(1, 7)]
    assert [lp.frame2 for lp in cl.loops] == [f"platform_B{k}" for k in range(1, 7)]
    # The geometry read back from the files is the main gauche, exactly.
    assert cl.geometry == gp.main_gauche()
    # The jack's range is the leg stroke less the damper travel (150 daN / k).
    travel = 1500.0 / 8e4
    np.testing.assert_allclose(m.lowerPositionLimit[cl.jack_idx_q], 0.35 + travel)
    np.testing.assert_allclose(m.upperPositionLimit[cl.jack_idx_q], 0.60 - travel)
    np.testing.assert_allclose(m.upperPositionLimit[cl.damper_idx_q], travel)
    # 18 loop rows leave 12 DOF: 6 jacks and 6 dampers.
    q = cl.closed_configuration(cl.geometry.nominal_pose)
    assert np.linalg.matrix_rank(cl.loop_jacobian(q), 1e-10) == 18


def test_closed_configuration_closes_every_loop(cl: gp.model.ClosedLoopModel) -> None:
    rng = np.random.default_rng(5)
    worst = 0.0
    for pose in random_poses(100, 6, cl.geometry):
        delta = rng.uniform(-0.015, 0.015, 6)
        q = cl.closed_configuration(pose, delta)
        worst = max(worst, float(np.abs(cl.loop_residual(q)).max()))
        np.testing.assert_allclose(cl.leg_lengths(q), gp.inverse_kinematics(cl.geometry, pose),
                                   atol=1e-15)
        np.testing.assert_allclose(q[cl.damper_idx_q], delta)
        assert cl.platform_pose(q).isApprox(pose, 1e-14)
    assert worst < 1e-12


def test_loop_jacobian_against_finite_differences(cl: gp.model.ClosedLoopModel) -> None:
    rng = np.random.default_rng(8)
    q = cl.closed_configuration(random_poses(1, 9, cl.geometry)[0])
    v = rng.normal(size=cl.model.nv)
    h = 1e-7
    fd = (cl.loop_residual(pin.integrate(cl.model, q, h * v))
          - cl.loop_residual(pin.integrate(cl.model, q, -h * v))) / (2 * h)
    np.testing.assert_allclose(cl.loop_jacobian(q) @ v, fd, atol=1e-7)


def _pinocchio_constraint_jacobian(cl: gp.model.ClosedLoopModel, q: np.ndarray) -> np.ndarray:
    models = cl.constraint_models
    assert len(models) == 6 and models[0].name == "leg1_closure"
    datas = pin.StdVec_RigidConstraintData()
    for cm in models:
        datas.append(cm.createData())
    data = cl.model.createData()
    pin.computeJointJacobians(cl.model, data, q)  # needed: see PINOCCHIO_NOTES.md
    for cm, cd in zip(models, datas, strict=True):
        cm.calc(cl.model, data, cd)
    return pin.getConstraintsJacobian(cl.model, data, models, datas)


def test_inverse_jacobian_against_pinocchio_loop_jacobian(cl: gp.model.ClosedLoopModel) -> None:
    """Leg speeds of a platform twist, solved from Pinocchio's loop Jacobian."""
    rng = np.random.default_rng(10)
    for pose in random_poses(10, 11, cl.geometry):
        q = cl.closed_configuration(pose, rng.uniform(-0.01, 0.01, 6))
        Jc = _pinocchio_constraint_jacobian(cl, q)
        assert Jc.shape == (18, 30)
        t = rng.normal(size=6)
        v = np.zeros(cl.model.nv)
        R = pose.rotation
        v[cl.platform_idx_v] = np.concatenate([R.T @ t[:3], R.T @ t[3:]])  # LOCAL twist at C
        legs = np.concatenate([cl.universal_idx_v, cl.jack_idx_v])  # dampers held still
        x = np.linalg.solve(Jc[:, legs], -Jc @ v)
        np.testing.assert_allclose(x[12:], gp.inverse_jacobian(cl.geometry, pose) @ t,
                                   atol=1e-12)
        v[legs] = x
        np.testing.assert_allclose(cl.loop_jacobian(q) @ v, 0.0, atol=1e-12)
        np.testing.assert_allclose(cl.platform_twist_world(q, v), t, atol=1e-12)


@pytest.mark.parametrize("mass", [2.0, 7.5])
def test_payload_statics_against_pinocchio(mass: float) -> None:
    """Massless legs: gravity plus loop forces give the leg forces of the weight."""
    g = gp.main_gauche()
    props = MassProperties.massless_legs(platform_mass=mass)
    cl = build_model(g, props)
    for pose in random_poses(5, 12, g):
        q = cl.closed_configuration(pose)
        tau_g = pin.computeGeneralizedGravity(cl.model, cl.model.createData(), q)
        Jl = cl.loop_jacobian(q)
        ps = cl.platform_idx_v
        passive = np.concatenate([cl.universal_idx_v, np.arange(ps.start, ps.stop)])
        lam = np.linalg.solve(Jl[:, passive].T, tau_g[passive])  # loop forces
        tau = tau_g - Jl.T @ lam  # what the jacks and dampers must supply
        np.testing.assert_allclose(tau[cl.jack_idx_v], tau[cl.damper_idx_v], atol=1e-10)
        weight = mass * cl.model.gravity.linear
        W = np.concatenate([weight, np.cross(pose.rotation @ props.platform_com, weight)])
        f = gp.leg_forces_from_wrench(g, pose, W)  # tension positive
        np.testing.assert_allclose(-tau[cl.jack_idx_v], f, atol=1e-10)


def test_constraint_dynamics_runs_on_the_closed_model(cl: gp.model.ClosedLoopModel) -> None:
    q = cl.closed_configuration(cl.geometry.nominal_pose)
    v = np.zeros(cl.model.nv)
    models = cl.rigid_constraint_models()
    datas = pin.StdVec_RigidConstraintData()
    for cm in models:
        datas.append(cm.createData())
    data = cl.model.createData()
    pin.initConstraintDynamics(cl.model, data, models, datas)
    tau = np.zeros(cl.model.nv)
    tau[cl.damper_idx_v] = -1e-3  # a small push; the jacks hold
    a = pin.constraintDynamics(cl.model, data, q, v, tau, models, datas,
                               pin.ProximalSettings(1e-12, 1e-12, 0.0, 1))
    assert np.isfinite(a).all()
    np.testing.assert_allclose(cl.loop_jacobian(q) @ a, 0.0, atol=1e-9)


def test_other_families_build(tmp_path: Path) -> None:
    g = gp.tssm(0.15, 0.08, np.radians(50), np.radians(12), 0.40)
    cl = build_model(g)
    q = cl.closed_configuration(gp.pose_from_coordinates([0.01, 0.0, 0.41, 0.1, 0.05, 0.0]))
    assert np.abs(cl.loop_residual(q)).max() < 1e-12
    gp.model.write_model_files(g, tmp_path, stem="tssm")
    loaded = load_model(tmp_path / "tssm.urdf")
    assert loaded.geometry == g


def test_load_model_errors(tmp_path: Path) -> None:
    with pytest.raises(gp.MissingFileError):
        load_model(tmp_path / "nope.urdf")
    gp.model.write_model_files(gp.main_gauche(), tmp_path, stem="mg")
    sidecar = tmp_path / "mg.loops.toml"
    text = sidecar.read_text()
    sidecar.write_text(text.replace('type = "point"', 'type = "hinge"', 1))
    with pytest.raises(gp.ConfigurationError, match=r"loop\[0\]\.type"):
        load_model(tmp_path / "mg.urdf")
    sidecar.write_text(text.replace("[robot]", "[robot]\ncolour = 'red'"))
    with pytest.raises(gp.ConfigurationError, match=r"robot\.colour"):
        load_model(tmp_path / "mg.urdf")
    sidecar.write_text(text.replace('frame2 = "platform_B3"', 'frame2 = "platform_B9"'))
    with pytest.raises(gp.ConfigurationError, match="platform_B9"):
        load_model(tmp_path / "mg.urdf")
    sidecar.write_text("[robot\n")
    with pytest.raises(gp.ConfigurationError, match="invalid TOML"):
        load_model(tmp_path / "mg.urdf")
    for old, new, where in (
        ('frame2 = "platform_B1"', 'frame2 = "platform_B2"', r"loop\[0\]\.frame2"),
        ('frame1 = "leg1_tip"', 'frame1 = "platform_B1"', r"loop\[0\]\.frame1"),
        ('name = "leg2_closure"', 'name = "leg1_closure"', "duplicate"),
        ('urdf = "mg.urdf"', 'urdf = "other.urdf"', r"robot\.urdf"),
        ("damper_stiffness = 80000.0", 'damper_stiffness = "stiff"', r"legs\.damper_stiffness"),
        ("max_speed = 0.02", "max_speed = -0.02", r"legs\.max_speed"),
        ("[legs]", "[leggings]", "unknown table"),
        ("stroke = [0.35, 0.6]", "stroke = [0.36, 0.6]", r"legs\.stroke.*0\.36"),
        ("nominal_position = [0, 0, 0.5099]", "nominal_position = [0, 0.5099]",
         r"robot\.nominal_position"),
        ("nominal_rotation = [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]",
         "nominal_rotation = [[1.0, 0], [0, 1.0]]", r"robot\.nominal_rotation"),
    ):
        assert old in text, old
        sidecar.write_text(text.replace(old, new, 1))
        with pytest.raises(gp.ConfigurationError, match=where):
            load_model(tmp_path / "mg.urdf")
    sidecar.write_text(text.split("[[loop]]")[0] + "loop = [1, 2]\n")
    with pytest.raises(gp.ConfigurationError, match="loop"):
        load_model(tmp_path / "mg.urdf")
    sidecar.unlink()
    with pytest.raises(gp.MissingFileError, match="sidecar"):
        load_model(tmp_path / "mg.urdf")


def test_closed_configuration_checks_the_joint_ranges(cl: gp.model.ClosedLoopModel) -> None:
    too_high = gp.pose_from_coordinates([0, 0, 0.62, 0, 0, 0])
    with pytest.raises(gp.StrokeLimitError):
        cl.closed_configuration(too_high)
    with pytest.raises(gp.GeometryError, match="damper deflection"):
        cl.closed_configuration(cl.geometry.nominal_pose, np.full(6, 0.05))
    q = cl.closed_configuration(too_high, check_limits=False)
    assert np.abs(cl.loop_residual(q)).max() < 1e-12
