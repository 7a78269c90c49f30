"""Analysis (§2.4.3, §2.4.4, §4.2-4.4): quantities at a pose, atlases, plots,
against the report's tables, closed forms and finite differences."""

from __future__ import annotations

import dataclasses
import importlib
import itertools
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_coordinates, random_poses

import gauche_pin as gp
from gauche_pin import analysis as an
from gauche_pin.analysis.atlas import atlas_memory, memory_limit, round_values
from gauche_pin.analysis.reproduction import _C_NOMINAL_42, _K_NOMINAL_42, _K_PSI50
from gauche_pin.errors import ConfigurationError, InputShapeError, NonFiniteError

CM = 1e-2
XY8 = ((-8 * CM, 8 * CM), (-8 * CM, 8 * CM))


def psi50(g: gp.Geometry) -> pin.SE3:
    return gp.report_pose(0.0, 0.0, 50.99, 50.0)


# -- stiffness --------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["nominal", "psi50"])
def test_stiffness_matches_the_report_term_by_term(geometry: gp.Geometry, which: str) -> None:
    """§4.2 / §4.3.2: every term the report prints above its rounding noise,
    within 0.1 %; the others vanish."""
    pose, report = ((geometry.nominal_pose, _K_NOMINAL_42) if which == "nominal"
                    else (psi50(geometry), _K_PSI50))
    K = an.stiffness_to_report(an.stiffness(geometry, pose))
    big = np.abs(report) >= 5.0
    assert big.sum() == (10 if which == "nominal" else 16)
    np.testing.assert_allclose(K[big], report[big], rtol=1e-3)
    assert np.abs(K[~big]).max() < 1e-6
    np.testing.assert_allclose(K, K.T, atol=1e-9)


@pytest.mark.parametrize("which,report", [
    ("nominal", (35.0456, 35.0524, 4033.67, 4697.83, 135161.0, 135167.0)),
    ("psi50", (31.1083, 31.1145, 450.426, 16405.7, 143712.0, 143718.0)),
])
def test_stiffness_eigenvalues_match_the_report(geometry: gp.Geometry, which: str,
                                                report: tuple[float, ...]) -> None:
    pose = geometry.nominal_pose if which == "nominal" else psi50(geometry)
    modes = an.stiffness_modes(geometry, pose)
    np.testing.assert_allclose(modes.report_values, sorted(report), rtol=1e-3)
    # The same as the eigenvalues of the matrix converted to the report's units.
    K = an.stiffness_to_report(an.stiffness(geometry, pose))
    np.testing.assert_allclose(modes.report_values, np.linalg.eigvalsh(K), rtol=1e-10)


def test_soft_screw_at_psi50_is_the_reports_eigen_twist(geometry: gp.Geometry) -> None:
    """§4.3.2: the 450.426 mode is a screw about z; the report's eigenvector
    (v_z, ω_z) = (0.86143 cm, −0.50787 rad) has pitch −1.6962 cm/rad."""
    modes = an.stiffness_modes(geometry, psi50(geometry))
    j = int(np.argmin(np.abs(modes.report_values - 450.426)))
    tw = modes.twists[:, j]
    assert abs(tw[5]) / np.linalg.norm(tw[3:]) > 1 - 1e-9
    assert modes.pitches[j] * 1e2 == pytest.approx(0.86143 / -0.50787, rel=1e-3)
    # An eigen-twist of the length-weighted K: K·t = λ·diag(1, 1, 1, L², L², L²)·t.
    K = an.stiffness(geometry, psi50(geometry))
    w = np.array([1, 1, 1, 1e-4, 1e-4, 1e-4])
    np.testing.assert_allclose(K @ tw, modes.values[j] * w * tw,
                               atol=1e-9 * np.abs(K).max())


def test_stiffness_is_the_hessian_of_the_damper_energy(geometry: gp.Geometry) -> None:
    """K = ∂²E/∂X² with E = ½k Σ (ρ_i(X) − ρ_i0)², by central differences of
    IK along twists (v, ω) of C: an independent truth for k·Jinvᵀ·Jinv."""
    k = 8e4
    h = 1e-5
    for pose in random_poses(3, 11, geometry):
        rho0 = gp.inverse_kinematics(geometry, pose)

        def energy(t: np.ndarray, pose: pin.SE3 = pose, rho0: np.ndarray = rho0) -> float:
            moved = pin.SE3(pin.exp3(t[3:]) @ pose.rotation, pose.translation + t[:3])
            d = gp.inverse_kinematics(geometry, moved) - rho0
            return 0.5 * k * float(d @ d)

        H = np.empty((6, 6))
        E = np.eye(6) * h
        for i, j in itertools.product(range(6), range(6)):
            H[i, j] = (energy(E[i] + E[j]) - energy(E[i] - E[j]) - energy(E[j] - E[i])
                       + energy(-E[i] - E[j])) / (4 * h * h)
        np.testing.assert_allclose(H, an.stiffness(geometry, pose, k), rtol=2e-4,
                                   atol=2e-4 * np.abs(H).max())


