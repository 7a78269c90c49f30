"""The controllers: the leg-speed QP and its solvers, the estimation, the
hybrid force law and the position/velocity controllers in closed loop with
the emulator (RR-1003 §2.2, Fig. 2.1, §4.5)."""

from __future__ import annotations

import dataclasses
import itertools
import math
import types
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import gauche_pin as gp
from gauche_pin._config import load_toml
from gauche_pin.control import (
    CONTROLLERS,
    CartesianPositionController,
    HybridForceController,
    JointPositionController,
    LegSpeedQP,
    LimitParams,
    Mode,
    QPProblem,
    QPResult,
    QPSolver,
    Status,
    VelocityController,
    available_solvers,
    load_controller,
    make_solver,
)
from gauche_pin.control.estimation import (
    GlitchFilter,
    PoseEstimator,
    remove_friction,
    weight_wrench,
)
from gauche_pin.control.leg_qp import log_manipulability_gradient, manipulability
from gauche_pin.errors import (
    ConfigurationError,
    GauchePinError,
    InputShapeError,
    MissingFileError,
    NonFiniteError,
    StrokeLimitError,
)
from gauche_pin.hardware import Emulator, Reading
from gauche_pin.kinematics._kernels import jinv_at
from gauche_pin.simulation import Outline, PlanarObjectContact

ROOT = Path(__file__).resolve().parents[1]
G = gp.main_gauche()
Z0 = float(G.nominal_pose.translation[2])
PERIOD = 0.016  # a control period [s]: the shared-memory link's
LINK = {"period": PERIOD}  # the limits of a controller built without a robot
SOLVERS = available_solvers()
OTHER_SOLVERS = [s for s in SOLVERS if s != "osqp"]


# -- helpers -------------------------------------------------------------------


def random_pose(rng: np.random.Generator, lateral: float = 0.05, angle: float = 0.15) -> pin.SE3:
    p = G.nominal_pose.translation + rng.uniform(-1, 1, 3) * (lateral, lateral, 0.03)
    return pin.SE3(pin.exp3(rng.uniform(-angle, angle, 3)), p)


def random_problem(rng: np.random.Generator, builder: LegSpeedQP) -> QPProblem:
    """A QP like the controller's, with limits that often bind: large
    twists, forces up to the limit, C near the workspace's edge, orders in
    flight."""
    T = random_pose(rng)
    Jinv, rho = jinv_at(G, T.homogeneous)
    J = np.linalg.inv(Jinv)
    twist = np.concatenate([rng.uniform(-0.06, 0.06, 3), rng.uniform(-0.2, 0.2, 3)])
    forces = rng.uniform(-1, 1, 6) * rng.choice([20.0, 150.0, 280.0])
    pending = rng.uniform(-1e-4, 1e-4, 6) if rng.random() < 0.5 else None
    return builder.build(J, rho, forces, T.translation, twist, pending=pending)


def face_scenario(preset: str = "ideal", *, k_n: float = 2e4, seed: int = 0, **params):
    """The emulator with a block on the platform whose face (y = −2 cm in the
    platform frame) is 0.5 mm from a fixed spherical tool, the sensors
    calibrated (as the calibration task leaves them), and a hybrid force
    controller that searches along −y then follows the face."""
    emu = Emulator.from_preset(preset, seed=seed)
    emu.set_force_calibration(emu.true_force_calibration)
    block = Outline(np.array([(-30.0, -20.0), (30.0, -20.0), (30.0, 20.0), (-30.0, 20.0)]) * 1e-3,
                    0.0, 0.03, 0.3, 0.3)
    contact = PlanarObjectContact(block, [0.0, -0.0225, Z0 + 0.015], k_n=k_n)
    emu.add_contact(contact)
    limits = {"period": emu.link_period, "latency": emu.order_latency}
    limits.update(params.pop("limits", {}))
    defaults = dict(search_velocity=(0.0, -4e-4, 0.0), search_distance=0.01,
                    friction_estimate=0.3)
    defaults.update(params)
    controller = HybridForceController.from_params(limits=limits, **defaults)
    return emu, contact, controller


def run(emu: Emulator, controller, seconds: float, each=None) -> list:
    commands = []
    for _ in range(round(seconds / emu.link_period)):
        reading = emu.read()
        command = controller.update(reading)
        commands.append(command)
        emu.command_velocity(command.rho_dot)
        emu.advance(emu.link_period)
        if each is not None:
            each(emu, command)
    return commands



# -- the physics behind the closed-loop tolerances -----------------------------------

MU = 0.3
"""Friction of face_scenario's block, and its controller's estimate μ̂."""


def sensing_error(command, contact, planar: bool = True) -> float:
    """‖F − F_true‖ [N]: the force the controller reads, −(J⁻ᵗf − weight)
    before the friction correction, against the contact's true force (in the
    task plane when ``planar``). With exact sensors (ideal preset) this is
    the inertia force of the platform and its swinging legs, which a static
    reading takes for load; the faulty presets add quantisation and noise."""
    e = command.diagnostics.wrench[:3] + contact.info.force
    if planar:
        e[2] = 0.0
    return float(np.linalg.norm(e))


def estimate_bands(forces: np.ndarray, normal_forces: np.ndarray, r: np.ndarray,
                   mu: float = MU) -> tuple[np.ndarray, np.ndarray]:
    """The range of ‖F_c‖ the friction correction can give at each cycle of a
    contact phase but its first, from the true normal forces N and the
    sensing errors r [N] (§2.2, "module de correction de force").

    Args:
        forces: (k, 3) the estimates F_c of k consecutive contact cycles.
        normal_forces, r: (k,) the true N and the sensing errors.

    Returns:
        (lo, hi), each (k − 1,), for cycles 1 … k − 1 (the first has no
        tangent yet, so no correction).

    The correction subtracts s = μ̂‖F‖/√(1 + μ̂²) along the tangent t of the
    last cycle (orthogonal to the last F_c), so that
    ‖F_c‖² = ‖F‖²/(1 + μ̂²) − 2s·(F_c·t): the friction leaves ‖F‖/√(1 + μ̂²)
    whatever its direction, plus a lag term, |F_c·t| = ‖F_c‖·|sin Δθ| with Δθ
    the turn of F_c since the last cycle. With μ̂ = μ and Coulomb's
    |f_t| ≤ μN, ‖F‖ = √(N² + f_t²) ± r lies in [N − r, N√(1 + μ²) + r], so
    N/√(1 + μ²) ≤ ‖F_c‖ ≤ N up to the sensing and lag terms, with equality
    while sliding (the lower end, a stuck contact, is 4.2 % low for μ = 0.3).
    The sensing term is taken as (1 + μ)·r, above r/√(1 + μ²).
    """
    f = np.asarray(forces, dtype=float)
    magnitude = np.linalg.norm(f, axis=1)
    cos = np.einsum("ij,ij->i", f[1:], f[:-1]) / (magnitude[1:] * magnitude[:-1])
    lag = mu * magnitude[1:] * np.sqrt(np.clip(1.0 - cos**2, 0.0, 1.0))
    n, e = np.asarray(normal_forces)[1:], (1.0 + mu) * np.asarray(r)[1:]
    return n / math.sqrt(1.0 + mu * mu) - e - lag, n + e + lag


def quantisation_bias(emu: Emulator, direction) -> float:
    """Largest deterministic error [N] of the force read along the unit
    ``direction``: half a count of rounding on each leg (when the preset
    quantises) and the gauges' non-linearity, through F = Σ f_i n_i."""
    p, legs = emu.params, emu.geometry.legs
    per_leg = (legs.force_count / 2 if p.quantize_forces else 0.0) \
        + p.force_nonlinearity * legs.sensor_range
    n = gp.inverse_jacobian(G, emu.truth().pose)[:, :3]
    return float(np.abs(n @ np.asarray(direction, dtype=float)).sum()) * per_leg


def contact_stiffness(contact: PlanarObjectContact, normal) -> float:
    """Stiffness [N/m] of the force along ``normal`` at the contact point: the
    tool holder's k_n in series with the platform's damper compliance there,
    wᵀ K⁻¹ w with K = k J⁻ᵗ J⁻¹ at nominal and w the unit wrench at C."""
    Jinv = gp.inverse_jacobian(G, G.nominal_pose)
    K = G.damper_stiffness * Jinv.T @ Jinv
    n = np.asarray(normal, dtype=float)
    arm = contact.tool_position - G.nominal_pose.translation
    w = np.concatenate([n, np.cross(arm, n)])
    return 1.0 / (w @ np.linalg.solve(K, w) + 1.0 / contact.k_n)


