"""The singular configurations of RR-1003 §5.4, re-created from geometry.

The report prints, for each singular case of chapter 5, the inverse
Jacobian J⁻¹ (moments in cm) and the eigenvector of its zero eigenvalue,
but neither the geometry nor the pose. Both were back-solved from the
printed matrices (the moments m_i = (A_i − C) × n_i are linear in C once
the base joints are known; the platform joints are where the leg pairs
meet; the rotation is a Kabsch fit):

* the **Fichter** singularity (§5.4.1.2) is the main gauche itself at
  ψ = 90° (docs/conventions.md), with the printed rows in leg order
  5, 6, 4, 3, 1, 2;
* the **60°-regular SSM** (§5.4.1.1) is not the main gauche (its
  n_z = 0.989813): a regular layout whose radial legs all meet one point at
  zero Euler angles;
* the **TSSM** cases (§5.4.2) use the §3.2.3 base joints *as printed* and
  the **MSSM** cases (§5.4.3) the base (±9.7, 9.1), (0, −13.3) cm; both
  platforms are the same isosceles triangle (0, 7.3), (±4.822, −5.480) cm.
  Its angle, asin(4.822/7.3) = 41.3°, differs from the base's, so the
  one-angle families :func:`~gauche_pin.families.tssm` and
  :func:`~gauche_pin.families.mssm` (eqs 5.7-5.14) cannot re-create them;
  they are built with :class:`~gauche_pin.Geometry` directly, legs in the
  printed row order;
* the poses come out with round angles ((47°, 48°, 0°) for 3c, ψ = φ = −140°
  and θ = 90° for the two TSSM 5a, (40°, 40°, 40°) for the three roots of
  the MSSM 5a cubic); each is refined (:func:`refine_pose`) until its
  defining condition holds exactly.

Each :class:`ReportCase` holds the geometry, the exact pose, the report's
type and printed data; :mod:`.reproduction` compares them with
:func:`~gauche_pin.analysis.singularity.classify` and
:func:`~gauche_pin.analysis.singularity.null_twists`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable

import numpy as np
from scipy.optimize import least_squares

from ..errors import ConvergenceError
from ..families import main_gauche, regular
from ..geometry import Geometry
from ..kinematics import inverse_jacobian, leg_state
from ..poses import pose_from_coordinates
from ..spec import MAIN_GAUCHE_LEGS
from .singularity import characteristic_length

__all__ = [
    "MSSM_BASE",
    "PLATFORM_TRIANGLE",
    "ReportCase",
    "det_jinv",
    "printed_matrix",
    "refine_pose",
    "report_cases",
    "report_coordinates",
    "report_mssm",
    "report_tssm",
]

CM = 1e-2
_S = 4.822 / 7.3
_R_TRI = 7.3 * CM
PLATFORM_TRIANGLE = np.array(
    [[0.0, _R_TRI, 0.0]] + [[_R_TRI * _S, -_R_TRI * math.sqrt(1 - _S**2), 0.0]] * 2
    + [[-_R_TRI * _S, -_R_TRI * math.sqrt(1 - _S**2), 0.0]] * 2 + [[0.0, _R_TRI, 0.0]])
"""The §5.4.2-5.4.3 platform joints [m], platform frame, printed row order."""

MSSM_BASE = np.array([[9.7, 9.1, 0.0]] * 2 + [[0.0, -13.3, 0.0]] * 2
                     + [[-9.7, 9.1, 0.0]] * 2) * CM
"""The §5.4.3 MSSM base joints [m], printed row order."""

Residual = Callable[[Geometry, np.ndarray], np.ndarray]


def report_coordinates(x_cm: float, y_cm: float, z_cm: float, psi: float, theta: float,
                       phi: float) -> np.ndarray:
    """(x, y, z [m], ψ, θ, φ [rad]) from the report's cm and degrees."""
    return np.array([x_cm * CM, y_cm * CM, z_cm * CM, *np.radians([psi, theta, phi])])


def _report_geometry(base: np.ndarray, name: str) -> Geometry:
    return Geometry(base, PLATFORM_TRIANGLE,
                    pose_from_coordinates(report_coordinates(0, 0, 30, 0, 0, 0)),
                    legs=MAIN_GAUCHE_LEGS.replace(stroke=(0.05, 1.0)), name=name)