def test_compliance_matches_the_report_and_inverts_stiffness(geometry: gp.Geometry) -> None:
    """§4.2: the compliance with k = 1 N/cm within 0.1 %."""
    pose = geometry.nominal_pose
    C = an.compliance_to_report(an.compliance(geometry, pose, k=100.0))
    big = np.abs(_C_NOMINAL_42) >= 1e-3
    np.testing.assert_allclose(C[big], _C_NOMINAL_42[big], rtol=1e-3)
    K = an.stiffness(geometry, pose)
    np.testing.assert_allclose(an.compliance(geometry, pose) @ K, np.eye(6), atol=1e-9)


# -- speeds, loads, errors at a pose ----------------------------------------------------


def test_max_velocity_drives_the_fastest_leg_at_the_limit(geometry: gp.Geometry) -> None:
    """Moving along one axis at v_max (finite differences of IK, not Jinv),
    the fastest leg runs at 2 cm/s."""
    h = 1e-6
    for pose in random_poses(5, 3, geometry):
        vmax = an.max_cartesian_velocity(geometry, pose)
        for j in range(6):
            t = np.zeros(6)
            t[j] = vmax[j] * h
            moved = pin.SE3(pin.exp3(t[3:]) @ pose.rotation, pose.translation + t[:3])
            back = pin.SE3(pin.exp3(-t[3:]) @ pose.rotation, pose.translation - t[:3])
            rate = (gp.inverse_kinematics(geometry, moved)
                    - gp.inverse_kinematics(geometry, back)) / (2 * h)
            assert np.abs(rate).max() == pytest.approx(0.02, rel=1e-6)


def test_max_load_loads_the_worst_leg_at_the_sensor_limit(geometry: gp.Geometry) -> None:
    """§2.4.4: the wrench F_max·e_j is balanced by leg forces whose largest
    is exactly 30 daN (statics' own solve)."""
    for pose in random_poses(5, 4, geometry):
        Fmax = an.max_load(geometry, pose)
        for j in range(6):
            w = np.zeros(6)
            w[j] = Fmax[j]
            f = gp.leg_forces_from_wrench(geometry, pose, w)
            assert np.abs(f).max() == pytest.approx(300.0, rel=1e-9)


def test_loads_match_the_report(geometry: gp.Geometry) -> None:
    """§2.4.4 and REPRODUCTION.md within 2 %: F_z at nominal 1780.7 N; over
    the 1 cm disc about nominal the worst F_z 1313 N ("< 1300"), F_y 109.9 N
    ("110"), F_x 114-116 N; F_x over the ±8 cm grid 104.6-119.2 N."""
    F0 = an.max_load(geometry, geometry.nominal_pose)
    assert F0[2] == pytest.approx(1780.7, rel=2e-2)
    r = 1 * CM
    disc = {}
    for name in ("F_x", "F_y", "F_z"):
        a = an.atlas(geometry, name, "x,y", ((-r, r), (-r, r)), n=41)
        X, Y = np.meshgrid(*a.grid, indexing="ij")
        v = a.values[X**2 + Y**2 <= r * r * (1 + 1e-9)]
        disc[name] = (v.min(), v.max())
    assert disc["F_z"][0] == pytest.approx(1313.0, rel=2e-2)
    # "< 1300 N" is a safe bound: every pose within 1 cm bears at least that.
    assert 1300 * 0.98 <= disc["F_z"][0] <= 1300 * 1.02
    assert disc["F_y"][0] == pytest.approx(109.9, rel=2e-2)
    assert disc["F_x"][0] == pytest.approx(114.0, rel=2e-2)
    assert disc["F_x"][1] == pytest.approx(116.0, rel=2e-2)
    Fx = an.atlas(geometry, "F_x", "x,y", XY8, n=20)
    assert Fx.minimum().value == pytest.approx(104.6, rel=2e-2)
    assert Fx.maximum().value == pytest.approx(119.2, rel=2e-2)