def loaded_velocity(emu: Emulator, velocity) -> np.ndarray:
    """The velocity [m/s] of C when the jacks run at J⁻¹·v with J⁻¹ the rigid
    inverse Jacobian, as the controllers order (v = (velocity, 0) at nominal).

    The dampers hold the moving mass: their static forces f(X) = J⁻ᵗ⁻¹W(X)
    change along the path, so the platform follows k(J⁻¹Ẋ − ρ̇_jack) =
    (∂f/∂X)·Ẋ, i.e. Ẋ = (J⁻¹ − (∂f/∂X)/k)⁻¹·J⁻¹·v: 2.2 % faster than v for a
    lateral motion of the main gauche, exact for a vertical one.
    """
    dyn = emu.dynamics
    mass, com = dyn.moving_mass, dyn.moving_com

    def static_forces(T: pin.SE3) -> np.ndarray:
        weight = mass * np.array([0.0, 0.0, -9.81])
        return gp.leg_forces_from_wrench(G, T, np.concatenate(
            [weight, np.cross(T.rotation @ com, weight)]))

    def moved(xi: np.ndarray) -> pin.SE3:
        T = G.nominal_pose
        return pin.SE3(pin.exp3(xi[3:]) @ T.rotation, T.translation + xi[:3])

    h = 1e-6  # [m, rad]
    dfdx = np.column_stack([(static_forces(moved(h * e)) - static_forces(moved(-h * e)))
                            / (2 * h) for e in np.eye(6)])
    Jinv = gp.inverse_jacobian(G, G.nominal_pose)
    v = np.concatenate([np.asarray(velocity, dtype=float), np.zeros(3)])
    return np.linalg.solve(Jinv - dfdx / G.damper_stiffness, Jinv @ v)[:3]


# -- the QP ----------------------------------------------------------------------


@pytest.mark.parametrize("name", SOLVERS)
def test_with_no_binding_limit_the_qp_returns_jinv_times_the_twist(name):
    rng = np.random.default_rng(1)
    builder = LegSpeedQP(G, LimitParams(period=PERIOD))
    solver = make_solver(name)
    for _ in range(10):
        T = random_pose(rng, 0.02, 0.05)
        Jinv, rho = jinv_at(G, T.homogeneous)
        twist = np.concatenate([rng.uniform(-2e-3, 2e-3, 3), rng.uniform(-5e-3, 5e-3, 3)])
        problem = builder.build(np.linalg.inv(Jinv), rho, rng.uniform(-20, 20, 6),
                                T.translation, twist)
        result = solver.solve(problem)
        assert result.solved, result.status
        np.testing.assert_allclose(result.x, Jinv @ twist, rtol=0, atol=2e-9)
        assert np.abs(result.y).max() < 1e-6


def test_osqp_solutions_satisfy_the_kkt_conditions_on_random_cycles():
    rng = np.random.default_rng(7)
    builder = LegSpeedQP(G, LimitParams(period=PERIOD))
    solver = make_solver("osqp")
    solved = binding = 0
    for _ in range(60):
        problem = random_problem(rng, builder)
        result = solver.solve(problem)
        if not result.solved:
            assert result.infeasible
            continue
        solved += 1
        binding += bool(np.abs(result.y).max() > 1e-6)
        r = problem.kkt_residuals(result.x, result.y)
        scale = max(float(np.abs(problem.q).max()), 1e-6)
        assert r["stationarity"] <= 1e-5 * scale, r
        assert r["primal"] <= 1e-7, r
        assert r["dual"] <= 1e-9, r
        assert r["complementarity"] <= 1e-8, r
    assert solved >= 50 and binding >= 20, (solved, binding)


def test_the_test_install_has_solvers_to_compare_with_osqp():
    """The test extra installs daqp and quadprog: the comparison below must
    not be vacuous."""
    assert {"daqp", "quadprog"} <= set(OTHER_SOLVERS), SOLVERS


@pytest.mark.parametrize("name", OTHER_SOLVERS)
def test_every_installed_solver_agrees_with_osqp(name):
    rng = np.random.default_rng(11)
    builder = LegSpeedQP(G, LimitParams(period=PERIOD))
    osqp, other = make_solver("osqp"), make_solver(name)
    worst = 0.0
    compared = 0
    for _ in range(40):
        problem = random_problem(rng, builder)
        a, b = osqp.solve(problem), other.solve(problem)
        assert a.solved == b.solved, (a.status, b.status)
        if a.solved:
            worst = max(worst, float(np.abs(a.x - b.x).max()))
            compared += 1
    print(f"{name}: largest difference from OSQP {worst:.2e} m/s over {compared} QPs")
    assert compared >= 30
    assert worst <= 1e-6


def test_the_force_bound_holds_for_any_contact_stiffness():
    """Physics behind LegSpeedQP.force_bound: jacks in series with dampers of
    stiffness k, the platform held by a contact of any stiffness K_c (PSD,
    up to rigid in some directions): the leg forces change by at most
    k·‖Δρ‖ for a jack motion Δρ."""
    rng = np.random.default_rng(3)
    k = G.damper_stiffness
    for _ in range(200):
        T = random_pose(rng)
        Jinv, _ = jinv_at(G, T.homogeneous)
        rank = int(rng.integers(0, 7))
        B = rng.normal(size=(6, rank)) * 10.0 ** rng.uniform(2, 9, rank)
        Kc = B @ B.T
        d_jack = rng.normal(size=6) * 1e-4
        # Equilibrium of the platform: −Jinvᵀ Δf − K_c δx = 0 with
        # Δf = k (Jinv δx − Δρ_jack).
        dx = np.linalg.solve(k * Jinv.T @ Jinv + Kc, k * Jinv.T @ d_jack)
        df = k * (Jinv @ dx - d_jack)
        assert np.abs(df).max() <= k * np.linalg.norm(d_jack) * (1 + 1e-9)


def test_box_bounds_combine_speed_stroke_force_and_orders_in_flight():
    limits = LimitParams(period=0.016)
    builder = LegSpeedQP(G, limits)
    lo, hi = G.stroke
    T, F, k = 0.016, builder.limits.force_limit, G.damper_stiffness
    assert F == pytest.approx(0.95 * G.legs.sensor_range)  # the hardware's, resolved
    rho = np.full(6, 0.5 * (lo + hi))
    lower, upper = builder.box(rho, np.zeros(6))
    np.testing.assert_allclose(upper, 0.02)
    np.testing.assert_allclose(lower, -0.02)
    rho[2] = hi - 1e-4  # 0.1 mm below the top: 6.25 mm/s at most
    lower, upper = builder.box(rho, np.zeros(6))
    assert upper[2] == pytest.approx(1e-4 / T)
    forces = np.zeros(6)
    forces[4] = F - 10.0  # 10 N of room: ‖x‖ ≤ 10/(k·T) m/s
    lower, upper = builder.box(np.full(6, 0.5 * (lo + hi)), forces)
    np.testing.assert_allclose(upper, 10.0 / (k * T * math.sqrt(6)))
    pending = np.full(6, 1e-5)
    _, upper_p = builder.box(np.full(6, 0.5 * (lo + hi)), forces, pending)
    room = 10.0 / k - np.linalg.norm(pending)
    np.testing.assert_allclose(upper_p, room / (T * math.sqrt(6)))
    forces = np.array([F + 5.0, -F - 5.0, 0.0, 1.0, -1.0, 0.0])  # overloaded: undo only
    lower, upper = builder.box(np.full(6, 0.5 * (lo + hi)), forces)
    assert lower[0] == 0.0 and upper[0] == 0.02  # tensed: may only extend
    assert lower[1] == -0.02 and upper[1] == 0.0  # compressed: may only retract


def test_contradictory_or_nan_bounds_are_an_infeasible_result_for_every_solver():
    P, q, A = np.eye(2), np.zeros(2), np.eye(2)
    for name in SOLVERS:
        solver = make_solver(name)
        for lo, hi in (([1.0, 0.0], [0.0, 1.0]), ([np.nan, 0.0], [1.0, 1.0])):
            result = solver.solve(QPProblem(P, q, A, np.array(lo), np.array(hi), ("a", "b")))
            assert not result.solved and result.infeasible and "a" in result.status
            np.testing.assert_array_equal(result.x, 0.0)


def test_osqp_detects_a_primal_infeasible_problem():
    """Box |x| ≤ 1 and a row asking x₀ + x₁ ≥ 3: no contradiction row by row."""
    problem = QPProblem(np.eye(2), np.zeros(2), np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]),
                        np.array([-1.0, -1.0, 3.0]), np.array([1.0, 1.0, np.inf]),
                        ("x0", "x1", "sum"))
    result = make_solver("osqp").solve(problem)
    assert not result.solved and result.infeasible


def test_solver_names_and_settings_are_validated():
    assert SOLVERS[0] == "osqp"
    with pytest.raises(ConfigurationError, match="installed: osqp"):
        make_solver("no_such_solver")
    from gauche_pin.control.qp import OSQPSolver

    for bad in ({"eps": 0.0}, {"max_iter": 0}, {"check_termination": 1.5},
                {"time_limit": -1.0}, {"eps": True}):
        with pytest.raises(ConfigurationError):
            OSQPSolver(**bad)