@functools.cache
def report_tssm() -> Geometry:
    """The §5.4.2 TSSM: the §3.2.3 base as printed, the triangle platform."""
    return _report_geometry(main_gauche(as_printed=True).base_points, "report TSSM")


@functools.cache
def report_mssm() -> Geometry:
    """The §5.4.3 MSSM: base (±9.7, 9.1), (0, −13.3) cm, the triangle platform."""
    return _report_geometry(MSSM_BASE, "report MSSM")


def printed_matrix(rows: str) -> np.ndarray:
    """A J⁻¹ printed with moments in cm, as lines in SI (moments in m)."""
    J = np.array([[float(x) for x in r.split()] for r in rows.strip().splitlines()])
    J[:, 3:] *= CM
    return J


def refine_pose(geometry: Geometry, start: np.ndarray, free: list[int], residual: Residual,
                tol: float = 1e-13) -> np.ndarray:
    """The coordinates nearest ``start`` where ``residual`` vanishes, moving
    only the ``free`` ones: Levenberg-Marquardt
    (:func:`scipy.optimize.least_squares`) to round-off.

    Raises:
        ConvergenceError: the residual [its units] did not fall below ``tol``.
    """
    c0 = np.array(start, dtype=float)

    def at(x: np.ndarray) -> np.ndarray:
        c = c0.copy()
        c[free] = x
        return c

    fit = least_squares(lambda x: residual(geometry, at(x)), c0[free], method="lm",
                        xtol=1e-15, ftol=1e-15, gtol=1e-15)
    c = at(fit.x)
    worst = float(np.abs(residual(geometry, c)).max())
    if not worst < tol:
        raise ConvergenceError(f"refine_pose: residual {worst:.3g} after {fit.nfev} "
                               f"evaluations, tolerance {tol:g}")
    return c


def world_legs(geometry: Geometry, c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, n), each (6, 3): base joints, platform joints [m] and leg unit
    vectors in the base frame at coordinates ``c``."""
    legs = leg_state(geometry, pose_from_coordinates(c))
    return legs.base_points, legs.platform_points, legs.unit_vectors


def _in_plane(X: np.ndarray, Y: np.ndarray, n1: np.ndarray, n2: np.ndarray) -> float:
    """Signed volume: zero iff X lies in the plane through Y spanned by n1, n2."""
    return float(np.linalg.det(np.array([X - Y, n1, n2])))


def _through(X: np.ndarray, A: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Zero iff the line (A, n) passes through X."""
    return np.cross(X - A, n)


def det_jinv(geometry: Geometry, c: np.ndarray) -> np.ndarray:
    """(1,) det J⁻¹ with the moment columns over the platform radius."""
    J = inverse_jacobian(geometry, pose_from_coordinates(c))
    J[:, 3:] /= characteristic_length(geometry)
    return np.array([np.linalg.det(J)])


def _res_3c(g: Geometry, c: np.ndarray) -> np.ndarray:
    A, B, n = world_legs(g, c)
    return np.concatenate([_through(B[0], A[1], n[1]), _through(B[0], A[3], n[3])])


def _res_4d(g: Geometry, c: np.ndarray) -> np.ndarray:
    A, B, n = world_legs(g, c)
    return np.concatenate([_through(B[1], A[3], n[3]), [_in_plane(B[1], B[0], n[0], n[5])]])


def _res_4b(g: Geometry, c: np.ndarray) -> np.ndarray:
    _A, B, n = world_legs(g, c)
    return np.array([_in_plane(B[1], B[0], n[0], n[5]), _in_plane(B[0], B[1], n[1], n[2])])


@dataclasses.dataclass(frozen=True)
class ReportCase:
    """One singular configuration of §5.4.

    Attributes:
        key: a short name (``"tssm_3c"``).
        section: the report's section.
        title: what the report says it is.
        report_type: the report's Grassmann type.
        geometry: the platform.
        coordinates: (6,) the exact singular pose (x, y, z [m], ψ, θ, φ [rad]).
        printed: (6, 6) the printed J⁻¹ (SI moments), or None.
        eigenvector: the printed null vector (v [cm], ω), or None.
        report_pitch: the pitch the report gives [m/rad], or None.
        report_lead: the lead per turn the report gives, 2π·|pitch| [m], or None.
        search: classify the smallest dependent family of legs (True) or the
            span of ``legs`` (False), as the report's reading requires.
        legs: the legs (0-based) whose lines the report classifies.
        printed_order: our leg of each printed row, or None when the printed
            matrix is of another pose (then only its own type is compared).
        null_twists: how many independent null twists the report finds.
        note: what the re-creation found beyond the report.
    """

    key: str
    section: str
    title: str
    report_type: str
    geometry: Geometry
    coordinates: np.ndarray
    printed: np.ndarray | None = None
    eigenvector: np.ndarray | None = None
    report_pitch: float | None = None
    report_lead: float | None = None
    search: bool = True
    legs: tuple[int, ...] = (0, 1, 2, 3, 4, 5)
    printed_order: tuple[int, ...] | None = (0, 1, 2, 3, 4, 5)
    null_twists: int = 1
    note: str = ""