def test_force_error_is_the_worst_over_all_sign_patterns(geometry: gp.Geometry) -> None:
    """§2.4.3: the bound count·Σ|Jinv_ij| equals the brute-force worst of the
    64 patterns of ± one ADC count on the six legs (the default count is the
    legs' own, 2·300 N/4096)."""
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=6)))
    count = geometry.legs.force_count
    assert count == pytest.approx(600.0 / 4096)
    for pose in random_poses(4, 5, geometry):
        W = np.array([gp.wrench_from_leg_forces(geometry, pose, count * s) for s in signs])
        np.testing.assert_allclose(an.force_error(geometry, pose), np.abs(W).max(axis=0),
                                   rtol=1e-12)


def test_force_error_ratio_is_about_ten(geometry: gp.Geometry) -> None:
    """§2.4.3: ΔF_z = 0.890 N, ΔF_x = 0.085 N at nominal: "about ten times",
    with the report's rounded count of 0.15 N."""
    e = an.force_error(geometry, geometry.nominal_pose, an.REPORT_FORCE_COUNT)
    assert e[2] == pytest.approx(0.890, rel=1e-3)
    assert e[0] == pytest.approx(0.0846, rel=1e-3)
    assert e[2] / e[0] == pytest.approx(10.5, rel=1e-2)


def test_manipulability_and_condition(geometry: gp.Geometry) -> None:
    for pose in random_poses(4, 6, geometry):
        J = gp.inverse_jacobian(geometry, pose)
        assert an.manipulability(geometry, pose) == pytest.approx(abs(np.linalg.det(J)))
        assert an.condition_number_of(J)[0] == pytest.approx(np.linalg.cond(J))
        for length in (0.1, None):
            Js = J.copy()
            Js[:, 3:] /= an.characteristic_length(geometry) if length is None else length
            assert an.condition_number(geometry, pose, length=length) == pytest.approx(
                np.linalg.cond(Js))
    # Fichter's singularity (ψ = 90°, §5.4.1.2): a zero determinant.
    fichter = gp.report_pose(0, 0, 50.99, 90.0)
    assert an.manipulability(geometry, fichter) < 1e-12
    # It bears no load along the screw: F_z and M_z collapse (the null twist
    # is a screw about z), the others stay finite.
    F = an.max_load(geometry, fichter)
    assert F[2] < 1e-6 and F[5] < 1e-6
    assert F[[0, 1, 3, 4]].min() > 10.0


def test_single_pose_functions_reject_bad_input(geometry: gp.Geometry) -> None:
    bad = np.eye(4)
    bad[0, 3] = np.nan
    with pytest.raises(NonFiniteError):
        an.stiffness(geometry, bad)
    rot = np.eye(4)
    rot[:3, :3] *= 1.1
    with pytest.raises(gp.NotARotationError):
        an.max_load(geometry, rot)
    with pytest.raises(ConfigurationError, match="k = -1 N/m must be > 0"):
        an.stiffness(geometry, geometry.nominal_pose, k=-1.0)
    with pytest.raises(NonFiniteError):
        an.max_cartesian_velocity(geometry, geometry.nominal_pose, leg_speed=np.inf)
    with pytest.raises(InputShapeError):
        an.stiffness_of(np.zeros((3, 6)), 8e4)
    with pytest.raises(InputShapeError):
        an.stiffness_modes_of(np.zeros((6, 5)))
    # The stack functions check their input too.
    J = gp.inverse_jacobian(geometry, geometry.nominal_pose)
    Jnan = np.stack([J, J])
    Jnan[1, 2, 3] = np.nan
    limit = {an.stiffness_of: 8e4, an.compliance_of: 8e4, an.max_cartesian_velocity_of: 0.02,
             an.max_load_of: 300.0, an.force_error_of: 0.15}
    for f in (an.stiffness_of, an.compliance_of, an.max_cartesian_velocity_of, an.max_load_of,
              an.force_error_of, an.manipulability_of, an.condition_number_of):
        args = (limit[f],) if f in limit else ()
        with pytest.raises(NonFiniteError):
            f(Jnan, *args)
        with pytest.raises(InputShapeError):
            f("abc", *args)
    with pytest.raises(ConfigurationError, match="symmetric"):
        an.stiffness_modes_of(np.triu(np.full((6, 6), 1e3)))
    with pytest.raises(NonFiniteError):
        an.stiffness_modes_of(np.full((6, 6), np.inf))
    with pytest.raises(InputShapeError):
        an.stiffness_to_report(np.eye(3))
    K = an.stiffness(geometry, geometry.nominal_pose)
    np.testing.assert_allclose(an.stiffness_to_report(np.stack([K, K]))[1],
                               an.stiffness_to_report(K))


# -- atlases ----------------------------------------------------------------------------