def test_manipulability_gradient_matches_finite_differences_along_random_twists():
    rng = np.random.default_rng(5)
    for _ in range(5):
        T = random_pose(rng)
        H = T.homogeneous
        grad = log_manipulability_gradient(G, H)
        xi = rng.normal(size=6)
        xi /= np.linalg.norm(xi)
        h = 1e-4
        plus = pin.SE3(pin.exp3(h * xi[3:]) @ T.rotation, T.translation + h * xi[:3])
        minus = pin.SE3(pin.exp3(-h * xi[3:]) @ T.rotation, T.translation - h * xi[:3])
        fd = (math.log(manipulability(G, plus.homogeneous))
              - math.log(manipulability(G, minus.homogeneous))) / (2 * h)
        assert grad @ xi == pytest.approx(fd, rel=1e-5, abs=1e-6)


def test_the_singularity_margin_forbids_steps_towards_lower_manipulability():
    emu = Emulator.from_preset("ideal")
    controller = VelocityController.from_params(limits={"period": emu.link_period,
                                                        "singularity_margin": 10.0})
    reading = emu.read()
    H = G.nominal_pose.homogeneous
    grad = log_manipulability_gradient(G, H)
    towards = -1e-3 * grad / np.linalg.norm(grad)
    controller.set_velocity(towards)
    command = controller.update(reading)
    assert command.ok and "singularity" in command.diagnostics.active
    twist = controller.pose_estimator.jacobian @ command.rho_dot
    assert grad @ twist >= -1e-9
    controller.set_velocity(-towards)  # away from the singularity: free
    command = controller.update(reading)
    np.testing.assert_allclose(controller.pose_estimator.jacobian @ command.rho_dot, -towards,
                               atol=1e-8)


# -- estimation ------------------------------------------------------------------


def test_weight_wrench_is_the_moment_of_the_weight_about_c():
    rng = np.random.default_rng(2)
    for _ in range(5):
        T = random_pose(rng)
        com = rng.uniform(-0.05, 0.05, 3)
        w = weight_wrench(T, 3.0, com)
        force = np.array([0.0, 0.0, -3.0 * 9.81])
        np.testing.assert_allclose(w[:3], force)
        np.testing.assert_allclose(w[3:], np.cross(T.rotation @ com, force), atol=1e-12)


def test_at_rest_in_free_space_the_contact_wrench_estimate_is_zero():
    """Static equilibrium: the measured leg forces hold exactly the moving
    mass, so F = −(J⁻ᵗf − weight) vanishes (ideal preset, nominal mass)."""
    emu = Emulator.from_preset("ideal")
    emu.advance(0.5)
    controller = VelocityController.from_params(limits={"period": emu.link_period})
    command = controller.update(emu.read())
    # Exactly, to round-off: the reset is the static equilibrium of the
    # physics' own moving mass, which is the controller's nominal one (about
    # 1e-12 N measured; one force count is 0.15 N).
    assert np.abs(command.diagnostics.wrench[:3]).max() < 1e-9  # [N]
    assert np.abs(command.diagnostics.wrench[3:]).max() < 1e-10  # [N·m]


def test_remove_friction_recovers_the_normal_force_of_a_sliding_contact():
    rng = np.random.default_rng(4)
    for _ in range(10):
        n = rng.normal(size=3)
        t = np.cross(n, rng.normal(size=3))
        t /= np.linalg.norm(t)
        mu = rng.uniform(0.05, 0.6)
        measured = n + mu * np.linalg.norm(n) * t
        np.testing.assert_allclose(remove_friction(measured, t, mu), n, atol=1e-12)
    np.testing.assert_array_equal(remove_friction(np.ones(3), None, 0.3), np.ones(3))


def test_glitch_filter_rejects_spikes_and_accepts_lasting_changes():
    f = GlitchFilter(threshold=20, persist=2)
    counts = np.full(6, 100)
    forces = counts * 0.15
    no = np.zeros(6, dtype=bool)
    out, rejected = f.filter(forces, counts, no)
    assert not rejected.any()
    spike = counts.copy()
    spike[2] += 25
    out, rejected = f.filter(spike * 0.15, spike, no)
    assert rejected.tolist() == [False, False, True, False, False, False]
    assert out[2] == pytest.approx(15.0)
    out, rejected = f.filter(forces, counts, no)  # the spike was alone
    assert not rejected.any()
    step = counts + 40  # a real change: believed on its second reading
    assert f.filter(step * 0.15, step, no)[1].all()
    out, rejected = f.filter(step * 0.15, step, no)
    assert not rejected.any() and out[0] == pytest.approx(140 * 0.15)
    saturated = no.copy()
    saturated[5] = True
    assert f.filter(step * 0.15, step, saturated)[1][5]


