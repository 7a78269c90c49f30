"""The force calibration's model and solve (§2.4.2), against exact statics:
counts made from the leg forces that balance known weights
(:func:`gauche_pin.statics.leg_forces_from_wrench`), then inverted."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import gauche_pin as gp
from gauche_pin import calibration as cal
from gauche_pin.errors import ConfigurationError, InputShapeError, NonFiniteError
from gauche_pin.simulation.dynamics import GRAVITY
from gauche_pin.statics import leg_forces_from_wrench, wrench_from_leg_forces

G = gp.main_gauche()
RNG = np.random.default_rng(12)
A = G.legs.force_count * (1.0 + RNG.uniform(-0.03, 0.03, 6))
B = RNG.uniform(-4.0, 4.0, 6)
M, COM = 3.42, np.array([0.002, -0.0015, -0.012])
m, P = 1.0, np.array([0.03, -0.02, 0.02])


def _circle(load: float, radius: float = 0.02, n: int = 5, tilt: float = 0.0):
    out = []
    for k in range(n):
        t = 2.0 * math.pi * k / n
        R = pin.rpy.rpyToMatrix(tilt * math.cos(t), tilt * math.sin(t), 0.0)
        T = pin.SE3(R, G.nominal_pose.translation + [radius * math.cos(t),
                                                      radius * math.sin(t), 0.0])
        w = cal.equipment_wrench(T, M, COM)
        if load:
            w = w + cal.equipment_wrench(T, load, P)
        f = leg_forces_from_wrench(G, T, w)
        out.append(cal.Observation(T, (f - B) / A, load))
    return out


def test_the_model_is_the_statics_of_the_weights():
    assert cal.STANDARD_GRAVITY == -GRAVITY[2]
    T = _circle(m)[1].pose
    w = cal.equipment_wrench(T, m, P)
    assert w[:3] == pytest.approx([0.0, 0.0, -m * 9.81])
    assert w[3:] == pytest.approx(np.cross(T.rotation @ P, [0.0, 0.0, -m * 9.81]))
    # a level platform carries a centred weight with compressed legs
    f = leg_forces_from_wrench(G, G.nominal_pose, cal.equipment_wrench(G.nominal_pose, m,
                                                                        [0, 0, 0.01]))
    assert np.all(f < 0.0)
    assert f.sum() < -m * 9.81  # the legs lean: their axial loads exceed the weight
    # the tare removes exactly the equipment's share
    both = cal.equipment_wrench(T, M, COM) + cal.equipment_wrench(T, m, P)
    f = leg_forces_from_wrench(G, T, both)
    alone = cal.tare(G, T, f, M, COM)
    assert wrench_from_leg_forces(G, T, alone) == pytest.approx(w, abs=1e-9)


def test_two_loads_identify_all_17_unknowns_exactly():
    est = cal.solve(G, _circle(0.0) + _circle(m), g_z=COM[2], p_z=P[2])
    assert est.converged and est.identifiable and est.rank == 17 and est.equations == 60
    assert est.calibration.gains == pytest.approx(A, rel=1e-9)
    assert est.calibration.offsets == pytest.approx(B, abs=1e-9)
    assert est.moving_mass == pytest.approx(M, rel=1e-9)
    assert est.com == pytest.approx(COM, abs=1e-9) and est.payload_com == pytest.approx(P, abs=1e-9)
    assert est.residual < 1e-18 and est.report_residual <= est.residual
    assert all(math.isfinite(v) for v in est.standard_errors.values())


def test_the_reports_procedure_leaves_the_scale_and_which_mass_is_where_unobservable():
    """One mass on five level poses: rank 14 of 17. The combinations the
    two symmetries leave alone are recovered exactly; the others are not."""
    est = cal.solve(G, _circle(m), g_z=COM[2], p_z=P[2])
    assert est.rank == 14 and len(est.unobservable) == 3 and est.equations == 30
    assert est.residual < 1e-18  # it fits perfectly: a small residual proves nothing
    a, b = est.calibration.gains, est.calibration.offsets
    scale = a[0] / A[0]
    # invariant under the scale: ratios to a_1
    assert a / a[0] == pytest.approx(A / A[0], rel=1e-8)
    assert b / a[0] == pytest.approx(B / A[0], rel=1e-7)
    assert (m + est.moving_mass) / scale == pytest.approx(m + M, rel=1e-8)
    first = (m * est.payload_com + est.moving_mass * est.com)[:2] / scale
    assert first == pytest.approx((m * P + M * COM)[:2], rel=1e-7)
    # the gauge: gains nominal on average, G at C; P takes G's share
    assert est.com[:2] == pytest.approx([0.0, 0.0], abs=1e-7)  # within 0.1 µm of C
    assert abs(scale - 1.0) < 0.03 and abs(est.payload_com[0] - P[0]) > 1e-3
    for name in ("a1", "b6", "M", "Gx", "Px"):
        assert est.standard_errors[name] == math.inf
    names = {n for u in est.unobservable for n in u}
    assert {"M", "Gx", "Gy", "Px", "Py", "a1"} <= names


def test_tilted_poses_fix_the_scale_but_not_which_mass_is_where():
    est = cal.solve(G, _circle(m, tilt=0.1), g_z=COM[2], p_z=P[2])
    assert est.rank == 15 and len(est.unobservable) == 2
    assert est.calibration.gains == pytest.approx(A, rel=1e-8)
    assert {n for u in est.unobservable for n in u} == {"Gx", "Gy", "Px", "Py"}


def test_without_a_load_p_is_not_an_unknown():
    est = cal.solve(G, _circle(0.0, n=6), g_z=COM[2])
    assert est.payload_com is None and "Px" not in est.values
    assert len(est.values) == 15 and est.rank == 14  # the scale: no known mass at all


def test_bad_calibration_input_is_refused_with_its_key():
    with pytest.raises(ConfigurationError, match="at least 3 poses"):
        cal.solve(G, _circle(m)[:2], g_z=0.0)
    with pytest.raises(ConfigurationError, match="loss"):
        cal.solve(G, _circle(m), g_z=0.0, loss="l2")
    with pytest.raises(ConfigurationError, match="g_z"):
        cal.solve(G, _circle(m), g_z=math.nan)
    with pytest.raises(ConfigurationError, match="load"):
        cal.Observation(G.nominal_pose, np.zeros(6), -1.0)
    with pytest.raises(NonFiniteError):
        cal.Observation(G.nominal_pose, [0, 0, 0, 0, 0, math.inf], 0.0)
    with pytest.raises(InputShapeError):
        cal.Observation(G.nominal_pose, np.zeros(5), 0.0)


def test_the_solves_jacobian_is_the_residuals_derivative():
    problem = cal._Problem(G, _circle(m, tilt=0.1), COM[2], P[2], 0.1)
    x = np.concatenate([A, B, [M], COM[:2], P[:2]]) * (1.0 + RNG.uniform(-0.1, 0.1, 17))
    J = problem.jacobian(x)
    h = 1e-6 * np.maximum(np.abs(x), 1e-3)
    for j in range(17):
        e = np.zeros(17)
        e[j] = h[j]
        fd = (problem.residuals(x + e) - problem.residuals(x - e)) / (2 * h[j])
        assert J[:, j] == pytest.approx(fd, rel=1e-6, abs=1e-6 * np.max(np.abs(J))), j


def test_records_that_say_a_mass_was_on_when_it_was_not_are_refused():
    from gauche_pin.errors import ConvergenceError

    unloaded = _circle(0.0)
    lying = [cal.Observation(o.pose, o.counts, m) for o in _circle(0.0)]  # said loaded
    with pytest.raises(ConvergenceError, match="mass"):
        cal.solve(G, unloaded + lying, g_z=COM[2], p_z=P[2])
