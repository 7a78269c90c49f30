"""Euler angles of the report (z-x-z, erratum §4.1.1) and pose helpers."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import gauche_pin as gp
from gauche_pin.poses import euler_rate_matrix


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def test_euler_is_zxz_product_and_erratum_element() -> None:
    psi, theta, phi = 0.3, -0.7, 1.1
    R = gp.euler_to_rotation(psi, theta, phi)
    np.testing.assert_allclose(R, _rz(psi) @ _rx(theta) @ _rz(phi), atol=1e-15)
    # §4.1.1 erratum: the (2, 3) element is −cos ψ sin θ.
    assert R[1, 2] == pytest.approx(-np.cos(psi) * np.sin(theta), abs=1e-15)


def test_euler_vectorised_matches_scalar() -> None:
    rng = np.random.default_rng(0)
    a = rng.uniform(-3, 3, (5, 3))
    Rs = gp.euler_to_rotation(a[:, 0], a[:, 1], a[:, 2])
    assert Rs.shape == (5, 3, 3)
    for ai, Ri in zip(a, Rs, strict=True):
        np.testing.assert_allclose(Ri, gp.euler_to_rotation(*ai), atol=0)


def test_rotation_to_euler_round_trip_default_branch() -> None:
    rng = np.random.default_rng(1)
    for _ in range(200):
        R = pin.exp3(rng.normal(size=3) * rng.uniform(0, np.pi))
        e = gp.rotation_to_euler(R)
        assert 0.0 <= e[1] <= np.pi
        np.testing.assert_allclose(gp.euler_to_rotation(*e), R, atol=1e-12)


@pytest.mark.parametrize("theta", [0.0, 2e-9, 1e-7, 1e-4, np.pi - 1e-7, np.pi])
def test_angles_reproduce_noisy_matrices_near_the_gimbal_lock(theta: float) -> None:
    """Rounding R to 9 digits (well inside the 1e-8 rotation tolerance) must
    not corrupt ψ ± φ, which only the lock leaves defined."""
    R = np.round(gp.euler_to_rotation(0.4, theta, 0.2), 9)
    e = gp.rotation_to_euler(R)
    np.testing.assert_allclose(gp.euler_to_rotation(*e), R, atol=2e-9)


def test_reference_selects_negative_theta_branch() -> None:
    e = np.radians([15.0, -10.0, 20.0])  # Table 3.1, tests 4 and 5
    R = gp.euler_to_rotation(*e)
    default = gp.rotation_to_euler(R)
    assert default[1] == pytest.approx(np.radians(10.0))
    np.testing.assert_allclose(gp.rotation_to_euler(R, reference=np.zeros(3)), e, atol=1e-12)


def test_gimbal_lock_keeps_reference_psi() -> None:
    R = gp.euler_to_rotation(0.4, 0.0, 0.2)
    e = gp.rotation_to_euler(R, reference=[0.4, 0.0, 0.0])
    np.testing.assert_allclose(e, [0.4, 0.0, 0.2], atol=1e-12)
    e0 = gp.rotation_to_euler(R)
    np.testing.assert_allclose(e0, [0.0, 0.0, 0.6], atol=1e-12)


def test_batch_rotation_to_euler() -> None:
    a = np.array([[0.1, 0.2, 0.3], [-0.5, 1.0, 2.0]])
    Rs = gp.euler_to_rotation(a[:, 0], a[:, 1], a[:, 2])
    np.testing.assert_allclose(gp.rotation_to_euler(Rs), a, atol=1e-12)


def test_euler_rate_matrix_by_finite_differences() -> None:
    e = np.array([0.3, 0.5, -0.2])
    edot = np.array([0.7, -0.4, 0.9])
    h = 1e-7
    R = gp.euler_to_rotation(*e)
    dR = (gp.euler_to_rotation(*(e + h * edot)) - gp.euler_to_rotation(*(e - h * edot))) / (2 * h)
    W = dR @ R.T  # [ω]×
    omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
    np.testing.assert_allclose(euler_rate_matrix(e[0], e[1]) @ edot, omega, atol=1e-8)


def test_report_pose_units() -> None:
    P = gp.report_pose(3, -2, 40, 15, -10, 20)
    np.testing.assert_allclose(P.translation, [0.03, -0.02, 0.40])
    np.testing.assert_allclose(gp.pose_to_report(P, reference=[0, 0, 0, 0, 0, 0]),
                               [3, -2, 40, 15, -10, 20], atol=1e-10)


@pytest.mark.parametrize(
    ("bad", "error"),
    [
        (np.diag([1.0, 1.0, -1.0]), gp.NotARotationError),  # reflection
        (np.diag([1.0, 1.1, 1.0]), gp.NotARotationError),  # not orthonormal
        (np.full((3, 3), np.nan), gp.NonFiniteError),
        (np.eye(2), gp.InputShapeError),
    ],
)
def test_rotation_to_euler_rejects_bad_matrices(bad: np.ndarray, error: type) -> None:
    with pytest.raises(error):
        gp.rotation_to_euler(bad)


def test_non_finite_angles_raise() -> None:
    with pytest.raises(gp.NonFiniteError):
        gp.euler_to_rotation(np.nan, 0.0, 0.0)
    with pytest.raises(ValueError, match="psi"):
        gp.euler_to_rotation(np.inf, 0.0, 0.0)


def test_errors_pickle() -> None:
    import pickle

    from gauche_pin.kinematics import StrokeLimitFKError

    for err in (gp.StrokeLimitError(3, 0.7, (0.35, 0.6)),
                StrokeLimitFKError(2, 0.1, (0.35, 0.6)),
                gp.ConfigurationError("bad", "f.toml", "a.b"),
                gp.InputShapeError("x", (2,), "(3,)"),
                gp.NotARotationError(np.eye(3), 0.1, 1.0, 1e-8)):
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is type(err) and str(back) == str(err)


def test_euler_angles_of_bad_types_raise_typed_errors() -> None:
    with pytest.raises(gp.InputTypeError, match="psi must be numbers"):  # a TypeError
        gp.euler_to_rotation("a", 0.0, 0.0)
    with pytest.raises(gp.InputShapeError):
        gp.euler_to_rotation(np.zeros(2), np.zeros(3), 0.0)


def test_errors_mix_in_builtins() -> None:
    assert issubclass(gp.NotARotationError, ValueError)
    assert issubclass(gp.NotARotationError, gp.GauchePinError)
    assert issubclass(gp.ForwardKinematicsError, RuntimeError)
    assert issubclass(gp.InfeasibleLegLengthsError, ValueError)
    assert issubclass(gp.MissingFileError, FileNotFoundError)