def _counts_and_forces(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return counts * 0.146, counts


@pytest.mark.parametrize("threshold", [20, None])
def test_a_saturated_count_is_never_a_force_even_after_a_jump(threshold):
    """Figs 2.17 and 2.35's spikes: a glitch, then a saturated reading of the
    same leg, counted as two readings of a lasting change and believed.
    A saturated count is never used; its leg keeps its last good force and the
    reading is counted."""
    f = GlitchFilter(threshold=threshold, persist=2)
    no = np.zeros(6, dtype=bool)
    counts = np.full(6, 34)  # 5 N
    f.filter(*_counts_and_forces(counts), no)
    glitch = counts.copy()
    glitch[0] += 25
    f.filter(*_counts_and_forces(glitch), no)
    top = counts.copy()
    top[0] = 2047  # the ADC's limit: 299 N
    saturated = no.copy()
    saturated[0] = True
    out, held = f.filter(*_counts_and_forces(top), saturated)
    assert held.tolist() == [True] + [False] * 5
    expected = (34 + 25) * 0.146 if threshold is None else 34 * 0.146
    assert out[0] == pytest.approx(expected)  # the last good force, not 299 N
    assert not f.unknown_any
    out, held = f.filter(*_counts_and_forces(counts), no)
    assert not held.any() and out[0] == pytest.approx(34 * 0.146)
    assert f.saturated_count.tolist() == [1, 0, 0, 0, 0, 0]
    assert f.rejected_count.sum() == (0 if threshold is None else 1)


def test_a_saturation_that_lasts_or_comes_first_is_an_unknown_force():
    f = GlitchFilter(threshold=20, persist=2)
    no = np.zeros(6, dtype=bool)
    top = np.full(6, 34)
    top[3] = -2048
    saturated = no.copy()
    saturated[3] = True
    out, held = f.filter(*_counts_and_forces(top), saturated)  # no good value yet
    assert f.unknown.tolist() == saturated.tolist() and held[3] and math.isnan(out[3])
    f.reset()
    counts = np.full(6, 34)
    f.filter(*_counts_and_forces(counts), no)
    f.filter(*_counts_and_forces(top), saturated)
    assert not f.unknown_any  # one saturated reading: a bad reading, held
    out, held = f.filter(*_counts_and_forces(top), saturated)
    assert f.unknown[3] and out[3] == pytest.approx(34 * 0.146)  # twice: a load
    f.filter(*_counts_and_forces(counts), no)
    assert not f.unknown_any and not f.held.any()


def test_a_glitched_reading_seen_twice_is_one_reading():
    f = GlitchFilter(threshold=20, persist=2)
    no = np.zeros(6, dtype=bool)
    counts = np.full(6, 34)
    f.filter(*_counts_and_forces(counts), no, 0.0)
    glitch = counts.copy()
    glitch[2] -= 28
    for _ in range(3):  # the link had nothing newer
        out, held = f.filter(*_counts_and_forces(glitch), no, 0.016)
        assert held[2] and out[2] == pytest.approx(34 * 0.146)
    assert f.rejected_count[2] == 1
    out, held = f.filter(*_counts_and_forces(glitch), no, 0.032)  # a second reading
    assert not held.any() and out[2] == pytest.approx(6 * 0.146)


@pytest.mark.parametrize("rejection", [False, True])
def test_the_controller_holds_a_saturated_force_and_stops_on_a_lasting_one(rejection):
    emu, _contact, controller = face_scenario("ideal", glitch_rejection=rejection)
    run(emu, controller, 3.0)
    assert controller.mode == Mode.CONTACT
    good = emu.read()
    before = controller.update(good).diagnostics.wrench.copy()
    forces, counts = good.leg_forces.copy(), good.leg_force_counts.copy()
    forces[1], counts[1] = -299.0, -2048  # one reading at the ADC's limit
    flag = np.zeros(6, dtype=bool)
    flag[1] = True
    T = emu.link_period
    bad = dataclasses.replace(good, t=good.t + T, leg_forces=forces,
                              leg_force_counts=counts, force_saturated=flag)
    command = controller.update(bad)
    d = command.diagnostics
    np.testing.assert_allclose(d.wrench, before, atol=1e-9)  # the same lengths and forces
    assert command.ok and d.saturated[1] and d.glitches[1]
    command = controller.update(dataclasses.replace(bad, t=good.t + 2 * T))
    assert command.status == Status.FORCE_SATURATED and not command.rho_dot.any()
    assert "leg 2" in command.diagnostics.qp_status
    assert controller.glitch_filter.saturated_count[1] == 2
    assert controller.update(dataclasses.replace(good, t=good.t + 3 * T)).ok


def test_pose_estimator_tracks_a_random_walk_exactly_and_recovers_from_jumps():
    rng = np.random.default_rng(6)
    estimator = PoseEstimator(G, tol=1e-10)
    T = G.nominal_pose
    for _ in range(200):
        T = pin.SE3(pin.exp3(rng.normal(size=3) * 2e-4) @ T.rotation,
                    T.translation + rng.normal(size=3) * 5e-5)
        pose = estimator.update(G.leg_lengths(T))
        assert pose is not None
        assert np.abs(G.leg_lengths(pose) - G.leg_lengths(T)).max() <= 1e-10
        np.testing.assert_allclose(estimator.jinv, jinv_at(G, pose.homogeneous)[0], atol=1e-12)
        np.testing.assert_allclose(estimator.jacobian @ estimator.jinv, np.eye(6), atol=1e-9)
    same = estimator.update(G.leg_lengths(T))  # repeated (quantised) lengths: the same pose
    assert same is estimator.update(G.leg_lengths(T).copy())
    far = pin.SE3(pin.exp3(np.array([0.2, -0.1, 0.3])), G.nominal_pose.translation + 0.05)
    pose = estimator.update(G.leg_lengths(far))
    assert pose is not None and np.allclose(pose.translation, far.translation, atol=1e-9)
    assert estimator.update(np.full(6, np.nan)) is None
    assert estimator.update(np.full(6, G.stroke[1] + 0.01)) is None
    assert estimator.failures == 2
    assert estimator.pose == pose  # a failure keeps the last estimate


# -- the hybrid controller -----------------------------------------------------------


SETTLE = 12.0  # [s]: the force ramps at V_d, overshoots by ~7 % and settles by ~9 s


def settled(values: np.ndarray) -> np.ndarray:
    """The samples after SETTLE of a 24 s run (the second half)."""
    return values[len(values) // 2:]


def windowed_speed(times: np.ndarray, positions: np.ndarray, window: float) -> np.ndarray:
    """Mean speed over consecutive windows [m/s]."""
    edges = np.arange(times[0], times[-1], window)
    idx = np.searchsorted(times, edges)
    return np.diff(positions[idx]) / np.diff(times[idx])


REGULATION = 0.02
"""Once settled, ‖F_c‖ − F_d stays within this fraction of F_d (ideal preset):
what is left are the stick-slip transitions, whose inertia forces reach
0.2 N (4 %) for a cycle and which the loop, c_p·K ≈ 3 /s, averages over some
30 cycles (measured ±1 %)."""


def regulation(preset: str, seconds: float = 2 * SETTLE, **params) -> types.SimpleNamespace:
    """A face_scenario run; per cycle the time, the true normal force, x of C,
    the status and mode, ‖V_n‖, F_c, the sensing error and whether the
    contact slides."""
    emu, contact, controller = face_scenario(preset, **params)
    log = []
    run(emu, controller, seconds, lambda e, c: log.append(
        (e.time, contact.info.normal_force, e.truth().pose.translation[0], str(c.status),
         str(c.diagnostics.mode), float(np.linalg.norm(c.diagnostics.v_normal)),
         c.diagnostics.force.copy(), sensing_error(c, contact), contact.info.sliding)))
    columns = (np.array(c) for c in zip(*log, strict=True))
    names = ("t", "f", "x", "status", "mode", "vn", "forces", "r", "sliding")
    return types.SimpleNamespace(emu=emu, contact=contact, controller=controller,
                                 **dict(zip(names, columns, strict=True)))


def test_force_regulation_against_a_stiff_face_in_the_ideal_preset():
    run_ = regulation("ideal", k_n=2e5)
    controller = run_.controller
    assert set(run_.status) == {"ok"}
    assert run_.mode[-1] == "contact"
    fd = controller.params.force_setpoint
    force, forces, r = settled(run_.f), settled(run_.forces), settled(run_.r)
    estimate = np.linalg.norm(forces, axis=1)
    # The controller's estimate is regulated to F_d, and it reads the true
    # normal force N within the friction correction's band: so N lies in
    # [F_d, √(1 + μ²)·F_d] (sliding at the low end, stuck at most 4.4 % above),
    # widened by the settled regulation's spread.
    assert np.all(np.abs(estimate - fd) <= REGULATION * fd), (estimate.min(), estimate.max())
    lo, hi = estimate_bands(forces, force, r)
    assert np.all((lo <= estimate[1:]) & (estimate[1:] <= hi))
    low, high = (1 - REGULATION) * fd, (math.sqrt(1 + MU**2) + REGULATION) * fd
    assert np.all((low <= force) & (force <= high)), (force.min(), force.max())
    # The tangential speed, V_t = √(V_d² − V_n²), as the loaded platform
    # follows it (loaded_velocity: 2.2 % faster along x), over 1 s windows:
    # within 0.5 % while sliding; a contact stuck a fraction s of a window
    # holds C back, or lets it catch up, by up to s.
    vd = controller.params.speed
    vt = math.sqrt(vd**2 - float(np.mean(settled(run_.vn))) ** 2)
    expected = abs(float(loaded_velocity(run_.emu, (vt, 0.0, 0.0))[0]))
    t, x, sliding = settled(run_.t), settled(run_.x), settled(run_.sliding)
    edges = np.searchsorted(t, np.arange(t[0], t[-1], 1.0))
    speed = np.abs(np.diff(x[edges]) / np.diff(t[edges]))
    stuck = np.array([1.0 - sliding[a:b].mean() for a, b in itertools.pairwise(edges)])
    assert np.all(np.abs(speed / expected - 1.0) <= 0.005 + stuck), (speed / expected, stuck)
    print(f"ideal: N in [{force.min():.3f}, {force.max():.3f}] N (band [{low:.3f}, "
          f"{high:.3f}]), V_t {speed.mean() * 1e3:.4f} mm/s (set {vt * 1e3:.4f}, loaded "
          f"{expected * 1e3:.4f}), 1 s windows {np.round(speed / expected - 1, 4)} with "
          f"stuck fractions {np.round(stuck, 2)}")


@pytest.mark.slow
def test_force_regulation_degrades_with_the_link_but_stays_stable():
    """The ideal, shared-memory and serial links (no glitch rejection).

    Bounds on the true normal force N, from each preset's parameters: the
    friction band (a stuck contact holds N up to √(1 + μ²) − 1 = 4.4 % above
    the regulated estimate), the sensors' error along the normal (half a
    count and the non-linearity on each leg, plus 4σ of noise, ×(1 + μ)), and
    for the worst cycle the motion the loop orders before it hears of it,
    K·V_d·L (K the contact's stiffness in series with the platform's, L the
    link's round trip with the queued orders). The loop is stable while
    c_p·K·L < π/2 (1.42 for the serial link: it rings)."""
    figures = {}
    for preset in ("ideal", "shared_memory", "serial_link"):
        run_ = regulation(preset)
        emu, controller = run_.emu, run_.controller
        p, fd = controller.params, controller.params.force_setpoint
        force = settled(run_.f)
        speed = windowed_speed(settled(run_.t), settled(run_.x), 2.0)
        figures[preset] = (float(np.sqrt(np.mean((force - fd) ** 2))),
                           float(np.abs(force - fd).max()),
                           float(np.abs(np.abs(speed) - p.speed).max() / p.speed))
        assert set(run_.status) == {"ok"} and run_.mode[-1] == "contact", preset
        normal = (0.0, 1.0, 0.0)
        bias = quantisation_bias(emu, normal)
        noise = 4 * emu.params.force_noise * emu.geometry.legs.force_count * float(np.abs(
            gp.inverse_jacobian(G, emu.truth().pose)[:, 1]).sum())
        stiffness = contact_stiffness(run_.contact, normal)
        latency = p.limits.latency + emu.link_period
        assert stiffness * p.force_gain * latency < math.pi / 2, preset  # stable
        friction = math.sqrt(1 + MU**2) - 1
        stuck = 1.0 - float(np.mean(settled(run_.sliding)))
        # On average: the estimate's mean is F_d (the force is integrated
        # into position: no steady error), the stuck share of the cycles adds
        # its friction excess, the sensors their bias; 1 % for the loop's
        # transients over the window.
        mean_low = fd - (1 + MU) * bias - 0.01 * fd
        mean_high = fd * (1 + stuck * friction) + (1 + MU) * bias + 0.01 * fd
        assert mean_low <= force.mean() <= mean_high, (preset, force.mean(), mean_low,
                                                       mean_high)
        worst = friction * fd + (1 + MU) * (bias + noise) + stiffness * p.speed * latency
        assert np.abs(force - fd).max() <= worst, (preset, np.abs(force - fd).max(), worst)
        print(f"{preset:14s} force RMS error {figures[preset][0]:.3f} N, worst "
              f"{figures[preset][1]:.3f} N (bound {worst:.3f}), mean {force.mean():.3f} N in "
              f"[{mean_low:.3f}, {mean_high:.3f}], worst 2 s tangential speed error "
              f"{100 * figures[preset][2]:.1f} %")
    assert figures["ideal"][0] < figures["shared_memory"][0] < figures["serial_link"][0]


INSERTION_AXIS = tuple((np.array([1.0, -0.4, 1.0]) / math.sqrt(2.16)).tolist())
"""The spatial scenario's insertion axis, world axes: 16° into the face
(normal y), which the controller must project away, and half up, a motion
that a planar task, holding its height, cannot make."""


def spatial_scenario(preset: str, seed: int = 0):
    """The hybrid controller in spatial mode against face_scenario's block
    face (normal y, μ = μ̂ = 0.3, 2e4 N/m tool holder), 0.2 mm from the tool:
    a search along −y, then F_d = 5 N along the measured normal while sliding
    along the insertion axis projected on the face at V_d = 1 mm/s."""
    emu = Emulator.from_preset(preset, seed=seed)
    # Loading the table converts the readings from then on, the one sampled
    # when the emulator was built included (before, it read 5.5 N off
    # vertically in shared_memory, which a spatial task takes for a contact).
    emu.set_force_calibration(emu.true_force_calibration)
    block = Outline(np.array([(-30.0, -20.0), (30.0, -20.0), (30.0, 20.0), (-30.0, 20.0)]) * 1e-3,
                    0.0, 0.03, MU, MU)
    contact = PlanarObjectContact(block, [0.0, -0.0222, Z0 + 0.015], k_n=2e4)
    emu.add_contact(contact)
    speed = 1e-3  # [m/s]
    controller = HybridForceController.from_params(
        task="spatial", insertion_axis=INSERTION_AXIS, speed=speed,
        search_velocity=(0.0, -speed, 0.0), search_distance=0.01, friction_estimate=MU,
        glitch_rejection=True,
        limits={"period": emu.link_period,
                "latency": emu.order_latency})
    return emu, contact, controller


@pytest.mark.parametrize("preset", ["ideal", "shared_memory"])
def test_spatial_mode_presses_along_the_measured_normal_and_slides_along_the_axis(preset):
    """§2.2 in 3-D (the assembly's mode, task = "spatial"): after the search,
    the controller presses F_d along the normal it measures and moves along
    the insertion axis projected on the face at V_t = √(V_d² − V_n²), within
    2 cm/s and the force limits at every physics step.

    The bounds, in the settled second half of an 8 s run (contact by 0.6 s,
    the force ramps at V_d and settles by 3.5 s), the contact sliding:

    * F_c against the true normal force N·n: while sliding the friction is
      μN along the slip, so the correction (μ̂ = μ) leaves the sensing error
      r (×(1 + μ) at most) and μN·φ, φ the angle between the slip and the
      tangent the correction used;
    * N against F_d: the sensors' bias and 4σ noise along the normal
      (×(1 + μ)), the vertical error in quadrature, δ_z²/(2F_d) (3-D: no
      projection), and K·V_d·L for the loop's round trip L; on average only
      the bias, and 1 % for the loop's transients;
    * the velocity of C: the loaded platform's (loaded_velocity: 2.2 % faster
      along x) within 0.5 %, plus the faulty preset's integer velocity orders,
      half a DAC unit on each leg through J.
    """
    emu, contact, controller = spatial_scenario(preset)
    p, fd = controller.params, controller.params.force_setpoint
    worst = {"speed": 0.0, "force": 0.0}

    def watch(state):
        worst["speed"] = max(worst["speed"], float(np.abs(state.jack_speeds).max()))
        worst["force"] = max(worst["force"], float(np.abs(state.leg_forces).max()))

    emu.subscribe(watch, every=emu.params.physics_dt)
    log, commands = [], []
    for _ in range(round(8.0 / emu.link_period)):
        used = controller.tangent  # the tangent this cycle's friction correction uses
        command = controller.update(emu.read())
        commands.append(command)
        emu.command_velocity(command.rho_dot)
        emu.advance(emu.link_period)
        info, d = contact.info, command.diagnostics
        friction = info.normal_force * info.normal - info.force  # robot on environment
        log.append((emu.time, str(d.mode), d.force.copy(), -info.normal, info.normal_force,
                    friction, info.sliding, sensing_error(command, contact, planar=False),
                    float(np.linalg.norm(d.v_normal)),
                    np.full(3, np.nan) if used is None else used,
                    emu.truth().pose.translation.copy()))
    # Every cycle: a valid order within the jacks' 2 cm/s, and at every
    # physics step the jacks within 2 cm/s and the legs within the sensors'
    # 300 N (below the jacks' 1500 N).
    assert all(c.ok for c in commands)
    assert max(float(np.abs(c.rho_dot).max()) for c in commands) <= 0.02
    assert worst["speed"] <= 0.02 and worst["force"] <= 300.0
    t, mode, forces, normals, N, friction, sliding, r, vn, used, position = (
        np.array(c) for c in zip(*log, strict=True))
    assert t[mode == "contact"][0] < 1.0
    w = t >= 4.0
    assert set(mode[w]) == {"contact"} and sliding[w].all()
    forces, normals, N, friction, r, used = (a[w] for a in (forces, normals, N, friction, r,
                                                            used))
    # Along the measured normal: F_c is the true normal force.
    phi = np.arccos(np.clip(np.einsum("ij,ij->i", friction, used)
                            / np.linalg.norm(friction, axis=1), -1.0, 1.0))
    error = np.linalg.norm(forces - N[:, None] * normals, axis=1)
    assert np.all(error <= (1 + MU) * r + MU * N * phi), np.max(
        error - (1 + MU) * r - MU * N * phi)
    angle = np.degrees(np.arccos(np.einsum("ij,ij->i", forces, normals)
                                 / np.linalg.norm(forces, axis=1)))
    # ... regulated to F_d.
    n = normals.mean(axis=0)
    n /= np.linalg.norm(n)
    count = emu.geometry.legs.force_count
    n_legs = gp.inverse_jacobian(G, emu.truth().pose)[:, :3]
    noise = 4 * emu.params.force_noise * count
    bias = quantisation_bias(emu, n)
    spread = float(np.abs(n_legs @ n).sum()) * noise
    vertical = quantisation_bias(emu, (0.0, 0.0, 1.0)) + float(np.abs(n_legs[:, 2]).sum()) * noise
    stiffness = contact_stiffness(contact, n)
    latency = p.limits.latency + emu.link_period
    per_cycle = (1 + MU) * (bias + spread) + vertical**2 / (2 * fd) \
        + stiffness * p.speed * latency
    assert np.abs(N - fd).max() <= per_cycle, (np.abs(N - fd).max(), per_cycle)
    assert abs(N.mean() - fd) <= (1 + MU) * bias + 0.01 * fd, N.mean()
    # Along the insertion axis on the face, at V_t.
    v_t = math.sqrt(p.speed**2 - float(np.mean(vn[w])) ** 2)
    axis = np.asarray(INSERTION_AXIS) - (np.asarray(INSERTION_AXIS) @ n) * n
    axis /= np.linalg.norm(axis)
    expected = loaded_velocity(emu, v_t * axis)
    velocity = np.polyfit(t[w], position[w], 1)[0]
    J = np.linalg.inv(gp.inverse_jacobian(G, emu.truth().pose))
    unit = emu.geometry.legs.velocity_unit if emu.params.quantize_velocity else 0.0
    dac = 0.5 * unit * float(np.linalg.norm(J[:3], axis=0).sum())
    assert np.linalg.norm(velocity - expected) <= 0.005 * v_t + dac, (velocity, expected)
    along = 0.5 * unit * float(np.abs(axis @ J[:3]).sum())
    assert abs((velocity - expected) @ axis) <= 0.005 * v_t + along, (velocity @ axis, v_t)
    print(f"{preset}: |F_c − N·n| ≤ {error.max():.3f} N (r ≤ {r.max():.3f} N, slip to "
          f"tangent ≤ {np.degrees(phi).max():.2f}°), F_c to the true normal ≤ "
          f"{angle.max():.2f}°; N − F_d in [{(N - fd).min():+.4f}, {(N - fd).max():+.4f}] N "
          f"(bound {per_cycle:.3f}), mean {N.mean() - fd:+.4f}; velocity "
          f"{np.round(velocity * 1e3, 4)} mm/s, loaded V_t {np.round(expected * 1e3, 4)} "
          f"(V_t {v_t * 1e3:.4f}, bound {(0.005 * v_t + dac) * 1e3:.4f} mm/s); "
          f"jacks ≤ {worst['speed'] * 1e3:.2f} mm/s, legs ≤ {worst['force']:.1f} N")


@pytest.mark.slow
def test_glitch_rejection_removes_the_faulty_readings_from_the_force_estimate():
    """§2.4.1: about 5 % of the readings are 20-30 counts off, some
    saturated; two consistent readings are required before a change is
    believed."""
    errors = {}
    for rejection in (False, True):
        emu, contact, controller = face_scenario("shared_memory", glitch_rejection=rejection)
        log: list = []

        def record(e, c, log=log, contact=contact):
            log.append((e.time, float(np.linalg.norm(c.diagnostics.force)),
                        contact.info.normal_force))

        run(emu, controller, 16.0, record)
        t, estimate, true = (np.array(c) for c in zip(*log, strict=True))
        errors[rejection] = float(np.abs(estimate - true)[t > 10.0].max())
    print(f"shared_memory: worst |‖F_c‖ − true normal force| {errors[False]:.3f} N raw, "
          f"{errors[True]:.3f} N with glitch rejection")
    # Without rejection only the glitches get through (20-30 counts on one
    # leg: tenths of a newton); a saturated count (±300 N on a leg, tens of
    # N on the estimate) is held either way.
    assert 0.3 < errors[False] < 2.0
    assert errors[True] < 0.2


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["shared_memory", "serial_link"])
def test_limits_hold_in_closed_loop_with_the_faults_on(preset):
    """Orders as hard as the controllers allow, sampled at every physics
    step: no commanded or executed leg speed above 2 cm/s and no leg force
    above the sensor range. Three runs: pushing a stiff face at 2 cm/s, the
    hybrid law asked for 250 N, and a free-space twist that needs every leg
    beyond 2 cm/s."""
    worst = {"commanded": 0.0, "executed": 0.0, "rate": 0.0, "force": 0.0}
    pushed = {}
    for kind in ("push", "hybrid", "fast"):
        emu, contact, hybrid = face_scenario(preset, k_n=2e5, glitch_rejection=True,
                                             force_setpoint=250.0, force_gain=1e-4, speed=5e-3,
                                             search_velocity=(0.0, -5e-3, 0.0))
        limits = dataclass_dict(hybrid.params.limits)
        if kind == "push":
            controller = VelocityController.from_params(
                velocity=(0.0, -0.02, 0.0, 0.0, 0.0, 0.0), glitch_rejection=True, limits=limits)
        elif kind == "fast":
            emu.remove_contact(contact)
            controller = VelocityController.from_params(
                velocity=(0.0, 0.0, 0.1, 0.3, 0.0, 0.2), glitch_rejection=True, limits=limits)
        else:
            controller = hybrid

        def watch(state):
            worst["executed"] = max(worst["executed"], float(np.abs(state.jack_speeds).max()))
            worst["rate"] = max(worst["rate"], float(np.abs(state.jack_rates).max()))
            worst["force"] = max(worst["force"], float(np.abs(state.leg_forces).max()))

        emu.subscribe(watch, every=emu.params.physics_dt)
        commands = run(emu, controller, 3.0 if kind == "fast" else 6.0)
        peak = max(float(np.abs(c.rho_dot).max()) for c in commands)
        worst["commanded"] = max(worst["commanded"], peak)
        pushed[kind] = contact.info.normal_force if kind != "fast" else peak
    print(f"{preset}: {worst}, contact forces / peak order {pushed}")
    assert pushed["push"] > 50.0 and pushed["hybrid"] > 50.0  # they did push hard
    assert pushed["fast"] >= 0.019  # and did drive the jacks at their limit
    assert worst["commanded"] <= 0.02 and worst["executed"] <= 0.02 and worst["rate"] <= 0.02
    assert worst["force"] <= 300.0


def dataclass_dict(obj) -> dict:
    import dataclasses

    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}


