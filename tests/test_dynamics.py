"""Closed-loop physics: Pinocchio constrained dynamics, partitioned coordinates."""

from __future__ import annotations

import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import gauche_pin as gp
from gauche_pin.errors import SimulationDivergedError
from gauche_pin.simulation import DynamicsParams, PlatformDynamics

ROOT = Path(__file__).resolve().parents[1]
URDF = ROOT / "urdf" / "main_gauche.urdf"
LOOPS = ROOT / "urdf" / "main_gauche.loops.toml"


@pytest.fixture()
def dyn() -> PlatformDynamics:
    return PlatformDynamics(gp.main_gauche())


def _kick(dyn: PlatformDynamics, twist_body: list[float]) -> None:
    dyn.nu = np.asarray(twist_body, dtype=float)
    dyn._legs()
    dyn._since_refresh = 0


def test_reset_is_a_static_equilibrium(dyn: PlatformDynamics) -> None:
    dyn.set_payload(2.0, [0.01, -0.02, 0.03])
    pose = gp.pose_from_coordinates([0.03, -0.02, 0.50, 0.1, 0.05, -0.08])
    dyn.reset(pose)
    weight = dyn.moving_mass * np.array([0, 0, -9.81])
    W = np.concatenate([weight, np.cross(pose.rotation @ dyn.moving_com, weight)])
    np.testing.assert_allclose(dyn.leg_forces, gp.leg_forces_from_wrench(dyn.geometry, pose, W),
                               atol=1e-10)
    np.testing.assert_allclose(dyn.delta, dyn.leg_forces / dyn.geometry.damper_stiffness)
    for _ in range(1000):
        dyn.step(np.zeros(6))
    assert np.linalg.norm(dyn.T.translation - pose.translation) < 1e-12
    assert np.linalg.norm(pin.log3(dyn.T.rotation.T @ pose.rotation)) < 1e-12


def test_moving_mass(dyn: PlatformDynamics) -> None:
    m = gp.model.MassProperties()
    assert dyn.moving_mass == pytest.approx(m.platform_mass + 6 * m.tip_mass)
    dyn.set_payload(1.5, [0, 0, 0.02])
    assert dyn.moving_mass == pytest.approx(m.platform_mass + 6 * m.tip_mass + 1.5)


# -- the inertias, from the committed URDF (read here with xml.etree, not gauche_pin) --


def _floats(text: str) -> np.ndarray:
    return np.array([float(x) for x in text.split()])


def _urdf_inertials() -> dict[str, tuple[float, np.ndarray, np.ndarray]]:
    """Every link's <inertial> of the committed URDF: (mass [kg], centre of
    mass in the link frame [m], 3×3 inertia about it [kg·m²])."""
    out = {}
    for link in ET.parse(URDF).getroot().iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        origin = inertial.find("origin")
        assert np.all(_floats(origin.get("rpy")) == 0.0)  # principal axes along the link's
        i = {k: float(v) for k, v in inertial.find("inertia").attrib.items()}
        inertia = np.array([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]],
                            [i["ixz"], i["iyz"], i["izz"]]])
        out[link.get("name")] = (float(inertial.find("mass").get("value")),
                                 _floats(origin.get("xyz")), inertia)
    return out


def _urdf_joint_origins() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(xyz [m], rpy [rad]) of every joint's <origin> in the committed URDF."""
    return {j.get("name"): (_floats(j.find("origin").get("xyz")),
                            _floats(j.find("origin").get("rpy")))
            for j in ET.parse(URDF).getroot().iter("joint")}