VELOCITY_EXTREMA = [  # REPRODUCTION.md, the report's §4.4 at linspace(-8, 8, 20) cm
    ("v_x", 6.7303, (-8.0, 2.105), 13.6364, (-0.421, -8.0)),
    ("v_y", 6.7330, (-2.105, 8.0), 15.4538, (-0.421, -1.263)),
    ("omega_z", 0.7641, (-8.0, 8.0), 2.0145, (-0.421, -0.421)),
]


@pytest.mark.parametrize("name,vmin,at_min,vmax,at_max", VELOCITY_EXTREMA)
def test_velocity_extrema_at_the_reports_grid_points(geometry: gp.Geometry, name: str,
                                                     vmin: float, at_min: tuple[float, float],
                                                     vmax: float, at_max: tuple[float, float]
                                                     ) -> None:
    a = an.atlas(geometry, name, ("x", "y"), XY8, n=20)
    s = a.quantity.report_scale
    for ext, value, at in ((a.minimum(), vmin, at_min), (a.maximum(), vmax, at_max)):
        assert ext.value * s == pytest.approx(value, rel=1e-3)
        np.testing.assert_allclose(np.array(ext.coordinates) / CM, at, atol=1e-3)
    # The report's own rounded figures.
    assert round(a.minimum().value * s, 2) == round(vmin, 2)


@pytest.mark.parametrize("name,lo,hi", [("v_z", 2.000, 2.019), ("omega_x", 0.2597, 0.3139),
                                        ("omega_y", 0.2489, 0.2783)])
def test_velocity_ranges(geometry: gp.Geometry, name: str, lo: float, hi: float) -> None:
    """§4.4: V_z about 2 cm/s, ω_x 0.25-0.31 and ω_y 0.25-0.28 rad/s."""
    a = an.atlas(geometry, name, ("x", "y"), XY8, n=20)
    s = a.quantity.report_scale
    assert a.minimum().value * s == pytest.approx(lo, rel=1e-3)
    assert a.maximum().value * s == pytest.approx(hi, rel=1e-3)


PER_POSE = {
    "K": lambda g, p: np.diag(an.stiffness(g, p)),
    "C": lambda g, p: np.diag(an.compliance(g, p)),
    "v": lambda g, p: an.max_cartesian_velocity(g, p),
    "omega": lambda g, p: an.max_cartesian_velocity(g, p)[3:],
    "F": lambda g, p: an.max_load(g, p),
    "M": lambda g, p: an.max_load(g, p)[3:],
    "dF": lambda g, p: an.force_error(g, p),
    "dM": lambda g, p: an.force_error(g, p)[3:],
}
_AXIS = {"xx": 0, "yy": 1, "zz": 2, "rx": 3, "ry": 4, "rz": 5, "x": 0, "y": 1, "z": 2}


def _per_pose(g: gp.Geometry, name: str, pose: pin.SE3) -> float:
    if name == "manipulability":
        return an.manipulability(g, pose)
    if name == "condition":
        return an.condition_number(g, pose, length=an.characteristic_length(g))
    family, axis = name.split("_")
    return float(PER_POSE[family](g, pose)[_AXIS[axis]])


@pytest.mark.parametrize("axes", [("x", "y"), ("psi", "theta"), ("z", "phi"), ("theta", "x")])
def test_grid_equals_pose_by_pose(geometry: gp.Geometry, axes: tuple[str, str]) -> None:
    """Every quantity of the registry, on a small grid about a seeded
    off-nominal base pose, equals the single-pose functions."""
    base = random_coordinates(1, 21, geometry)[0]
    span = {"x": 0.05, "y": 0.05, "z": 0.03, "psi": 0.4, "theta": 0.3, "phi": 0.4}
    ranges = [(base[gp.analysis.COORDINATES.index(a)] - span[a],
               base[gp.analysis.COORDINATES.index(a)] + span[a]) for a in axes]
    for name in an.QUANTITIES:
        a = an.atlas(geometry, name, axes, ranges, n=(3, 4), base=base)
        assert a.values.shape == (3, 4)
        for i, j in [(0, 0), (2, 3), (1, 2)]:
            c = base.copy()
            c[gp.analysis.COORDINATES.index(axes[0])] = a.grid[0][i]
            c[gp.analysis.COORDINATES.index(axes[1])] = a.grid[1][j]
            expected = _per_pose(geometry, name, gp.pose_from_coordinates(c))
            assert a.values[i, j] == pytest.approx(expected, rel=1e-10), (name, i, j)