@functools.cache
def report_cases() -> tuple[ReportCase, ...]:
    """Every singular case of §5.4 the report prints, re-created."""
    mg = main_gauche()
    tssm, mssm = report_tssm(), report_mssm()
    z0_cm = float(mg.nominal_pose.translation[2]) / CM
    cases = [
        ReportCase(
            "fichter", "§5.4.1.2", "Fichter: ψ = ±90°, a screw of lead 12.67 cm", "5a", mg,
            report_coordinates(0, 0, z0_cm, 90, 0, 0), printed_matrix("""
                0.27205 -0.23095 0.93416 -8.13129 -1.95395 1.88497
                0.05016 -0.24690 0.96774 -3.78463 6.88545 1.95282
                0.18873 0.1669 0.96774 -4.07043 -6.72022 1.95282
                0.06399 0.35108 0.93416 5.75767 -6.06504 1.88505
                -0.33604 -0.12013 0.93416 2.37362 8.01899 1.88505
                -0.23889 0.08000 0.96774 7.85509 -0.16522 1.95275"""),
            np.array([0.5e-4, 0.00076, 2.92129, -0.2e-4, 0.2e-4, -1.4477]),
            report_lead=12.67 * CM, printed_order=(4, 5, 3, 2, 0, 1),
            note="the main gauche itself; the printed rows are legs 5, 6, 4, 3, 1, 2"),
        ReportCase(
            "ssm_regular", "§5.4.1.1", "60°-regular SSM at zero angles: three zero "
            "eigenvalues", "3c", regular(0.15, 0.0627, 0.45),
            report_coordinates(0, 0, 45, 0, 0, 0), printed_matrix("""
                -0.096909 -0.104299 0.989813 4.544301 -4.222314 0.
                -0.142371 0. 0.989813 0. -6.203114 0.
                -0.096909 0.104299 0.989813 -4.544301 -4.222314 0.
                0.096909 0.104299 0.989813 -4.544301 4.222314 0.
                0.142371 0. 0.989813 0. 6.203114 0.
                0.096909 -0.104299 0.989813 4.544301 4.222314 0."""),
            report_pitch=0.0, null_twists=3, printed_order=None,
            note="a regular layout R = 15, r = 6.27 cm (not the main gauche: its printed "
                 "n_z = 0.989813); the printed matrix is at another height"),
        ReportCase(
            "tssm_3c", "§5.4.2.1", "TSSM: four legs through one platform joint", "3c", tssm,
            refine_pose(tssm, report_coordinates(-6.53, 6.09, 17.33, 47, 48, 0), [0, 1, 2, 3],
                        _res_3c), printed_matrix("""
                -0.65643 0.01065 0.75431 2.45506 -0.86643 2.14875
                -0.69861 0.16865 0.69534 1.39998 -1.30628 1.72339
                -0.14616 0.82601 0.54438 3.92255 -2.65503 5.08174
                -0.21696 0.68514 0.69535 -1.40082 1.30542 -1.72333
                0.37734 -0.25751 0.88955 -6.41078 -0.99739 2.43067
                -0.01768 0.01412 0.99974 3.25389 3.47558 0.00846"""),
            note="legs 1, 2, 4, 6 (the report's 1, 2, 3, 5) meet at the joint B1"),
        ReportCase(
            "tssm_4d", "§5.4.2.2", "TSSM: degenerate congruence (lines in a plane or "
            "through a point of it)", "4d", tssm,
            refine_pose(tssm, report_coordinates(9.1512, -5.9845, 22.5253, -150, 90, 110),
                        [0, 1, 2], _res_4d), printed_matrix("""
                0.22663 -0.48986 0.84183 1.6643 -5.56691 -3.68745
                -0.20829 -0.36494 0.90743 0.74923 1.41704 0.74186
                0.10548 0.17805 0.97835 -2.8531 3.642 -0.35517
                0.2962 0.17101 0.93969 -2.74036 4.74645 0.7e-05
                0.55684 -0.46167 0.69050 -3.57399 2.58663 4.61163
                0.73056 -0.34344 0.59020 1.16682 -5.33022 -4.54599""")),
        ReportCase(
            "tssm_4b", "§5.4.2.3", "TSSM: hyperbolic congruence (five legs meet two skew "
            "lines)", "4b", tssm,
            refine_pose(tssm, report_coordinates(3.158, -3.7098, 10.0, 120, 30, 180), [0, 1],
                        _res_4b), printed_matrix("""
                -0.09198 -0.83179 0.54741 -1.30567 -2.66135 -4.2633
                -0.51028 -0.6393 0.57525 -2.01549 -0.42070 -2.25542
                -0.11747 0.20887 0.97086 -6.93076 1.3281 -1.12433
                -0.02152 0.65651 0.75401 -0.43979 4.85835 -4.24268
                0.55725 -0.34438 0.75556 2.30582 6.45448 1.24133
                0.84607 -0.44529 0.29305 -0.69898 -4.69262 -5.1124"""),
            np.array([0.70946, -1.60728, -3.40157, -0.40208, 0.45204, -0.29753]),
            search=False, legs=(0, 1, 2, 3, 5),
            note="more degenerate than the report says: its construction puts B3 in the "
                 "plane of legs 1-2 and B1 in that of legs 3-4, so four legs already form "
                 "two flat pencils (3a); the five legs span the 4b"),
        ReportCase(
            "tssm_5a_1", "§5.4.2.4", "TSSM: general complex, ψ = φ", "5a", tssm,
            refine_pose(tssm, report_coordinates(0.0, 0.0, 18.138, -140.0, 36.0, -140.0), [2],
                        det_jinv),
            eigenvector=np.array([-1.28001, -4.98167, -5.17541, -0.29749, -0.59561, 1.50776])),
        ReportCase(
            "tssm_5a_2", "§5.4.2.4", "TSSM: general complex, θ = 90°", "5a", tssm,
            refine_pose(tssm, report_coordinates(0.0, 3.0, 20.0999, 8.0, 90.0, 24.0), [2],
                        det_jinv),
            eigenvector=np.array([-0.59144, 1.76645, 0.62267, -0.36349, 0.09032, -0.02634])),
        ReportCase(
            "mssm_5b_hunt", "§5.4.3.1", "MSSM, Hunt: special complex, every leg meets one "
            "line; a rotation about it", "5b", mssm,
            report_coordinates(0, 0, 30, 180, math.degrees(math.atan2(30.0, 9.1)), 180),
            printed_matrix("""
                -0.37405 -0.26920 0.88748 0.2e-04 2.613 0.79262
                -0.13130 -0.28776 0.94866 -0.1e-04 -5.26306 -1.59647
                0.12876 0.31266 0.94110 -3.13705 -3.86268 1.7125
                -0.12876 0.31266 0.94110 -3.13705 3.86268 -1.7125
                0.13130 -0.28776 0.94866 -0.1e-04 5.26306 1.59647
                0.37405 -0.26920 0.88748 0.2e-04 -2.613 -0.79262"""),
            report_pitch=0.0, search=False,
            note="the platform plane holds two base joints (θ = atan(30/9.1)), so four legs "
                 "also lie in one plane (3d)"),
    ]
    for k, (z_cm, column) in enumerate((
            (9.4119, [0.40485, -1.21058, -1.74704, 0.27615, -0.09885, 0.18663]),
            (-21.2176, [-2.22339, -6.24412, 4.12326, 0.24812, 0.74205, 1.6725]),
            (1.2056, [0.64531, 0.14517, 1.99242, 0.15618, -0.18961, -0.13662]))):
        cases.append(ReportCase(
            f"mssm_5a_{k + 1}", "§5.4.3.2", f"MSSM at (40°, 40°, 40°), root {k + 1} of the "
            "cubic in z0: general complex", "5a", mssm,
            refine_pose(mssm, report_coordinates(0, 0, z_cm, 40, 40, 40), [2], det_jinv),
            eigenvector=np.array(column)))
    for c in cases:
        c.coordinates.setflags(write=False)
    return tuple(cases)