def test_diagnostics_map_the_terms_of_figure_2_1():
    emu, contact, controller = face_scenario("ideal")
    log = []
    commands = run(emu, controller, 4.0, lambda e, c: log.append(
        (str(c.diagnostics.mode), c.diagnostics.force.copy(), contact.info.normal_force,
         sensing_error(c, contact))))
    command = commands[-1]
    d = command.diagnostics
    assert command.status == "ok" and command.rho_dot.shape == (6,)
    assert d.mode == Mode.CONTACT and d.qp_status == "solved"
    assert 0.0 < d.solve_time <= d.cycle_time
    # V_n along F_c, V_t orthogonal to it, ‖V_n + V_t‖ = V_d.
    n = d.force / np.linalg.norm(d.force)
    assert abs(d.v_tangent @ n) < 1e-12
    assert np.linalg.norm(np.cross(d.v_normal, n)) < 1e-12
    assert np.linalg.norm(d.v_normal + d.v_tangent) == pytest.approx(controller.params.speed)
    # The force estimate is the contact's (robot on environment = −(load on
    # platform)): ‖F_c‖ within the friction correction's band of the true
    # normal force (estimate_bands) at every contact cycle but the first, and
    # equal to it while sliding, as at the end of the run. The sensors are
    # exact here: r is the inertia force, a static reading's only error
    # (measured ≤ 0.017 N over the contact phase, 0.5 % of the force).
    mode, forces, normal, r = (np.array(c) for c in zip(*log, strict=True))
    phase = np.flatnonzero(mode == "contact")
    assert len(phase) > 100 and np.all(np.diff(phase) == 1)
    assert r[phase].max() <= 0.1  # [N]: quasi-static, so that the band is not vacuous
    estimate = np.linalg.norm(forces, axis=1)[phase[1:]]
    lo, hi = estimate_bands(forces[phase], normal[phase], r[phase])
    print(f"‖F_c‖ − true normal force over the contact phase: "
          f"{(estimate - normal[phase[1:]]).min():+.4f} to "
          f"{(estimate - normal[phase[1:]]).max():+.4f} N, r ≤ {r[phase].max():.4f} N; "
          f"closest to the band: {(estimate - lo).min():.4f}, {(hi - estimate).min():.4f} N")
    assert np.all((lo <= estimate) & (estimate <= hi))
    assert contact.info.sliding
    assert abs(np.linalg.norm(d.force) - contact.info.normal_force) <= (1 + MU) * r[-1]
    # Exact lengths: the pose estimate is the reading's, one link period before
    # the truth after the last advance, so they differ by C's motion over one
    # period, at most V_d·T = 4 µm (measured 1 µm).
    assert d.pose is not None
    drift = np.linalg.norm(d.pose.translation - emu.truth().pose.translation)
    assert drift <= controller.params.speed * emu.link_period, drift