def test_atlas_base_pose_and_explicit_grid(geometry: gp.Geometry) -> None:
    pose = gp.report_pose(1.0, -2.0, 49.0, 10.0, 5.0, -3.0)
    a = an.atlas(geometry, "K_zz", "x,psi", grid=([0.0, 0.01], [0.1, 0.2, 0.3]), base=pose)
    np.testing.assert_allclose(a.base, gp.pose_to_coordinates(pose))
    c = gp.pose_to_coordinates(pose)
    c[0], c[3] = 0.01, 0.3
    assert a.values[1, 2] == pytest.approx(an.stiffness(geometry,
                                                        gp.pose_from_coordinates(c))[2, 2])
    assert a.values.flags.writeable is False
    assert a.report_grid()[1] == pytest.approx(np.degrees([0.1, 0.2, 0.3]))


def test_base_pose_rotation_and_the_theta_zero_ambiguity(geometry: gp.Geometry) -> None:
    """A yawed base pose: positions swept from it keep its rotation; an angle
    swept from it is refused at θ = 0 (only ψ + φ is defined there), and
    works from coordinates."""
    yawed = gp.report_pose(1.0, -2.0, 50.99, 50.0)
    a = an.atlas(geometry, "K_xx", "x,y", grid=([0.0, 0.02], [-0.01]), base=yawed)
    moved = pin.SE3(yawed.rotation, np.array([0.02, -0.01, 0.5099]))
    assert a.values[1, 0] == pytest.approx(an.stiffness(geometry, moved)[0, 0], rel=1e-12)
    with pytest.raises(ConfigurationError, match="ψ ± φ"):
        an.atlas(geometry, "K_xx", "x,theta", grid=([0.0], [0.3]), base=yawed)
    c = np.array([0.01, -0.02, 0.5099, np.radians(50.0), 0.0, 0.0])
    b = an.atlas(geometry, "K_xx", "x,theta", grid=([0.0], [0.3]), base=c)
    c[0], c[4] = 0.0, 0.3
    assert b.values[0, 0] == pytest.approx(
        an.stiffness(geometry, gp.pose_from_coordinates(c))[0, 0], rel=1e-12)
    # Off θ = 0 a pose is unambiguous and sweeps ψ from its own angles.
    tilted = gp.report_pose(0.0, 0.0, 50.99, 30.0, 10.0, -20.0)
    t = an.atlas(geometry, "v_x", "psi,y", grid=([np.radians(40.0)], [0.0]), base=tilted)
    assert t.values[0, 0] == pytest.approx(an.max_cartesian_velocity(
        geometry, gp.report_pose(0.0, 0.0, 50.99, 40.0, 10.0, -20.0))[0], rel=1e-9)


def test_extrema_ignore_nan_and_keep_infinities() -> None:
    q = an.quantity("v_x")
    grid = (np.array([0.0, 1.0]), np.array([0.0, 1.0, 2.0]))
    values = np.array([[np.nan, 2.0, np.inf], [1.0, np.nan, 1.0]])
    a = an.Atlas(q, ("x", "y"), grid, values, np.ones((2, 3), bool), np.zeros(6), "test")
    assert a.maximum().index == (0, 2) and a.maximum().value == np.inf
    assert a.minimum().index == (1, 0)  # the tie at 1.0 goes to the first in scan order
    with pytest.raises(ConfigurationError, match="only NaN"):
        an.Atlas(q, ("x", "y"), grid, np.full((2, 3), np.nan), np.ones((2, 3), bool),
                 np.zeros(6), "test").minimum()


def test_reachable_marks_the_leg_strokes(geometry: gp.Geometry) -> None:
    """Fig. 5.4 sweeps ±30 cm, beyond the strokes: the atlas still maps it
    and marks which poses the legs reach (checked by IK)."""
    a = an.atlas(geometry, "manipulability", "x,y", ((-0.3, 0.3), (-0.3, 0.3)), n=9)
    assert 0 < a.reachable.sum() < a.reachable.size
    for i, j in itertools.product(range(9), range(9)):
        c = a.base.copy()
        c[0], c[1] = a.grid[0][i], a.grid[1][j]
        rho = gp.inverse_kinematics(geometry, gp.pose_from_coordinates(c))
        lo, hi = geometry.stroke
        assert a.reachable[i, j] == bool(((rho >= lo) & (rho <= hi)).all())


