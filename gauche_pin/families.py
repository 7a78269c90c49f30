"""Constructors for the main gauche and the report's platform families.

* :func:`main_gauche` -- the INRIA "main gauche" (RR-1003 §3.2.3), in the
  reconciled form that reproduces the report's chapter 4-5 figures, or
  literally as printed;
* :func:`ssm` -- symmetric simplified manipulator, from three legs mirrored
  about the y axis;
* :func:`tssm` -- triangular SSM from (R, r, u, v), eqs 5.7-5.14 (§5.1.2);
* :func:`mssm` -- minimal SSM, the TSSM with v = 0 (base joints merged too);
* :func:`regular` -- joints every 60° on two circles (§5.4.1.1).

All lengths are in [m] and angles in [rad].
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from ._checks import as_array, as_scalar
from .errors import GauchePinError, GeometryError
from .geometry import Family, Geometry, mirror_plane
from .spec import MAIN_GAUCHE_LEGS, LegSpec

__all__ = ["main_gauche", "mssm", "regular", "ssm", "tssm"]

CM = 1e-2  # [m] per [cm]

#: §3.2.3 joint table, as printed, in [cm]: x_a, y_a, x_b, y_b (all z = 0).
PRINTED_TABLE_CM = np.array(
    [
        [9.700, 9.100, 3.000, 7.300],
        [12.760, 3.900, 7.822, -1.050],
        [3.000, -13.000, 4.822, -6.248],
        [-3.000, -13.000, -4.822, -6.248],
        [-12.760, 3.900, -7.822, -1.050],
        [-9.700, 9.100, -3.000, 7.300],
    ]
)

#: Height of the platform joint plane below the platform centre C [m]
#: (docs/conventions.md: forced by K_rx = 135151 and K_x,ry = 1472 in §4.2).
MAIN_GAUCHE_JOINT_DEPTH = 3.57 * CM

#: Height of C above the base at the nominal pose [m] (docs/conventions.md).
MAIN_GAUCHE_NOMINAL_HEIGHT = 50.99 * CM

#: Nominal height used by the report's chapter 3 tests (Table 3.1) [m].
CHAPTER3_NOMINAL_HEIGHT = 40.0 * CM

#: Leg stroke assumed for the main gauche [m] (``MAIN_GAUCHE_LEGS.stroke``).
#: The report does not state it; this range holds the whole workspace it
#: uses (x, y ∈ ±8 cm, angles ±15°, z = 40-56 cm) with margin. It is an
#: assumption, documented as such.
MAIN_GAUCHE_STROKE = MAIN_GAUCHE_LEGS.stroke


def _rz(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _level_pose(height: float) -> pin.SE3:
    return pin.SE3(np.eye(3), np.array([0.0, 0.0, height]))


def main_gauche(as_printed: bool = False) -> Geometry:
    """The INRIA main gauche (RR-1003 §3.2.3).

    Args:
        as_printed: if False (default), the reconciled geometry that
            reproduces the report's chapter 4 and 5 figures (see
            docs/conventions.md): the table is made exactly 3-fold symmetric by
            rotating legs 3 and 4 by ±120° (A1/A6 become (±9.758, 9.098) cm
            instead of the printed (±9.700, 9.100)), the platform joints sit
            3.57 cm below C, and the nominal pose is C at z = 50.99 cm. If
            True, the §3.2.3 table literally, with the platform joints in the
            plane of C and the nominal pose at z = 40 cm, the reference pose
            of the report's chapter 3 tests (Table 3.1).

    Returns:
        The geometry, in SI units.
    """
    if as_printed:
        t = PRINTED_TABLE_CM * CM
        A = np.column_stack([t[:, 0], t[:, 1], np.zeros(6)])
        B = np.column_stack([t[:, 2], t[:, 3], np.zeros(6)])
        return Geometry(
            A,
            B,
            _level_pose(CHAPTER3_NOMINAL_HEIGHT),
            legs=MAIN_GAUCHE_LEGS,
            name="main gauche (as printed)",
            family="ssm",
        )
    t = PRINTED_TABLE_CM * CM
    a3 = np.array([t[2, 0], t[2, 1], 0.0])
    a4 = np.array([t[3, 0], t[3, 1], 0.0])
    b3 = np.array([t[2, 2], t[2, 3], -MAIN_GAUCHE_JOINT_DEPTH])
    b4 = np.array([t[3, 2], t[3, 3], -MAIN_GAUCHE_JOINT_DEPTH])
    plus, minus = _rz(2.0 * np.pi / 3.0), _rz(-2.0 * np.pi / 3.0)
    A = np.array([plus @ a3, plus @ a4, a3, a4, minus @ a3, minus @ a4])
    B = np.array([plus @ b3, plus @ b4, b3, b4, minus @ b3, minus @ b4])
    return Geometry(
        A,
        B,
        _level_pose(MAIN_GAUCHE_NOMINAL_HEIGHT),
        legs=MAIN_GAUCHE_LEGS,
        name="main gauche",
        family="ssm",
    )


def _finish(
    A: np.ndarray,
    B: np.ndarray,
    height: float,
    stroke: tuple[float, float] | None,
    legs: LegSpec,
    name: str,
    family: Family,
) -> Geometry:
    h = as_scalar(height, "height")
    if h <= 0.0:
        raise GeometryError(f"nominal height must be > 0 m, got {h:.6g}")
    pose = _level_pose(h)
    if stroke is None:
        d = B + pose.translation - A
        rho = np.linalg.norm(d, axis=1)
        stroke = (0.5 * float(rho.min()), 1.5 * float(rho.max()))
    if not isinstance(legs, LegSpec):
        raise GeometryError(f"legs must be a LegSpec, got {legs!r}")
    try:
        legs = legs.replace(stroke=stroke)
    except GauchePinError as exc:
        raise GeometryError(f"invalid stroke: {exc}") from exc
    return Geometry(A, B, pose, legs=legs, name=name, family=family)


def ssm(
    base_half: Any,
    platform_half: Any,
    height: float,
    *,
    stroke: tuple[float, float] | None = None,
    legs: LegSpec = MAIN_GAUCHE_LEGS,
    name: str = "SSM",
) -> Geometry:
    """Symmetric simplified manipulator: legs 1-3 given, legs 4-6 mirrored.

    Leg 7−i is the mirror image of leg i about the y-z plane (x → −x), the
    numbering of the main gauche table (§3.2.3).

    Args:
        base_half: (3, 2) or (3, 3) base joints of legs 1-3 [m] (z = 0 if 2-D).
        platform_half: (3, 2) or (3, 3) platform joints of legs 1-3, platform
            frame [m].
        height: nominal height of C above the base [m].
        stroke: leg stroke [m]; default 0.5-1.5 times the nominal lengths.
        legs: the legs' hardware (its stroke replaced by ``stroke``).
        name: a label.

    Raises:
        GeometryError: coincident joints (a joint on the symmetry axis
            coincides with its mirror image).
    """
    a = _half(base_half, "base_half")
    b = _half(platform_half, "platform_half")
    mirror = np.array([-1.0, 1.0, 1.0])
    A = np.vstack([a, (a * mirror)[::-1]])
    B = np.vstack([b, (b * mirror)[::-1]])
    return _finish(A, B, height, stroke, legs, name, "ssm")


def _half(value: Any, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 2 and arr.shape == (3, 2):
        arr = np.column_stack([arr, np.zeros(3)])
    return as_array(arr, name, (3, 3))


def _tssm_points(R: float, r: float, u: float, v: float) -> tuple[np.ndarray, np.ndarray]:
    """Joint centres of eqs 5.7-5.14, with the symmetry of §5.1.2 completed."""
    A = R * np.array(
        [
            [-np.sin(u - v), np.cos(u - v), 0.0],  # 5.7, 5.8
            [np.sin(u - v), np.cos(u - v), 0.0],
            [np.sin(u + v), np.cos(u + v), 0.0],  # 5.9, 5.10
            [np.sin(v), -np.cos(v), 0.0],  # 5.11, 5.12
            [-np.sin(v), -np.cos(v), 0.0],
            [-np.sin(u + v), np.cos(u + v), 0.0],
        ]
    )
    b12 = [0.0, r, 0.0]
    b34 = [r * np.sin(u), -r * np.cos(u), 0.0]  # 5.13, 5.14
    b56 = [-r * np.sin(u), -r * np.cos(u), 0.0]
    B = np.array([b12, b12, b34, b34, b56, b56])
    return A, B


def tssm(
    R: float,
    r: float,
    u: float,
    v: float,
    height: float,
    *,
    stroke: tuple[float, float] | None = None,
    legs: LegSpec = MAIN_GAUCHE_LEGS,
    name: str = "TSSM",
) -> Geometry:
    """Triangular SSM from eqs 5.7-5.14 (RR-1003 §5.1.2, Fig. 5.2).

    Base joints lie on a circle of radius R, platform joints on a circle of
    radius r. With the report's numbering (symmetric about the y axis, legs
    1↔2, 3↔6 and 4↔5 mirrored):

    * A1 = R(−sin(u−v), cos(u−v)), A3 = R(sin(u+v), cos(u+v)),
      A4 = R(sin v, −cos v), and their mirror images A2, A6, A5;
    * platform joints merged in pairs: B1 = B2 = (0, r),
      B3 = B4 = r(sin u, −cos u), B5 = B6 = r(−sin u, −cos u).

    Args:
        R: base radius [m].
        r: platform radius [m].
        u: angle u [rad].
        v: angle v [rad]; v = 0 merges base joints too (use :func:`mssm`).
        height: nominal height of C above the base [m].
        stroke: leg stroke [m]; default 0.5-1.5 times the nominal lengths.
        legs: the legs' hardware (its stroke replaced by ``stroke``).
        name: a label.

    Raises:
        GeometryError: non-positive radii, or (u, v) making base joints
            coincide (v = 0, u = v, ...).
    """
    R_, r_, u_, v_ = (as_scalar(x, n) for x, n in ((R, "R"), (r, "r"), (u, "u"), (v, "v")))
    _check_radii(R_, r_)
    A, B = _tssm_points(R_, r_, u_, v_)
    return _finish(A, B, height, stroke, legs, name, "tssm")


def mssm(
    R: float,
    r: float,
    u: float,
    height: float,
    *,
    stroke: tuple[float, float] | None = None,
    legs: LegSpec = MAIN_GAUCHE_LEGS,
    name: str = "MSSM",
) -> Geometry:
    """Minimal SSM: the :func:`tssm` with v = 0 (RR-1003 notation, §5.2).

    Base joints merge in pairs too: A6 = A1 = R(−sin u, cos u),
    A2 = A3 = R(sin u, cos u), A4 = A5 = (0, −R). With u = 60° both triangles
    are equilateral (the octahedral platform).

    Raises:
        GeometryError: non-positive radii or a degenerate u (sin u = 0 or
            cos u = −1 merge more than two joints).
    """
    R_, r_, u_ = (as_scalar(x, n) for x, n in ((R, "R"), (r, "r"), (u, "u")))
    _check_radii(R_, r_)
    A, B = _tssm_points(R_, r_, u_, 0.0)
    return _finish(A, B, height, stroke, legs, name, "mssm")


def regular(
    R: float,
    r: float,
    height: float,
    *,
    base_offset: float = 0.0,
    platform_offset: float = 0.0,
    stroke: tuple[float, float] | None = None,
    legs: LegSpec = MAIN_GAUCHE_LEGS,
    name: str = "regular SSM",
) -> Geometry:
    """Joints spaced regularly every 60° on two circles (RR-1003 §5.4.1.1).

    A_k = R(cos α_k, sin α_k, 0) with α_k = base_offset + (k−1)·60°, and
    B_k = r(cos β_k, sin β_k, 0) with β_k = platform_offset + (k−1)·60°.
    The family is ``"ssm"`` when the layout has a mirror plane (equal offsets
    modulo 60°: radial legs), ``"general"`` otherwise: a uniform twist of the
    legs is chiral.
    With equal offsets every leg is radial and the platform has the
    dimension-4 singularity at zero Euler angles studied in §5.4.1.1 (three
    zero eigenvalues of Jinv wherever C is). Note that two regular hexagons
    are similar planar figures, so this layout is *architecturally* singular:
    away from zero angles one null direction remains. It is a study case,
    not a usable platform.

    Args:
        R: base radius [m].
        r: platform radius [m].
        height: nominal height of C above the base [m].
        base_offset: α_1 [rad].
        platform_offset: β_1 [rad].
    """
    R_, r_ = as_scalar(R, "R"), as_scalar(r, "r")
    _check_radii(R_, r_)
    k = np.arange(6) * (np.pi / 3.0)
    a = as_scalar(base_offset, "base_offset") + k
    b = as_scalar(platform_offset, "platform_offset") + k
    A = R_ * np.column_stack([np.cos(a), np.sin(a), np.zeros(6)])
    B = r_ * np.column_stack([np.cos(b), np.sin(b), np.zeros(6)])
    family: Family = "ssm" if mirror_plane(A, B) is not None else "general"
    return _finish(A, B, height, stroke, legs, name, family)


def _check_radii(R: float, r: float) -> None:
    if R <= 0.0 or r <= 0.0:
        raise GeometryError(f"radii must be > 0 m, got R = {R:.6g}, r = {r:.6g}")