def test_search_is_guarded_by_its_distance():
    emu = Emulator.from_preset("ideal")
    controller = HybridForceController.from_params(
        search_velocity=(2e-3, 0.0, 0.0), search_distance=2e-3,
        limits={"period": emu.link_period})
    commands = run(emu, controller, 2.0)
    statuses = [c.status for c in commands]
    assert Status.SEARCH_EXHAUSTED in statuses
    first = statuses.index(Status.SEARCH_EXHAUSTED)
    assert all(s == "ok" for s in statuses[:first])
    # 2 mm at 2 mm/s, which the loaded platform runs 2.2 % faster
    # (loaded_velocity); the step to 2 mm/s sets the platform ringing on its
    # dampers, ±V/ω, at most ±0.12 mm (±61 ms) for its slowest sway, 2.6 Hz
    # (measured ±0.08 mm at 4 Hz along x), and the distance is checked once a
    # link period.
    speed = abs(float(loaded_velocity(emu, (2e-3, 0.0, 0.0))[0]))
    tolerance = 1.0 / (2 * math.pi * 2.6) + emu.link_period  # [s]: (V/ω)/V + T
    assert first * emu.link_period == pytest.approx(2e-3 / speed, abs=tolerance)
    assert np.all(commands[-1].rho_dot == 0.0)