def test_reachable_excludes_the_mirror_poses_below_the_base(geometry: gp.Geometry) -> None:
    """Sweeping z through the base plane: below it, the mirror poses have
    their lengths within the strokes, but the platform cannot be there."""
    a = an.atlas(geometry, "K_zz", "x,z", ((-0.08, 0.08), (-0.6, 0.6)), n=(5, 61))
    lo, hi = geometry.stroke
    in_stroke = np.empty(a.values.shape, dtype=bool)
    for i, j in itertools.product(range(5), range(61)):
        c = a.base.copy()
        c[0], c[2] = a.grid[0][i], a.grid[1][j]
        rho = gp.inverse_kinematics(geometry, gp.pose_from_coordinates(c))
        in_stroke[i, j] = bool(((rho >= lo) & (rho <= hi)).all())
    z = a.grid[1]
    below = z < 0.0357  # the platform joints, 3.57 cm below C, under the base
    assert in_stroke[:, below].sum() == 61  # z = -56 ... -32 cm, the mirrors of 38 ... 60 cm
    assert not a.reachable[:, below].any()
    np.testing.assert_array_equal(a.reachable[:, ~below], in_stroke[:, ~below])
    assert a.reachable.sum() == 56  # z = 38 ... 60 cm


@pytest.mark.parametrize(("name", "axes", "ranges"), [
    ("F_z", "x,y", XY8),
    ("condition", "psi,theta", ((-1.5, 1.5), (-0.5, 0.5))),
    ("C_rz", "z,phi", ((0.2, 0.7), (-1.5, 1.5))),
    ("manipulability", "theta,x", ((-0.6, 0.6), (-0.3, 0.3))),
])
def test_atlas_in_chunks_is_bit_identical_and_bounded(geometry: gp.Geometry,
                                                      monkeypatch: pytest.MonkeyPatch,
                                                      name: str, axes: str,
                                                      ranges: tuple) -> None:
    import tracemalloc

    module = importlib.import_module("gauche_pin.analysis.atlas")  # an.atlas is the function
    monkeypatch.setattr(module, "CHUNK", 10**9)
    whole = an.atlas(geometry, name, axes, ranges, n=(41, 37))
    for chunk in (7, 1000, 1516):  # 1517 = 41·37 - 1516: a last chunk of one pose
        monkeypatch.setattr(module, "CHUNK", chunk)
        part = an.atlas(geometry, name, axes, ranges, n=(41, 37))
        assert part.values.tobytes() == whole.values.tobytes(), chunk
        np.testing.assert_array_equal(part.reachable, whole.reachable)
    monkeypatch.setattr(module, "CHUNK", 4096)
    tracemalloc.start()
    try:
        big = an.atlas(geometry, name, axes, ranges, n=300)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    # 90 000 poses: 0.8 MB of values and one chunk's work, within the
    # estimate; in one batch they took 120 MB.
    assert peak < atlas_memory((300, 300)) < 12e6
    assert big.values.shape == (300, 300)


