"""Forward kinematics (§3.2): round trips, the report's Table 3.1, failures."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import pose_error, random_poses
from hypothesis import event, given, settings
from hypothesis import strategies as st

import gauche_pin as gp
from gauche_pin.kinematics import METHODS, REPORT_STRATEGY, StrokeLimitFKError
from gauche_pin.report_tables import TABLE_3_1, report_coordinates

FULL_METHODS = list(METHODS)
CONSTANT_METHODS = ["kinematic", "kinematic_matrix", "kinematic_xy", "kinematic_matrix_xy"]


@pytest.fixture(scope="module")
def workspace(geometry: gp.Geometry) -> list:
    poses = random_poses(200, 2024, geometry)
    return [(p, gp.inverse_kinematics(geometry, p)) for p in poses]


@pytest.mark.parametrize(("method", "jacobian"),
                         [(m, "full") for m in FULL_METHODS]
                         + [(m, "constant") for m in CONSTANT_METHODS] + [("auto", "full")])
def test_round_trip_over_the_workspace(geometry: gp.Geometry, workspace: list, method: str,
                                       jacobian: str) -> None:
    for pose, rho in workspace:
        res = gp.forward_kinematics(geometry, rho, method=method, jacobian=jacobian)
        assert res.converged and res.reason == "converged"
        dp, dr = pose_error(res.pose, pose)
        assert dp < 1e-9 and dr < 1e-9, (method, dp, dr)
        assert res.residual <= 1e-11
        np.testing.assert_allclose(gp.inverse_kinematics(geometry, res.pose), rho, atol=1e-11)


def test_report_numbers_select_methods(geometry: gp.Geometry, workspace: list) -> None:
    _, rho = workspace[0]
    for name, number in METHODS.items():
        a = gp.forward_kinematics(geometry, rho, method=number)
        b = gp.forward_kinematics(geometry, rho, method=name)
        assert a.method == b.method == name
        np.testing.assert_array_equal(a.pose.homogeneous, b.pose.homogeneous)


@pytest.mark.parametrize(("period", "max_iterations"), [(0.016, 3), (0.072, 3)])
def test_warm_start_one_tick_away(geometry: gp.Geometry, period: float,
                                  max_iterations: int) -> None:
    """From the pose one link period earlier, with every leg at 2 cm/s."""
    rng = np.random.default_rng(7)
    for pose in random_poses(20, 99, geometry):
        rho = gp.inverse_kinematics(geometry, pose)
        twist = gp.jacobian(geometry, pose) @ (0.02 * rng.choice([-1.0, 1.0], 6))
        guess = pin.SE3(pin.exp3(-period * twist[3:]) @ pose.rotation,
                                 pose.translation - period * twist[:3])
        res = gp.forward_kinematics(geometry, rho, guess)
        assert res.iterations <= max_iterations
        assert pose_error(res.pose, pose)[0] < 1e-10


# -- RR-1003 Table 3.1 (run on the table as printed, threshold 0.01 cm) ------------

REPORT_TOL = 1e-4  # 0.01 cm


def _case(printed: gp.Geometry, k: int) -> tuple:
    true, est = TABLE_3_1[k]
    pose = gp.report_pose(*true)
    return pose, gp.inverse_kinematics(printed, pose), report_coordinates(est)


@pytest.mark.parametrize("method", ["kinematic", "kinematic_matrix"])
def test_table_3_1_full_newton_converges_in_one_to_three(printed: gp.Geometry,
                                                         method: str) -> None:
    for k in range(6):
        pose, rho, guess = _case(printed, k)
        res = gp.forward_kinematics(printed, rho, guess, method, tol=REPORT_TOL)
        assert 1 <= res.iterations <= 3
        assert pose_error(res.pose, pose)[0] < 1e-3


def test_table_3_1_constant_kinematic_jacobian(printed: gp.Geometry) -> None:
    iterations = []
    for k in range(6):
        _, rho, guess = _case(printed, k)
        res = gp.forward_kinematics(printed, rho, guess, "kinematic", jacobian="constant",
                                    tol=REPORT_TOL)
        iterations.append(res.iterations)
    # REPRODUCTION.md: all six converge, tests 4 and 5 in 9-10 iterations.
    assert all(9 <= n <= 10 for n in iterations[4:])
    assert all(n <= 3 for n in iterations[:4])


def test_table_3_1_constant_euler_jacobian_diverges_on_tests_4_and_5(
        printed: gp.Geometry) -> None:
    for k in range(4):
        _, rho, guess = _case(printed, k)
        res = gp.forward_kinematics(printed, rho, guess, "euler", jacobian="constant",
                                    tol=REPORT_TOL)
        assert res.converged
    for k in (4, 5):
        _, rho, guess = _case(printed, k)
        with pytest.raises(gp.ForwardKinematicsError) as info:
            gp.forward_kinematics(printed, rho, guess, "euler", jacobian="constant",
                                  tol=REPORT_TOL)
        err = info.value
        assert err.reason == "diverged"
        assert err.result is not None and not err.result.converged
        assert err.result.residual > REPORT_TOL
        assert "euler/constant: diverged" in str(err)


def test_report_strategy_falls_back(printed: gp.Geometry) -> None:
    _, rho, guess = _case(printed, 4)
    res = gp.forward_kinematics(printed, rho, guess, strategy=REPORT_STRATEGY, tol=REPORT_TOL)
    assert [a.method for a in res.attempts] == ["euler", "kinematic"]
    assert [a.converged for a in res.attempts] == [False, True]
    assert res.method == "kinematic" and res.jacobian == "constant"
    assert res.total_iterations > res.iterations


# -- failures --------------------------------------------------------------------


def test_out_of_stroke_lengths_raise_before_iterating(geometry: gp.Geometry) -> None:
    rho = geometry.nominal_leg_lengths.copy()
    rho[2] = 0.30
    with pytest.raises(StrokeLimitFKError) as info:
        gp.forward_kinematics(geometry, rho)
    err = info.value
    assert isinstance(err, gp.ForwardKinematicsError)
    assert isinstance(err, gp.StrokeLimitError)
    assert isinstance(err, ValueError)
    assert (err.leg, err.value, err.limits, err.result) == (3, 0.30, geometry.stroke, None)
    assert "leg 3" in str(err)


def test_unassemblable_lengths_raise_infeasible(geometry: gp.Geometry) -> None:
    # |ρ1 − ρ2| cannot exceed |A1A2| + |B1B2| ≈ 15.6 cm.
    rho = geometry.nominal_leg_lengths.copy()
    rho[0], rho[1] = 0.36, 0.59
    with pytest.raises(gp.InfeasibleLegLengthsError) as info:
        gp.forward_kinematics(geometry, rho)
    res = info.value.result
    assert res is not None and not res.converged and res.residual > 1e-3
    assert [a.method for a in res.attempts] == ["kinematic_matrix", "least_squares"]


# -- properties over generated cases (Hypothesis, derandomized: the same cases every run) --

_FK_REASONS = {"diverged", "max_iterations", "singular", "local_minimum", "assembly_mode"}
"""Why a solve of lengths within the stroke may stop (FKAttempt.reason)."""

_MAIN_GAUCHE = gp.main_gauche()
_Z0 = float(_MAIN_GAUCHE.nominal_pose.translation[2])
_ANGLE = float(np.radians(15.0))


def _cannot_close(geometry: gp.Geometry, rho: np.ndarray) -> bool:
    """Whether two legs i, j cannot close their quadrilateral A_i B_i B_j A_j:
    one side longer than the three others (so no pose has these lengths)."""
    A, B = geometry.base_points, geometry.platform_points
    for i in range(6):
        for j in range(i + 1, 6):
            sides = [rho[i], rho[j], float(np.linalg.norm(A[i] - A[j])),
                     float(np.linalg.norm(B[i] - B[j]))]
            if 2.0 * max(sides) > sum(sides):
                return True
    return False


@settings(derandomize=True, database=None, deadline=None, max_examples=100)
@given(st.floats(-0.08, 0.08), st.floats(-0.08, 0.08), st.floats(_Z0 - 0.03, _Z0 + 0.03),
       st.floats(-_ANGLE, _ANGLE), st.floats(-_ANGLE, _ANGLE), st.floats(-_ANGLE, _ANGLE))
def test_lengths_of_a_workspace_pose_give_back_that_pose(x: float, y: float, z: float,
                                                         psi: float, theta: float,
                                                         phi: float) -> None:
    """Over the report's workspace (x, y within ±8 cm, z within ±3 cm of
    nominal, each Euler angle within ±15°) the lengths of a pose have that
    pose as their solution from the nominal guess: FK must converge to it,
    never raise."""
    geometry = _MAIN_GAUCHE
    pose = gp.pose_from_coordinates([x, y, z, psi, theta, phi])
    rho = gp.inverse_kinematics(geometry, pose)
    res = gp.forward_kinematics(geometry, rho)
    assert res.converged and res.reason == "converged"
    dp, dr = pose_error(res.pose, pose)
    assert dp < 1e-9 and dr < 1e-9, (dp, dr)  # [m], [rad]
    assert res.residual <= 1e-11
    assert np.abs(gp.inverse_kinematics(geometry, res.pose) - rho).max() <= 1e-11


@settings(derandomize=True, database=None, deadline=None, max_examples=150)
@given(st.lists(st.floats(-0.15, 0.15), min_size=6, max_size=6))
def test_any_lengths_give_their_pose_or_a_typed_error_that_says_why(delta: list[float]) -> None:
    """Arbitrary lengths, nominal ±15 cm: beyond the 35-60 cm stroke, not
    assemblable, or assemblable. A returned pose has exactly these lengths;
    a failure is one of the documented errors for its documented reason,
    checked here independently of the solver."""
    geometry = _MAIN_GAUCHE
    rho = geometry.nominal_leg_lengths + np.asarray(delta)
    lo, hi = geometry.stroke
    outside = np.flatnonzero((rho < lo) | (rho > hi))
    try:
        res = gp.forward_kinematics(geometry, rho)
    except StrokeLimitFKError as err:
        event("out of stroke")
        assert len(outside) > 0, "a length within the stroke was refused"
        assert (err.leg, err.value, err.limits) == (outside[0] + 1, rho[outside[0]], (lo, hi))
        assert err.reason == "out_of_stroke" and err.result is None
        return
    except gp.InfeasibleLegLengthsError as err:
        event("infeasible")
        assert len(outside) == 0
        assert err.reason == "infeasible"
        assert _cannot_close(geometry, rho), "called infeasible without a proof"
        assert err.result is not None and not err.result.converged
        return
    except gp.ForwardKinematicsError as err:
        event(f"no convergence: {err.reason}")
        assert type(err) is gp.ForwardKinematicsError
        assert len(outside) == 0
        assert err.reason in _FK_REASONS, err.reason
        res = err.result
        assert res is not None and not res.converged and res.reason == err.reason
        assert res.attempts and not any(a.converged for a in res.attempts)
        assert all(a.reason in _FK_REASONS for a in res.attempts)
        # The residual it reports is the true one of the pose it gives up on.
        true = np.abs(gp.inverse_kinematics(geometry, res.pose) - rho).max()
        assert res.residual == pytest.approx(true, rel=1e-9)
        assert true > 1e-11
        return
    event("converged")
    assert len(outside) == 0
    assert res.converged and res.residual <= 1e-11
    assert np.abs(gp.inverse_kinematics(geometry, res.pose) - rho).max() <= 1e-11


def test_a_local_minimum_of_assemblable_lengths_is_not_called_infeasible(
        geometry: gp.Geometry) -> None:
    pose = gp.report_pose(-4.8, -1.27, 49.34, 74.7, 43.3, 74.7)  # far from the nominal guess
    rho = gp.inverse_kinematics(geometry, pose)
    try:
        res = gp.forward_kinematics(geometry, rho)
    except gp.InfeasibleLegLengthsError:  # pragma: no cover - the defect this guards
        pytest.fail("lengths of a real pose reported as infeasible")
    except gp.ForwardKinematicsError as err:
        assert err.reason in ("local_minimum", "assembly_mode", "max_iterations")
        assert err.result is not None
        true = np.abs(gp.inverse_kinematics(geometry, err.result.pose) - rho).max()
        assert err.result.residual == pytest.approx(true, rel=1e-9)
    else:
        assert res.residual <= 1e-11
    # From a nearby guess it converges.
    near = gp.pose_from_coordinates(gp.pose_to_coordinates(pose) + 0.01)
    assert gp.forward_kinematics(geometry, rho, near).converged


def test_failed_fast_path_reports_the_true_residual(geometry: gp.Geometry) -> None:
    pose = random_poses(1, 5, geometry)[0]
    rho = gp.inverse_kinematics(geometry, pose)
    with pytest.raises(gp.ForwardKinematicsError) as info:
        gp.forward_kinematics(geometry, rho, geometry.nominal_pose, "kinematic_matrix",
                              max_iterations=1)
    res = info.value.result
    assert res is not None and info.value.reason == "max_iterations"
    true = np.abs(gp.inverse_kinematics(geometry, res.pose) - rho).max()
    assert res.residual == pytest.approx(true, rel=1e-9)


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        ({"tol": np.inf}, gp.ConfigurationError),
        ({"tol": 0.5}, gp.ConfigurationError),
        ({"tol": "small"}, gp.ConfigurationError),
        ({"strategy": []}, gp.ConfigurationError),
        ({"strategy": [("euler", "frozen")]}, gp.ConfigurationError),
        ({"method": "euler", "strategy": ["euler"]}, gp.ConfigurationError),
        ({"jacobian": "constant"}, gp.ConfigurationError),  # with method="auto"
        ({"method": "least_squares", "max_iterations": 0}, gp.ConfigurationError),
        ({"method": ["euler"]}, gp.ConfigurationError),
        ({"rho": [0.48] * 5}, gp.InputShapeError),
        ({"rho": [0.48] * 5 + [np.nan]}, gp.NonFiniteError),
        ({"rho": [0.48] * 5 + [np.inf]}, gp.NonFiniteError),
        ({"method": "newton"}, gp.ConfigurationError),
        ({"method": 8}, gp.ConfigurationError),
        ({"jacobian": "frozen"}, gp.ConfigurationError),
        ({"tol": 0.0}, gp.ConfigurationError),
        ({"guess": np.diag([1.0, 1.0, -1.0, 1.0])}, gp.NotARotationError),
        ({"guess": [0.0, 0.0, 0.5]}, gp.InputShapeError),
    ],
)
def test_bad_arguments(geometry: gp.Geometry, kwargs: dict, error: type) -> None:
    args = {"rho": geometry.nominal_leg_lengths, **kwargs}
    with pytest.raises(error):
        gp.forward_kinematics(geometry, **args)


def test_text_for_leg_lengths_is_a_type_error_that_says_what_it_got(geometry: gp.Geometry) -> None:
    with pytest.raises(gp.InputTypeError) as info:
        gp.forward_kinematics(geometry, ["a"] * 6)
    assert isinstance(info.value, TypeError)
    assert "must be numbers" in str(info.value) and "'a'" in str(info.value)
    with pytest.raises(gp.InputShapeError, match=r"\(6,\)"):
        gp.forward_kinematics(geometry, ["a"] * 5)  # a wrong shape stays a shape error


# -- the working assembly mode (§3.2; gauche_pin.kinematics.assembly) ---------------


def _mirror(pose: pin.SE3, depth: float = 0.0357) -> pin.SE3:
    """The mirror pose through the base plane, with the same leg lengths (the
    platform joints lie 3.57 cm below C; see tests/test_assembly.py)."""
    M = np.diag([1.0, 1.0, -1.0])
    return pin.SE3(M @ pose.rotation @ M, M @ (pose.translation - 2 * depth * pose.rotation[:, 2]))


def test_a_guess_below_the_base_is_refused_not_answered_with_the_mirror_pose(
        geometry: gp.Geometry) -> None:
    for pose in random_poses(10, 41, geometry):
        rho = gp.inverse_kinematics(geometry, pose)
        below = _mirror(pose)
        np.testing.assert_allclose(gp.inverse_kinematics(geometry, below), rho, rtol=1e-14)
        for guess in (below, below.homogeneous, gp.pose_to_coordinates(below)):
            with pytest.raises(gp.errors.AssemblyModeError) as info:
                gp.forward_kinematics(geometry, rho, guess)
            err = info.value
            assert isinstance(err, ValueError)
            assert (err.what, err.mode, err.legs) == ("forward kinematics: the guess",
                                                     "below_base", (1, 2, 3, 4, 5, 6))
            assert "assembly='any'" in str(err)


def test_any_mode_names_the_mode_it_returns(geometry: gp.Geometry) -> None:
    pose = random_poses(1, 42, geometry)[0]
    rho = gp.inverse_kinematics(geometry, pose)
    below = _mirror(pose)
    guess = pin.SE3(below.rotation, below.translation + 0.005)  # near the mirror pose
    res = gp.forward_kinematics(geometry, rho, guess, assembly="any")
    assert res.converged and res.assembly == "below_base"
    dp, dr = pose_error(res.pose, below)
    assert dp < 1e-9 and dr < 1e-9
    above = gp.forward_kinematics(geometry, rho, assembly="any")
    assert above.assembly == "working" and pose_error(above.pose, pose)[0] < 1e-9
    default = gp.forward_kinematics(geometry, rho)
    assert default.assembly == "working"
    with pytest.raises(gp.ConfigurationError, match="'working' or 'any'"):
        gp.forward_kinematics(geometry, rho, assembly="mirror")


def test_a_solution_beyond_the_universal_joints_is_not_returned(geometry: gp.Geometry) -> None:
    """Newton from the nominal pose converges, above the base, to a pose
    whose legs 1 and 2 lean beyond their joints' ±90° (C at (45, 0, 5) cm):
    every level then fails with the reason "assembly_mode", and the pose is
    returned only when any mode is asked for."""
    pose = pin.SE3(np.eye(3), np.array([0.45, 0.0, 0.05]))
    rho = gp.inverse_kinematics(geometry, pose)
    with pytest.raises(gp.ForwardKinematicsError) as info:
        gp.forward_kinematics(geometry, rho)
    err = info.value
    assert type(err) is gp.ForwardKinematicsError and err.reason == "assembly_mode"
    res = err.result
    assert res is not None and not res.converged and res.assembly == "joint_limit"
    assert [(a.method, a.reason) for a in res.attempts] == [
        ("kinematic_matrix", "assembly_mode"), ("least_squares", "assembly_mode")]
    assert res.residual < 1e-11 and pose_error(res.pose, pose)[0] < 1e-9
    found = gp.forward_kinematics(geometry, rho, assembly="any")
    assert found.assembly == "joint_limit" and pose_error(found.pose, pose)[0] < 1e-9


def test_the_control_cycle_fast_path_stays_in_the_working_mode(geometry: gp.Geometry) -> None:
    from gauche_pin.kinematics.forward import warm_pose

    # From the nominal pose, Newton reaches the pose beyond the joints (above).
    rho = gp.inverse_kinematics(geometry, pin.SE3(np.eye(3), np.array([0.45, 0.0, 0.05])))
    assert warm_pose(geometry, rho, geometry.nominal_pose, 1e-11) is None
    good = random_poses(1, 43, geometry)[0]
    rho = gp.inverse_kinematics(geometry, good)
    found = warm_pose(geometry, rho, geometry.nominal_pose, 1e-11)
    assert found is not None and pose_error(found, good)[0] < 1e-9