def test_lost_contact_calls_the_hook_and_a_missing_hook_stops():
    emu, contact, controller = face_scenario("ideal")
    run(emu, controller, 3.0)
    assert controller.mode == Mode.CONTACT
    calls = []

    def hook(state):
        calls.append(state)
        return None

    controller.on_lost_contact = hook
    emu.remove_contact(contact)
    # Released, the platform rings on its dampers (a 2.6 Hz sway), which the
    # leg sensors see as ±2 N: the mode may go back and forth, but each loss
    # asks the hook and, with no velocity from it, stops.
    commands = run(emu, controller, 0.5)
    lost = [c for c in commands if c.status == Status.LOST_CONTACT]
    assert calls and lost and all(not c.rho_dot.any() for c in lost)
    assert lost[0].diagnostics.mode == Mode.LOST
    assert np.linalg.norm(calls[0].normal) == pytest.approx(1.0)
    assert calls[0].since <= calls[0].t and calls[0].mode == Mode.LOST
    controller.mode = Mode.LOST
    controller.on_lost_contact = lambda state: ("not", "a", "velocity")
    command = controller.update(emu.read())
    assert command.status == Status.QP_FAILED and not command.rho_dot.any()
    controller.mode = Mode.LOST
    controller.on_lost_contact = lambda state: np.array([0.0, -4e-4, 0.0])
    assert controller.update(emu.read()).ok


def test_the_contact_direction_hook_replaces_the_measured_normal():
    emu, _contact, controller = face_scenario("ideal")
    run(emu, controller, 3.0)
    tilted = np.array([math.sin(0.2), -math.cos(0.2), 0.3])  # out of plane: projected
    seen = []

    def hook(state):
        seen.append(state)
        return tilted

    controller.contact_direction = hook
    command = controller.update(emu.read())
    assert command.ok and seen[0].mode == Mode.CONTACT
    d = command.diagnostics
    expected = np.array([math.sin(0.2), -math.cos(0.2), 0.0])
    assert np.linalg.norm(np.cross(d.v_normal, expected)) < 1e-12
    assert abs(d.v_tangent @ expected) < 1e-12
    controller.contact_direction = lambda state: np.array([np.nan, 0.0, 0.0])
    d = controller.update(emu.read()).diagnostics  # a bad answer: the measured normal
    n = d.force / np.linalg.norm(d.force)
    assert np.linalg.norm(np.cross(d.v_normal, n)) < 1e-9


def test_a_single_glitched_reading_neither_makes_nor_breaks_contact():
    emu, _contact, controller = face_scenario("ideal")
    run(emu, controller, 3.0)
    good = emu.read()
    assert controller.mode == Mode.CONTACT
    T = emu.link_period
    silent = Reading(good.t, good.leg_lengths, _holding_forces(controller, good),
                     good.leg_length_counts, good.leg_force_counts, good.force_saturated)

    def at(reading: Reading, k: int) -> Reading:  # the k-th next sample
        return dataclasses.replace(reading, t=good.t + k * T)

    assert controller.update(at(silent, 1)).ok and controller.mode == Mode.CONTACT
    assert controller.update(at(good, 2)).ok and controller.mode == Mode.CONTACT
    # A silent reading seen twice (the link had nothing newer) is one reading.
    controller.update(at(silent, 3))
    controller.update(at(silent, 3))
    assert controller.mode == Mode.CONTACT
    controller.update(at(silent, 4))
    assert controller.mode == Mode.LOST  # confirmed over two fresh readings


def _holding_forces(controller, reading) -> np.ndarray:
    """Leg forces that hold the moving mass and nothing else at the reading's pose."""
    pose = controller.pose_estimator.update(reading.leg_lengths)
    weight = weight_wrench(pose, controller.mass, controller.com)
    return np.linalg.solve(controller.pose_estimator.jinv.T, weight)


def test_default_recovery_returns_to_the_face_after_losing_it():
    emu, contact, controller = face_scenario("ideal")
    run(emu, controller, 3.0)
    emu.remove_contact(contact)
    modes = [c.diagnostics.mode for c in run(emu, controller, 0.3)]
    assert Mode.LOST in modes
    emu.add_contact(contact)
    # Back on the face, 8.8 N at once (the recovery pressed on through the
    # gap), sticking, then ramping back: 6 s to settle (after 4 s ‖F_c‖ still
    # overshoots by 2 % and the stuck contact holds N 4 % above it).
    commands = run(emu, controller, 6.0)
    assert all(c.ok for c in commands)
    assert controller.mode == Mode.CONTACT
    fd = controller.params.force_setpoint
    estimate = float(np.linalg.norm(commands[-1].diagnostics.force))
    r = sensing_error(commands[-1], contact)
    assert abs(estimate - fd) <= REGULATION * fd  # settled, as in the regulation runs
    # The true normal force is one that this estimate can come from.
    lo = estimate - (1 + MU) * r
    hi = math.sqrt(1 + MU**2) * (estimate + (1 + MU) * r)
    assert lo <= contact.info.normal_force <= hi, (lo, contact.info.normal_force, hi)


# -- failures: safe stops --------------------------------------------------------------


def test_contradictory_limits_give_a_safe_stop_and_the_loop_goes_on():
    """Leg 1 tensed beyond the force limit may only extend, but the orders in
    flight already carry it past its stroke's top: the bounds contradict.
    (A synthetic reading: the emulator's jacks stop before such a state.)"""
    emu = Emulator.from_preset("ideal")
    controller = VelocityController.from_params(
        velocity=(0.0, 0.0, 0.01, 0.0, 0.0, 0.0),
        limits={"period": emu.link_period, "latency": 3 * emu.link_period})
    for _ in range(3):  # orders in flight: every leg extending
        assert controller.update(emu.read()).ok
    good = emu.read()
    rho = np.full(6, G.stroke[1] - 1e-5)  # the platform at the top of its strokes
    forces = good.leg_forces.copy()
    forces[0] = 299.0
    bad = Reading(good.t, rho, forces, good.leg_length_counts, good.leg_force_counts,
                  good.force_saturated)
    command = controller.update(bad)
    assert command.status == Status.QP_INFEASIBLE and not command.rho_dot.any()
    assert "leg1" in command.diagnostics.qp_status
    commands = run(emu, controller, 0.5)  # the loop goes on, and recovers
    assert all(c.ok for c in commands[3:]) and commands[-1].rho_dot.any()


def test_a_platform_outside_the_workspace_may_only_move_back_in():
    emu = Emulator.from_preset("ideal")
    x0 = float(G.nominal_pose.translation[0])
    limits = {"period": emu.link_period,
              "workspace": (x0 + 0.01, x0 + 0.06, -0.08, 0.08, Z0 - 0.04, Z0 + 0.04)}
    outward = VelocityController.from_params(velocity=(-1e-3, 2e-3, 0, 0, 0, 0), limits=limits)
    command = outward.update(emu.read())
    twist = outward.pose_estimator.jacobian @ command.rho_dot
    assert command.ok and abs(twist[0]) < 1e-9 and twist[1] == pytest.approx(2e-3)
    inward = VelocityController.from_params(velocity=(5e-3, 0, 0, 0, 0, 0), limits=limits)
    commands = run(emu, inward, 3.0)
    assert all(c.ok for c in commands)
    assert emu.truth().pose.translation[0] > x0 + 0.01


def test_a_solver_that_fails_gives_a_safe_stop():
    class Broken(QPSolver):
        name = "broken"

        def solve(self, problem):
            return QPResult(np.full(6, 1.0), np.zeros(10), False, False, "exploded", 1e-6)

    emu = Emulator.from_preset("ideal")
    controller = VelocityController.for_robot(emu, velocity=(1e-3, 0, 0, 0, 0, 0))
    controller.solver = Broken()
    command = controller.update(emu.read())
    assert command.status == Status.QP_FAILED and not command.rho_dot.any()
    assert command.diagnostics.qp_status == "exploded"


def test_an_impossible_reading_gives_an_fk_failure_stop():
    emu = Emulator.from_preset("ideal")
    controller = HybridForceController.for_robot(emu)
    good = emu.read()
    for lengths in (np.full(6, np.nan), np.full(6, G.stroke[1] + 0.01)):
        bad = Reading(good.t, lengths, good.leg_forces, good.leg_length_counts,
                      good.leg_force_counts, good.force_saturated)
        command = controller.update(bad)
        assert command.status == Status.FK_FAILED and not command.rho_dot.any()
        assert command.diagnostics.pose is None
    assert controller.update(good).ok


# -- position and velocity control -----------------------------------------------------


@pytest.mark.parametrize("preset", ["ideal", "shared_memory"])
def test_cartesian_position_control_reaches_its_target(preset):
    emu = Emulator.from_preset(preset)
    target = (0.01, -0.02, Z0 + 0.01, 0.05, 0.03, -0.02)
    controller = CartesianPositionController.from_params(
        target=target, limits={"period": emu.link_period,
                               "latency": emu.order_latency})
    run(emu, controller, 15.0)
    true = emu.truth().pose
    goal = gp.pose_from_coordinates(target)
    error = np.linalg.norm(true.translation - goal.translation)
    angle = np.linalg.norm(pin.log3(goal.rotation @ true.rotation.T))
    print(f"{preset}: Cartesian position error {error * 1e6:.0f} µm, {angle * 1e3:.2f} mrad")
    assert controller.reached
    assert error < 3e-4 and angle < 3e-3  # the potentiometers' 61 µm, amplified laterally