def test_an_atlas_too_large_is_refused_before_the_work(geometry: gp.Geometry,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    import tracemalloc

    tracemalloc.start()
    try:
        with pytest.raises(gp.errors.MemoryLimitError) as info:
            an.atlas(geometry, "F_z", "x,y", XY8, n=5000, max_memory=4e8)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    err = info.value
    assert isinstance(err, MemoryError)
    assert err.estimate == atlas_memory((5000, 5000)) == 5000 ** 2 * 25 + 4096 * 2048
    assert str(err) == ("an atlas of 5000 × 5000 poses needs about 633 MB of memory, above the "
                        "limit of 400 MB (max_memory); use fewer points")
    assert peak < 1e6  # nothing allocated
    # By default the limit is a share of the available memory.
    module = importlib.import_module("gauche_pin.analysis.atlas")
    monkeypatch.setattr(module, "memory_limit", lambda: (5e8, "half the available memory"))
    with pytest.raises(gp.errors.MemoryLimitError, match=r"limit of 500 MB \(half the avail"):
        an.atlas(geometry, "F_z", "x,y", XY8, n=5000)
    limit, source = memory_limit()
    assert 0 < limit < float("inf") and "available" in source


def test_extremum_ties_go_to_the_first_point_of_an_x_ascending_scan(
        geometry: gp.Geometry) -> None:
    """ω_z is mirror-symmetric in x: its maximum ties between x = ±0.421 cm
    and goes to −0.421 (the report's choice)."""
    a = an.atlas(geometry, "omega_z", "x,y", XY8, n=20)
    i, j = a.maximum().index
    assert a.values[i, j] == pytest.approx(a.values[19 - i, j], rel=1e-12)
    assert a.grid[0][i] < 0


def test_atlas_bad_input(geometry: gp.Geometry) -> None:
    with pytest.raises(ConfigurationError, match="at least 1 point"):
        an.atlas(geometry, "K_xx", "x,y", XY8, n=0)
    with pytest.raises(ConfigurationError, match="at least 1 point"):
        an.atlas(geometry, "K_xx", "x,y", XY8, n=(20, 0))
    with pytest.raises(ConfigurationError, match="at least 1 point"):
        an.atlas(geometry, "K_xx", "x,y", grid=([0.0], []))
    with pytest.raises(NonFiniteError):
        an.atlas(geometry, "K_xx", "x,y", ((np.nan, 0.08), (-0.08, 0.08)))
    with pytest.raises(NonFiniteError):
        an.atlas(geometry, "K_xx", "x,y", grid=([0.0, np.inf], [0.0]))
    with pytest.raises(ConfigurationError, match="unknown quantity 'K_xy'"):
        an.atlas(geometry, "K_xy", "x,y", XY8)
    with pytest.raises(ConfigurationError, match="unknown coordinate 'w'"):
        an.atlas(geometry, "K_xx", "x,w", XY8)
    with pytest.raises(ConfigurationError, match="must differ"):
        an.atlas(geometry, "K_xx", "x,x", XY8)
    with pytest.raises(ConfigurationError, match="two coordinates"):
        an.atlas(geometry, "K_xx", ("x",), XY8)
    with pytest.raises(InputShapeError):
        an.atlas(geometry, "K_xx", "x,y", ((0.0, 1.0, 2.0), (0.0, 1.0, 2.0)))
    with pytest.raises(ConfigurationError, match="leg_speed = 0 m/s must be > 0"):
        an.atlas(geometry, "v_x", "x,y", XY8, leg_speed=0.0)
    with pytest.raises(NonFiniteError):
        an.atlas(geometry, "v_x", "x,y", XY8, base=[0, 0, np.nan, 0, 0, 0])
    with pytest.raises(InputShapeError):
        an.atlas(geometry, "K_xx", "x,y", (("a", 1), (0, 1)))
    with pytest.raises(InputShapeError):
        an.atlas(geometry, "K_xx", "x,y", grid=5)
    with pytest.raises(ConfigurationError, match="two coordinate names"):
        an.atlas(geometry, "K_xx", 5, XY8)
    with pytest.raises(ConfigurationError, match="must be an integer"):
        an.atlas(geometry, "K_xx", "x,y", XY8, n=2.0)
    # The typed errors are also the builtins a caller would catch.
    with pytest.raises(ValueError):
        an.atlas(geometry, "nope", "x,y", XY8)


# -- plots ------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["surface", "heatmap"])
def test_plot_atlas_writes_a_png(geometry: gp.Geometry, tmp_path: object, kind: str) -> None:
    a = an.atlas(geometry, "F_z", "x,y", ((-0.3, 0.3), (-0.3, 0.3)), n=12)
    path = an.plot_atlas(a, tmp_path / "sub" / f"{kind}.png", kind=kind)  # type: ignore[operator]
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    with pytest.raises(ConfigurationError, match="unknown plot kind"):
        an.plot_atlas(a, path, kind="pie")


def test_rounded_atlas_values() -> None:
    """8 significant digits, correctly rounded; noise about zero (below 1e-10
    of the largest |value|) becomes 0; NaN and ±∞ stay."""
    v = np.array([[1.234567849, 1.234567851, -3e-20], [np.nan, np.inf, 2.0]])
    np.testing.assert_array_equal(round_values(v),
                                  [[1.2345678, 1.2345679, 0.0], [np.nan, np.inf, 2.0]])
    assert round_values(v, digits=3)[0, 0] == 1.23
    assert round_values(v, floor=0.0)[0, 2] == -3e-20
    for bad in ({"digits": 0}, {"digits": 2.0}, {"floor": 1.0}):
        with pytest.raises(ConfigurationError):
            round_values(v, **bad)  # type: ignore[arg-type]


@pytest.mark.parametrize(("number", "kind", "mirror"), [
    ("2.9", "heatmap", (slice(None, None, -1), slice(None))),  # F_x(−x, y) = F_x(x, y)
    ("5.5", "surface", (slice(None, None, -1), slice(None, None, -1))),  # (x, ψ) → (−x, −ψ)
])
def test_figures_do_not_depend_on_the_last_bits(geometry: gp.Geometry, tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch, number: str,
                                                 kind: str, mirror: tuple[slice, slice]) -> None:
    """The two figures that changed from machine to machine. Their atlas
    read in its mirror image is the same field with other last bits (as
    another CPU or BLAS computes it): drawn, it gives the same PNG bytes, with
    no metadata. Drawn unrounded, the last bits show: the 110 N label of
    Fig. 2.9 jumps to the mirror-image branch of its contour (a tie broken
    by rounding noise), and Fig. 5.5's minimum marker moves between the
    exact zeros of its singular poses."""
    a = an.report_figure(number).compute(geometry)
    big = np.abs(a.values).max()
    mirrored = a.values[mirror].copy()
    # On a singular pose the value is pure noise (0 or about 1e-20 cm³):
    # another machine puts its zeros elsewhere among those poses.
    noise = np.abs(mirrored) < 1e-12 * big
    mirrored[noise] = np.roll(mirrored[noise], 1)
    assert np.abs(mirrored - a.values).max() < 1e-14 * big
    assert (mirrored != a.values).sum() > 100
    atlases = (a, dataclasses.replace(a, values=mirrored))

    def draw(tag: str) -> list[bytes]:
        return [an.plot_atlas(x, tmp_path / f"{tag}{k}.png", kind=kind, dpi=60).read_bytes()
                for k, x in enumerate(atlases)]

    rounded = draw("rounded")
    assert rounded[0] == rounded[1]
    assert b"Software" not in rounded[0] and b"Matplotlib" not in rounded[0]
    monkeypatch.setattr(an.Atlas, "rounded", lambda self, *args, **kw: self)
    raw = draw("raw")
    assert raw[0] != raw[1]


def test_report_figures_cover_the_reports_atlases(geometry: gp.Geometry) -> None:
    numbers = {f.number for f in an.REPORT_FIGURES}
    expected = {f"2.{i}" for i in range(3, 13)} | {f"4.{i}" for i in range(1, 8)} | {
        f"5.{i}" for i in range(4, 10)}
    assert numbers == expected
    f = an.report_figure("4.5")
    assert f.quantity == "v_x" and f.n == 20
    assert f.compute(geometry).maximum().value == pytest.approx(0.136364, rel=1e-5)
    with pytest.raises(ConfigurationError, match="no atlas figure"):
        an.report_figure("9.9")
    # Fig. 5.9's peak just before the z = 0 singularity (legs at 30° to the
    # base, §5.4): the largest manipulability is at low z, not at nominal.
    m = an.report_figure("5.9").compute(geometry)
    assert m.maximum().coordinates[1] < 0.25
    assert m.maximum().value > 3 * an.manipulability(geometry, geometry.nominal_pose)


def test_every_default_limit_is_the_geometrys_own(geometry: gp.Geometry) -> None:
    """The analysis reads the legs' hardware from the geometry (one home for
    k, the speed and force limits and the ADC count): a platform with k =
    5e4 N/m is 5/8 as stiff, and its atlases say so too."""
    soft = geometry.with_legs(damper_stiffness=5e4, max_speed=0.01, sensor_range=150.0,
                              force_bits=14)
    pose = gp.report_pose(2, -3, 50, 10, 5, -5)
    np.testing.assert_allclose(an.stiffness(soft, pose), 5 / 8 * an.stiffness(geometry, pose),
                               rtol=1e-14)
    np.testing.assert_allclose(an.compliance(soft, pose), 8 / 5 * an.compliance(geometry, pose),
                               rtol=1e-12)
    np.testing.assert_allclose(an.stiffness_modes(soft, pose).values,
                               5 / 8 * an.stiffness_modes(geometry, pose).values, rtol=1e-12)
    np.testing.assert_allclose(an.max_cartesian_velocity(soft, pose),
                               0.5 * an.max_cartesian_velocity(geometry, pose), rtol=1e-14)
    np.testing.assert_allclose(an.max_load(soft, pose), 0.5 * an.max_load(geometry, pose),
                               rtol=1e-14)
    # 150 N over 14 bits: one count is 2·150/16384 N, an eighth of 2·300/4096.
    np.testing.assert_allclose(an.force_error(soft, pose), an.force_error(geometry, pose) / 8,
                               rtol=1e-14)
    ranges = ((-0.02, 0.02), (-0.02, 0.02))
    for name, ratio in (("K_xx", 5 / 8), ("v_x", 0.5), ("F_z", 0.5), ("dF_z", 1 / 8)):
        a = an.atlas(soft, name, ("x", "y"), ranges, n=3).values
        b = an.atlas(geometry, name, ("x", "y"), ranges, n=3).values
        np.testing.assert_allclose(a, ratio * b, rtol=1e-12, err_msg=name)
    # Given explicitly, a limit overrides the geometry's.
    np.testing.assert_allclose(an.stiffness(soft, pose, k=8e4), an.stiffness(geometry, pose),
                               rtol=1e-14)