def _about_origin(mass: float, com: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """Rotational inertia about the frame origin (parallel-axis theorem) [kg·m²]."""
    return inertia + mass * (float(com @ com) * np.eye(3) - np.outer(com, com))


def _simplified_inertias() -> dict[str, object]:
    """What the URDF's inertias become under the documented simplification of
    :mod:`gauche_pin.simulation.dynamics`: the platform link as it is; each
    leg weightless but keeping the rotational inertia about A_i (the origin
    of its cylinder's frame) of the jack body and of the rod at the nominal
    leg length (the rod's frame at ρ_nominal along the leg axis); each tip
    (damper and spherical joint) a point of its mass at B_i, its frame's
    origin. Also the nominal leg lengths, the tips' URDF rotational inertia
    (dropped) and the moving mass and its centre of mass (platform and tips)."""
    links, joints = _urdf_inertials(), _urdf_joint_origins()
    robot = tomllib.loads(LOOPS.read_text())["robot"]
    p0, R0 = np.array(robot["nominal_position"]), np.array(robot["nominal_rotation"])
    rho, legs = [], []
    for k in range(1, 7):
        a, rpy = joints[f"leg{k}_u1"]
        b = joints[f"platform_to_B{k}"][0]
        d = p0 + R0 @ b - a
        rho.append(float(np.linalg.norm(d)))
        # The leg frame's z axis is the leg's direction at the nominal pose.
        np.testing.assert_allclose(pin.rpy.rpyToMatrix(rpy)[:, 2], d / rho[-1], atol=1e-12)
        m_c, c_c, i_c = links[f"leg{k}_cylinder"]
        m_r, c_r, i_r = links[f"leg{k}_rod"]
        rod_com = c_r + np.array([0.0, 0.0, rho[-1]])
        legs.append(_about_origin(m_c, c_c, i_c) + _about_origin(m_r, rod_com, i_r))
    m_p, c_p, i_p = links["platform"]
    tips = [links[f"leg{k}_tip"] for k in range(1, 7)]
    m_t = tips[0][0]
    assert all(t[0] == m_t and np.all(t[1] == 0.0) for t in tips)
    b_sum = sum(joints[f"platform_to_B{k}"][0] for k in range(1, 7))
    mass = m_p + 6 * m_t
    return {"platform": (m_p, c_p, i_p), "legs": legs, "tip_mass": m_t,
            "tip_inertia": tips[0][2], "rho": np.array(rho), "moving_mass": mass,
            "moving_com": (m_p * c_p + m_t * b_sum) / mass}


def _assert_inertia(actual: pin.Inertia, mass: float, com: np.ndarray, inertia: np.ndarray,
                    what: str) -> None:
    assert actual.mass == pytest.approx(mass, rel=1e-12, abs=1e-15), what
    np.testing.assert_allclose(actual.lever, com, rtol=0, atol=1e-15, err_msg=what)
    np.testing.assert_allclose(actual.inertia, inertia, rtol=1e-12, atol=1e-18, err_msg=what)


def test_the_dynamics_inertias_are_the_urdfs_under_the_documented_simplification(
        dyn: PlatformDynamics) -> None:
    """The URDF tree the dynamics integrates and its reduced model carry the
    committed URDF's inertias, simplified as documented; the one inertia
    dropped, the tips' rotational one, is negligible beside a leg's."""
    want = _simplified_inertias()
    cl, tree, reduced = dyn.closed_loop, dyn.tree_model, dyn.model
    np.testing.assert_allclose(want["rho"], dyn.geometry.nominal_leg_lengths, rtol=0,
                               atol=1e-15)
    _assert_inertia(tree.inertias[cl.platform_joint], *want["platform"], "tree platform")
    _assert_inertia(reduced.inertias[reduced.getJointId("platform")], *want["platform"],
                    "reduced platform")
    zero3 = np.zeros(3)
    for i, ((u1, u2), jack, damper) in enumerate(zip(cl.universal_joints, cl.jack_joints,
                                                     cl.damper_joints, strict=True)):
        leg = want["legs"][i]
        _assert_inertia(tree.inertias[u1], 0.0, zero3, np.zeros((3, 3)), f"tree leg {i + 1} u1")
        _assert_inertia(tree.inertias[u2], 0.0, zero3, leg, f"tree leg {i + 1}")
        _assert_inertia(tree.inertias[jack], 0.0, zero3, np.zeros((3, 3)),
                        f"tree leg {i + 1} rod")
        _assert_inertia(tree.inertias[damper], want["tip_mass"], zero3, np.zeros((3, 3)),
                        f"tree tip {i + 1}")
        _assert_inertia(reduced.inertias[reduced.getJointId(f"leg{i + 1}_u1")], 0.0, zero3,
                        np.zeros((3, 3)), f"reduced leg {i + 1} u1")
        _assert_inertia(reduced.inertias[reduced.getJointId(f"leg{i + 1}_u2")], 0.0, zero3, leg,
                        f"reduced leg {i + 1}")
        _assert_inertia(reduced.inertias[reduced.getJointId(f"leg{i + 1}_length")],
                        want["tip_mass"], zero3, np.zeros((3, 3)), f"reduced tip {i + 1}")
    assert dyn.moving_mass == pytest.approx(want["moving_mass"], rel=1e-14)
    np.testing.assert_allclose(dyn.moving_com, want["moving_com"], rtol=0, atol=1e-15)
    # The tips' own rotational inertia, dropped: 1e-6 kg·m², 1.5e-5 of a leg's swing.
    assert np.abs(want["tip_inertia"]).max() <= 1e-4 * np.abs(want["legs"][0]).max()


@pytest.fixture(scope="module")
def urdf_tree() -> pin.Model:
    """The committed URDF loaded by Pinocchio, its inertias simplified here (not
    by the dynamics' code): the KKT test's independent model."""
    want = _simplified_inertias()
    model = pin.buildModelFromUrdf(str(URDF))
    for k in range(1, 7):
        # The URDF's leg links: cardan (massless), cylinder on u2, rod on the
        # jack, tip on the damper.
        model.inertias[model.getJointId(f"leg{k}_u2")] = pin.Inertia(0.0, np.zeros(3),
                                                                    want["legs"][k - 1])
        model.inertias[model.getJointId(f"leg{k}_jack")] = pin.Inertia.Zero()
        model.inertias[model.getJointId(f"leg{k}_damper")] = pin.Inertia(
            want["tip_mass"], np.zeros(3), np.zeros((3, 3)))
        # The rod now weighs nothing: an armature keeps the tree's mass matrix
        # regular for constraintDynamics, whose jacks are free (armature·j̈ = f);
        # its value never reaches the platform (the dynamics' tree uses 1 kg).
        model.armature[model.joints[model.getJointId(f"leg{k}_jack")].idx_v] = 0.5
    return model


def test_platform_acceleration_equals_an_exact_kkt_solve(dyn: PlatformDynamics,
                                                        urdf_tree: pin.Model) -> None:
    """The integrated model (jacks locked, 24 DOF) gives the platform the
    acceleration of the URDF tree (30 DOF) with the jacks prescribed, solved
    here as a KKT system from Pinocchio's mass matrix and loop Jacobian, for
    the committed URDF with its inertias simplified by this test's own code."""
    rng = np.random.default_rng(0)
    dyn.reset(gp.pose_from_coordinates([0.02, -0.01, 0.5, 0.1, 0.05, -0.1]))
    dyn.u = rng.normal(0, 0.01, 6)
    _kick(dyn, rng.normal(0, 0.05, 6))
    a_reduced = dyn.platform_acceleration()
    m, cl = urdf_tree, dyn.closed_loop
    assert list(m.names) == list(cl.model.names) and (m.nq, m.nv) == (31, 30)  # dyn.q's layout
    d, q, v = m.createData(), dyn.q, dyn.v
    assert np.abs(cl.loop_residual(q)).max() < 1e-14
    assert np.abs(cl.loop_jacobian(q) @ v).max() < 1e-14
    tau = np.zeros(m.nv)
    tau[cl.damper_idx_v] = -dyn.leg_forces
    M = pin.crba(m, d, q)
    M = np.triu(M) + np.triu(M, 1).T
    b = pin.nonLinearEffects(m, d, q, v)
    J = cl.loop_jacobian(q)
    h = 1e-7  # J̇·v by central differences along the motion
    gamma = (cl.loop_jacobian(pin.integrate(m, q, h * v)) @ v
             - cl.loop_jacobian(pin.integrate(m, q, -h * v)) @ v) / (2 * h)
    free = np.setdiff1d(np.arange(m.nv), cl.jack_idx_v)  # the jacks are prescribed
    K = np.block([[M[np.ix_(free, free)], J[:, free].T], [J[:, free], np.zeros((18, 18))]])
    sol = np.linalg.solve(K, np.concatenate([(tau - b)[free], -gamma]))
    exact = np.zeros(m.nv)
    exact[free] = sol[:len(free)]
    np.testing.assert_allclose(a_reduced, exact[cl.platform_idx_v], rtol=1e-6, atol=1e-9)
    # And Pinocchio's constrained dynamics of the full tree agrees too.
    cms = cl.rigid_constraint_models()
    cds = pin.StdVec_RigidConstraintData()
    for cm in cms:
        cds.append(cm.createData())
    pin.initConstraintDynamics(m, d, cms, cds)
    a_tree = pin.constraintDynamics(m, d, q, v, tau, cms, cds, pin.ProximalSettings(
        1e-12, 1e-12, 0.0, 1))
    np.testing.assert_allclose(a_tree[cl.platform_idx_v], a_reduced, rtol=1e-6, atol=1e-9)


def test_loops_stay_closed_and_velocities_consistent(dyn: PlatformDynamics) -> None:
    rng = np.random.default_rng(1)
    cl = dyn.closed_loop
    _kick(dyn, [0.02, -0.01, 0.01, 0.1, -0.05, 0.2])
    for _ in range(500):
        dyn.step(rng.uniform(-0.02, 0.02, 6))
    assert np.abs(cl.loop_residual(dyn.q)).max() < 1e-14
    assert np.abs(cl.loop_jacobian(dyn.q) @ dyn.v).max() < 1e-14
    np.testing.assert_allclose(cl.leg_lengths(dyn.q), dyn.rho, atol=1e-15)


@pytest.mark.slow
def test_drift_below_1e9_after_1e5_steps(dyn: PlatformDynamics) -> None:
    """After 1e5 steps the physics' leg lengths still equal the foundation's
    inverse kinematics of its pose, the jacks are where their executed speeds
    took them, and the URDF tree's loops (Pinocchio's kinematics) are closed."""
    rng = np.random.default_rng(2)
    g, cl = dyn.geometry, dyn.closed_loop
    speeds = rng.uniform(-0.005, 0.005, 6)
    jacks = dyn.j.copy()
    worst = 0.0
    for k in range(100_000):
        if k % 5000 == 0:
            speeds = -np.sign(dyn.rho - g.nominal_leg_lengths) * 0.002 \
                + rng.uniform(-0.002, 0.002, 6)
        dyn.step(speeds)
        jacks += dyn.params.dt * dyn.u
        if k % 1000 == 999:
            worst = max(worst, float(np.abs(dyn.rho - g.leg_lengths(dyn.T)).max()))
    assert dyn.time == pytest.approx(100.0)
    assert not dyn.force_limited.any() and not dyn.stroke_limited.any()
    assert worst < 1e-9
    np.testing.assert_allclose(dyn.rho, gp.inverse_kinematics(g, dyn.T), rtol=0, atol=1e-9)
    np.testing.assert_allclose(dyn.j, jacks, rtol=0, atol=1e-9)
    assert np.abs(cl.loop_residual(dyn.q)).max() < 1e-9
    R = dyn.T.rotation
    assert np.abs(R.T @ R - np.eye(3)).max() < 1e-12


def test_leg_lengths_are_exact_at_every_step(dyn: PlatformDynamics) -> None:
    """Between evaluations of the constrained dynamics the leg lengths and
    forces are still those of the pose: a random ±2 cm/s jack run, compared
    with the foundation's inverse kinematics at every step."""
    rng = np.random.default_rng(11)
    g = dyn.geometry
    k, c = g.damper_stiffness, dyn.params.damper_damping
    worst_rho = worst_f = 0.0
    for step in range(1500):
        if step % 50 == 0:
            speeds = rng.uniform(-0.02, 0.02, 6)
        dyn.step(speeds)
        rho = g.leg_lengths(dyn.T)
        Jinv = gp.inverse_jacobian(g, dyn.T)
        f = k * (rho - dyn.j) + c * (Jinv @ dyn.twist_world - dyn.u)
        worst_rho = max(worst_rho, float(np.abs(dyn.rho - rho).max()))
        worst_f = max(worst_f, float(np.abs(dyn.leg_forces - f).max()))
    assert worst_rho < 1e-12  # [m]; one potentiometer count is 61 µm
    assert worst_f < 1e-6  # [N]; one force count is 0.15 N


def test_held_inverse_mass_matrix_is_pinocchios_derivative(dyn: PlatformDynamics) -> None:
    """The map held between evaluations: ∂a/∂τ_platform from the KKT
    factorisation equals computeConstraintDynamicsDerivatives' ddq_dtau, and
    the legs act through J_bᵀ (ddq_dtau's leg columns = M⁻¹·J_bᵀ)."""
    rng = np.random.default_rng(4)
    dyn.reset(gp.pose_from_coordinates([0.03, 0.01, 0.49, 0.2, -0.1, 0.05]))
    dyn.u = rng.uniform(-0.01, 0.01, 6)
    _kick(dyn, rng.normal(0, 0.05, 6))
    a = dyn._refresh(dyn._platform_wrench(None), -dyn.leg_forces, derivatives=True)
    held = dyn._Kp.copy()
    np.testing.assert_allclose(a, dyn.platform_acceleration(), rtol=0, atol=1e-9)
    pin.computeConstraintDynamicsDerivatives(dyn.model, dyn.data, dyn._cms, dyn._cds, dyn._prox)
    K = dyn.data.ddq_dtau
    scale = np.abs(held).max()
    np.testing.assert_allclose(held, K[:6, :6], rtol=0, atol=1e-10 * scale)
    Jinv = gp.inverse_jacobian(dyn.geometry, dyn.T)  # world twist at C -> leg rates
    R = dyn.T.rotation
    Jb = np.hstack([Jinv[:, :3] @ R, Jinv[:, 3:] @ R])  # body twist -> leg rates
    legs = 6 + 3 * np.arange(6) + 2  # the leg-length velocities of the model
    np.testing.assert_allclose(K[:6, legs], held @ Jb.T, rtol=0, atol=1e-10 * scale)
    # And the held map reproduces the exact acceleration it was taken at.
    np.testing.assert_allclose(held @ (dyn._platform_wrench(None) - Jb.T @ dyn.leg_forces)
                               + dyn._bias, a, rtol=0, atol=1e-9)


def _free_energy_ratio(payload: float, com: list[float], kick: list[float],
                       refresh: int = 20) -> float:
    """Energy left after 5 s of free, undamped motion, relative to the kick's."""
    dyn = PlatformDynamics(gp.main_gauche(), DynamicsParams(damper_damping=0.0,
                                                           operator_refresh=refresh))
    dyn.set_payload(payload, com)
    dyn.reset()
    rest = dyn.energy()["total"]
    _kick(dyn, kick)
    motion = dyn.energy()["total"] - rest
    for _ in range(5000):
        dyn.step(np.zeros(6))
    return (dyn.energy()["total"] - rest) / motion


@pytest.mark.parametrize("kick", [[0.002, 0, 0, 0, 0, 0], [0, 0.002, 0, 0, 0, 0.02],
                                  [0, 0, 0, 0.02, 0, 0]])
@pytest.mark.parametrize(("payload", "com"), [(0.0, [0, 0, 0]), (20.0, [0, 0, 0.15])])
def test_slow_sway_keeps_its_energy(payload: float, com: list[float], kick: list[float]) -> None:
    """No false damping between evaluations: the loaded legs' geometric
    stiffness is kept, so a slow sway mode keeps its energy over 5 s as with
    an exact evaluation at every step (a held leg-force map lost 2/3 of it)."""
    ratio = _free_energy_ratio(payload, com, kick)
    assert ratio == pytest.approx(1.0, abs=0.03)
    # The held map is re-evaluated within 10 µm of leg motion, over which the
    # legs' swing changes M⁻¹ by about Δρ/ρ = 2e-5: the energy left differs
    # from an exact evaluation at every step by ~1e-4 (measured ≤ 5e-5; the
    # held leg-force map of old lost 2/3 of it).
    assert ratio == pytest.approx(_free_energy_ratio(payload, com, kick, refresh=1), abs=5e-4)


def test_energy_is_conserved_without_damping_and_decays_with_it() -> None:
    g = gp.main_gauche()
    for damping in (0.0, 100.0):
        dyn = PlatformDynamics(g, DynamicsParams(damper_damping=damping))
        rest = dyn.energy()["total"]
        _kick(dyn, [0.01, 0.0, 0.01, 0.05, 0.0, 0.1])
        motion = dyn.energy()["total"] - rest  # the kick's energy [J]
        e = []
        for _ in range(3000):
            dyn.step(np.zeros(6))
            e.append(dyn.energy()["total"] - rest)
        e = np.array(e)
        if damping == 0.0:
            # Semi-implicit Euler is symplectic: the energy oscillates (about
            # ω·dt/2 of it at the stiffest mode) but does not drift.
            assert np.ptp(e) < 0.5 * motion
            assert abs(e[-500:].mean() - e[:500].mean()) < 0.02 * motion
        else:
            assert e[-1] < 0.05 * motion
            window = e.reshape(30, 100).max(axis=1)
            assert np.all(np.diff(window) < 1e-3 * motion)


def test_vertical_mode_frequency_matches_the_stiffness() -> None:
    """Undamped vertical oscillation: ω² = K_zz / M with K = k·Jinvᵀ·Jinv."""
    g = gp.main_gauche()
    dyn = PlatformDynamics(g, DynamicsParams(damper_damping=0.0))
    z0 = dyn.T.translation[2]
    _kick(dyn, [0, 0, 1e-3, 0, 0, 0])
    z = []
    for _ in range(400):
        dyn.step(np.zeros(6))
        z.append(dyn.T.translation[2] - z0)
    z = np.array(z)
    crossings = np.flatnonzero((z[:-1] > 0) & (z[1:] <= 0))
    period = np.diff(crossings).mean() * dyn.params.dt
    Jinv = gp.inverse_jacobian(g, g.nominal_pose)
    K_zz = g.damper_stiffness * (Jinv.T @ Jinv)[2, 2]
    expected = 2 * np.pi / np.sqrt(K_zz / dyn.moving_mass)
    assert period == pytest.approx(expected, rel=0.02)


def test_force_limit_makes_the_jacks_yield() -> None:
    g = gp.main_gauche().with_legs(max_force=50.0)  # the jacks' limit is the legs' hardware
    dyn = PlatformDynamics(g, DynamicsParams())
    # A sudden 240 N push: statically within the six jacks' 300 N, but the
    # dynamic overshoot reaches the limit and the jacks yield.
    push = np.array([0, 0, -240.0, 0, 0, 0])
    yielded = False
    fastest = 0.0
    for _ in range(300):
        before = dyn.j.copy()
        dyn.step(np.zeros(6), push)
        assert np.abs(dyn.leg_forces).max() <= 50.0 + 1e-9
        slipped = dyn.force_limited
        yielded |= bool(slipped.any())
        # The clutch's slip is the jacks' real rate; the servos drove nothing.
        np.testing.assert_allclose(dyn.j - before, dyn.params.dt * dyn.u, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(dyn.drive_speeds, 0.0)
        assert np.all(dyn.u[~slipped] == 0.0)
        np.testing.assert_allclose(np.abs(dyn.leg_forces[slipped]), 50.0, rtol=1e-12)
        assert np.all(dyn.leg_forces[slipped] * dyn.u[slipped] > 0.0)  # it dissipates
        fastest = max(fastest, float(np.abs(dyn.u).max()))
    assert yielded
    assert fastest > 0.02  # a slip is not bound by the servo's 2 cm/s


def test_bad_parameters() -> None:
    with pytest.raises(gp.ConfigurationError, match="damper_damping"):
        DynamicsParams(damper_damping=-1.0)
    with pytest.raises(gp.ConfigurationError, match="dt"):
        DynamicsParams(dt=0.0)
    dyn = PlatformDynamics(gp.main_gauche())
    with pytest.raises(gp.ConfigurationError, match="mass"):
        dyn.set_payload(-1.0, [0, 0, 0])
    with pytest.raises(gp.NonFiniteError):
        dyn.set_payload(1.0, [0, np.nan, 0])
    with pytest.raises(gp.ConfigurationError, match="1000"):
        dyn.set_payload(1e6, [0, 0, 0])
    with pytest.raises(gp.ConfigurationError, match="within 1 m"):
        dyn.set_payload(1.0, [10.0, 0, 0])
    with pytest.raises(gp.StrokeLimitError):
        dyn.reset(gp.pose_from_coordinates([0, 0, 0.75, 0, 0, 0]))


# -- step size and divergence ------------------------------------------------------


def test_a_step_beyond_the_stability_limit_is_refused() -> None:
    g = gp.main_gauche()
    omega, dt_max = PlatformDynamics(g).stability_limit()
    # The stiffest mode (vertical and tilting) against ω²·dt·(dt + 2c/k) < 4.
    assert 300.0 < omega < 450.0
    c_over_k = 100.0 / g.damper_stiffness
    assert omega**2 * dt_max * (dt_max + 2 * c_over_k) == pytest.approx(4.0)
    for params, value in ((DynamicsParams(dt=0.006), "0.006"),
                          (DynamicsParams(dt=0.9 * dt_max + 1e-5), f"{0.9 * dt_max + 1e-5!r}"),
                          (DynamicsParams(damper_damping=1500.0), "0.001")):
        with pytest.raises(gp.ConfigurationError, match="stability limit") as info:
            PlatformDynamics(g, params)
        assert info.value.key == "dt" and value in str(info.value)
        assert f"{0.9 * PlatformDynamics(g).stability_limit()[1]:.4g}" in str(info.value) \
            or params.damper_damping != 100.0
    PlatformDynamics(g, DynamicsParams(dt=0.9 * dt_max - 1e-5))  # just inside: accepted
    # A heavier platform only lowers the frequencies, a far pose moves them little.
    dyn = PlatformDynamics(g)
    dyn.set_payload(20.0, [0, 0, 0.15])
    assert dyn.stability_limit()[0] < omega
    dyn.reset(gp.pose_from_coordinates([0.08, 0.08, 0.5, 0.3, 0.1, 0.0]))
    assert dyn.stability_limit()[1] > 0.9 * dt_max


def test_the_stability_limit_is_the_real_one(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without the check, a step just inside the limit stays bounded and one
    just beyond it grows until the jacks' clutches slip; a blow-up raises."""
    from gauche_pin.simulation import dynamics

    g = gp.main_gauche()
    dt_max = PlatformDynamics(g).stability_limit()[1]
    monkeypatch.setattr(dynamics, "STABILITY_MARGIN", 10.0)
    peaks = []
    for factor in (0.97, 1.03):
        dyn = PlatformDynamics(g, DynamicsParams(dt=factor * dt_max))
        _kick(dyn, [0, 0, 1e-3, 0.01, 0, 0])
        peak = 0.0
        for _ in range(3000):
            dyn.step(np.zeros(6))
            peak = max(peak, float(np.abs(dyn.leg_forces).max()))
        peaks.append(peak)
    assert peaks[0] < 50.0  # [N]: the kick's own oscillation
    assert peaks[1] >= 1500.0 - 1e-9  # grew until the clutches slipped
    dyn = PlatformDynamics(g, DynamicsParams(dt=0.006))
    _kick(dyn, [0, 0, 1e-3, 0, 0, 0])
    with pytest.raises(SimulationDivergedError, match="not finite") as info:
        for _ in range(2000):
            dyn.step(np.zeros(6))
    assert isinstance(info.value, FloatingPointError) and info.value.quantity == "leg forces"
    assert info.value.time > 0.0 and "0.006" in str(info.value)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy on the NaN, before the raise
def test_a_non_finite_state_raises_at_once(dyn: PlatformDynamics) -> None:
    dyn.step(np.zeros(6))
    dyn.nu = np.array([0, 0, np.nan, 0, 0, 0])
    with pytest.raises(SimulationDivergedError):
        dyn.step(np.zeros(6))
    dyn.reset()  # a reset recovers
    dyn.step(np.zeros(6), np.array([0, 0, 1.0, 0, 0, 0]))
    with pytest.raises(SimulationDivergedError):
        dyn.step(np.zeros(6), np.array([0, 0, np.inf, 0, 0, 0]))