@pytest.mark.parametrize("preset", ["ideal", "shared_memory"])
def test_joint_position_control_reaches_its_target(preset):
    emu = Emulator.from_preset(preset)
    goal = G.leg_lengths(pin.SE3(pin.exp3(np.array([0.02, 0.0, 0.05])),
                                 G.nominal_pose.translation + (0.0, 0.01, 0.02)))
    controller = JointPositionController.from_params(
        target=tuple(goal), limits={"period": emu.link_period,
                                    "latency": emu.order_latency})
    commands = run(emu, controller, 15.0)
    assert controller.reached
    assert np.abs(emu.truth().leg_lengths - goal).max() < 2e-4
    assert max(np.abs(c.rho_dot).max() for c in commands) <= 0.02


def test_position_targets_out_of_stroke_are_refused():
    with pytest.raises(StrokeLimitError):
        JointPositionController.from_params(target=(G.stroke[1] + 0.01,) * 6, limits=LINK)
    controller = CartesianPositionController.from_params(limits=LINK)
    with pytest.raises(StrokeLimitError):
        controller.set_target((0.0, 0.0, Z0 + 0.5, 0.0, 0.0, 0.0))
    with pytest.raises(NonFiniteError):
        controller.set_target((0.0, 0.0, np.nan, 0.0, 0.0, 0.0))
    with pytest.raises(InputShapeError):
        controller.set_target((0.0, 0.0))


def test_velocity_control_passes_feasible_orders_and_limits_others():
    emu = Emulator.from_preset("ideal")
    controller = VelocityController.for_robot(emu, space="joint",
                                              velocity=(1e-3, -2e-3, 0, 0, 5e-3, 0))
    command = controller.update(emu.read())
    np.testing.assert_allclose(command.rho_dot, [1e-3, -2e-3, 0, 0, 5e-3, 0], atol=1e-8)
    controller = VelocityController.for_robot(emu, velocity=(0.0, 0.0, 0.1, 0.0, 0.0, 0.0))
    command = controller.update(emu.read())
    assert np.abs(command.rho_dot).max() == pytest.approx(0.02)
    twist = controller.pose_estimator.jacobian @ command.rho_dot
    assert twist[2] > 0.015 and np.abs(twist[[0, 1, 3, 4, 5]]).max() < 1e-6
    assert set(command.diagnostics.active) >= {"leg1", "leg2", "leg3", "leg4", "leg5", "leg6"}
    with pytest.raises(NonFiniteError):
        controller.set_velocity((np.inf, 0, 0, 0, 0, 0))


# -- parameters and TOML ---------------------------------------------------------------


@pytest.mark.parametrize("cls, params, key", [
    (HybridForceController, {"force_setpoint": -1.0}, "force_setpoint"),
    (HybridForceController, {"force_setpoint": 290.0}, "force_setpoint"),
    (HybridForceController, {"speed": 0.05}, "speed"),
    (HybridForceController, {"speed": float("nan")}, "speed"),
    (HybridForceController, {"task": "cubic"}, "task"),
    (HybridForceController, {"rotation_sense": 2}, "rotation_sense"),
    (HybridForceController, {"plane_normal": (0.0, 0.0, 0.0)}, "plane_normal"),
    (HybridForceController, {"search_velocity": (0.0, 0.0, 0.5)}, "search_velocity"),
    (HybridForceController, {"search_velocity": (0.0, 0.0, 1e-3)}, "search_velocity"),
    (HybridForceController, {"lost_threshold": 2.0, "contact_threshold": 1.0},
     "lost_threshold"),
    (HybridForceController, {"moving_mass": -1.0}, "moving_mass"),
    (HybridForceController, {"solver": "nope"}, "solver"),
    (HybridForceController, {"limits": {"max_leg_speed": 0.03}}, "limits.max_leg_speed"),
    (HybridForceController, {"limits": {"period": 0.0}}, "limits.period"),
    (HybridForceController, {"limits": {"workspace": (1.0, 0.0, 0, 1, 0, 1)}},
     "limits.workspace"),
    (HybridForceController, {"limits": {"latency": -1.0}}, "limits.latency"),
    (HybridForceController, {"limits": {"sensor_range": 400.0}}, "limits.sensor_range"),
    (HybridForceController, {"unknown_gain": 1.0}, "unknown_gain"),
    (HybridForceController, {"force_gain": "fast"}, "force_gain"),
    (JointPositionController, {"target": (0.5,) * 5}, "target"),
    (JointPositionController, {"max_speed": 0.05}, "max_speed"),
    (CartesianPositionController, {"max_linear_speed": 0.05}, "max_linear_speed"),
    (VelocityController, {"space": "polar"}, "space"),
    (VelocityController, {"velocity": (0.0,) * 6 + (1.0,)}, "velocity"),
])
def test_malformed_parameters_raise_typed_errors_naming_the_key(cls, params, key):
    with pytest.raises(ConfigurationError) as info:
        cls.from_params(**{"limits": LINK, **params})
    assert isinstance(info.value, ValueError) and isinstance(info.value, GauchePinError)
    assert key in str(info.value)


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "controller.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_controllers_load_from_toml_with_nested_limits(tmp_path):
    path = write(tmp_path, """
[controller]
type = "hybrid_force"
force_setpoint = 4.5
speed = 3e-4
search_velocity = [0.0, -4e-4, 0.0]

[controller.limits]
period = 0.016
latency = 0.1
""")
    controller = HybridForceController.from_toml(path)
    assert controller.params.force_setpoint == 4.5
    assert controller.params.limits.period == 0.016
    assert controller.params.limits.pending_orders == 7
    assert isinstance(load_controller(path), HybridForceController)
    assert set(CONTROLLERS) >= {"hybrid_force", "joint_position", "cartesian_position",
                                "velocity"}


@pytest.mark.parametrize("text, key", [
    ("[controller]\ntype = 'hybrid_force'\nforce_setpont = 5.0\n", "force_setpont"),
    ("[controller]\ntype = 'hybrid_force'\nspeed = 'fast'\n", "speed"),
    ("[controller]\ntype = 'hybrid_force'\n[controller.limits]\nperiod = -1.0\n",
     "limits.period"),
    ("[controller]\ntype = 'hybrid_force'\n[controller.limits]\nperiode = 1.0\n",
     "limits.periode"),
    ("[controller]\ntype = 'teleport'\n", "type"),
    ("[other]\nx = 1\n", "controller"),
    ("[controller\n", None),
    ("[controller]\ntype = 'velocity'\nvelocity = [0.0, 0.0]\n", "velocity"),
])
def test_malformed_controller_files_name_the_file_and_the_key(tmp_path, text, key):
    path = write(tmp_path, text)
    with pytest.raises(ConfigurationError) as info:
        load_controller(path)
    assert str(path) in str(info.value)
    if key is not None:
        assert key in str(info.value)


def test_a_missing_file_and_the_wrong_controller_type_are_refused(tmp_path):
    with pytest.raises(MissingFileError):
        load_controller(tmp_path / "absent.toml")
    path = write(tmp_path, "[controller]\ntype = 'velocity'\n[controller.limits]\n"
                           "period = 0.016\n")
    with pytest.raises(ConfigurationError, match="velocity"):
        HybridForceController.from_toml(path)
    # Without a period (a robot's link, or the file's), a controller is refused.
    path = write(tmp_path, "[controller]\ntype = 'velocity'\n")
    with pytest.raises(ConfigurationError, match="control period is not set") as info:
        load_controller(path)
    assert info.value.key == "controller.limits.period" and str(path) in str(info.value)


def test_every_shipped_controller_file_loads():
    files = sorted((ROOT / "controllers").glob("*.toml"))
    assert files
    robot = Emulator.from_preset("serial_link")
    for path in files:
        data = load_toml(path)
        if "controller" in data and "task" not in data:
            controller = load_controller(path, robot=robot)  # the link's period and latency
            assert controller.kind == data["controller"]["type"]
            limits = controller.params.limits
            assert limits.period == robot.link_period and limits.latency == robot.order_latency
            assert limits.max_leg_speed == G.legs.max_speed  # the legs', not the file's


def test_a_missing_reading_is_a_typed_error():
    controller = HybridForceController.from_params(limits=LINK)
    for bad in (None, {"t": 0.0}, np.zeros(6)):
        with pytest.raises(gp.InputTypeError, match="must be a Reading") as info:
            controller.update(bad)  # type: ignore[arg-type]
        assert isinstance(info.value, TypeError)
