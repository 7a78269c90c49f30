"""Platform geometry: the joint centres of a six-leg Gough-Stewart platform.

A :class:`Geometry` is an immutable description in SI units. Points are
numbered 1..6 in the report; arrays here are indexed 0..5.

Frames: the base frame is fixed, with z up; the platform frame is attached
to the platform centre C. A pose (:class:`pinocchio.SE3`) maps platform-frame
coordinates to base-frame coordinates: ``B_i = p + R · b_i``.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from ._checks import as_array, frozen_array, split_pose
from .errors import GauchePinError, GeometryError
from .spec import MAIN_GAUCHE_LEGS, LegSpec

__all__ = ["FAMILIES", "Family", "Geometry"]

Family = Literal["general", "ssm", "tssm", "mssm"]
FAMILIES: tuple[str, ...] = ("general", "ssm", "tssm", "mssm")
"""Joint-coincidence families of the report (RR-1003, notation page):

* ``"general"``: any layout where no two legs share both joints;
* ``"ssm"``: symmetric simplified manipulator: a vertical plane through the z
  axis mirrors the legs onto each other, and the joints are distinct (six on
  the base, six on the platform);
* ``"tssm"``: a symmetric platform with its joints merged in pairs (legs
  1-2, 3-4, 5-6), base joints distinct;
* ``"mssm"``: as a TSSM with the base joints merged in pairs too (legs 6-1,
  2-3, 4-5), a triangle-triangle (octahedral) platform.
"""

COINCIDENCE_TOLERANCE = 1e-9
"""Two joints closer than this [m] are considered the same point."""

_PLATFORM_PAIRS = ((0, 1), (2, 3), (4, 5))
_BASE_PAIRS = ((5, 0), (1, 2), (3, 4))


class _ReadOnlyPose:
    """Dataclass field descriptor: stores a pose as read-only arrays and hands
    out a fresh :class:`pinocchio.SE3` copy on every access, so that a
    :class:`Geometry` stays immutable even though ``SE3`` objects are not."""

    def __set_name__(self, owner: type, name: str) -> None:
        self._slot = "_" + name

    def __get__(self, obj: Any, objtype: type | None = None) -> pin.SE3:
        if obj is None:
            raise AttributeError("no default")  # tells dataclasses the field is required
        H = getattr(obj, self._slot)
        return pin.SE3(H[:3, :3].copy(), H[:3, 3].copy())

    def __set__(self, obj: Any, value: Any) -> None:
        p, R = split_pose(value, "nominal_pose")
        H = np.eye(4)
        H[:3, :3] = R
        H[:3, 3] = p
        H.setflags(write=False)
        object.__setattr__(obj, self._slot, H)


@dataclasses.dataclass(frozen=True, eq=False)
class Geometry:
    """Immutable geometry of a six-leg platform, in SI units.

    Attributes:
        base_points: (6, 3) centres A_i of the base joints, base frame [m].
        platform_points: (6, 3) centres B_i of the platform joints, platform
            frame (origin at the platform centre C) [m].
        nominal_pose: the platform's nominal pose (centred, level, nominal
            height) as a :class:`pinocchio.SE3`; each access returns a copy.
        legs: the legs' hardware (:class:`~gauche_pin.spec.LegSpec`): stroke,
            jack speed and force limits, sensor range, ADCs, damper stiffness;
            the same for every leg. :attr:`stroke` and
            :attr:`damper_stiffness` read it.
        name: a label.
        family: joint-coincidence family, one of :data:`FAMILIES`; it is
            checked on construction (and on :func:`dataclasses.replace`).

    ``dataclasses.replace(g, base_points=..., platform_points=...)`` gives a
    new, validated platform, and :meth:`with_legs` one with other leg
    hardware. Arrays are read-only.
    """

    base_points: np.ndarray
    platform_points: np.ndarray
    nominal_pose: pin.SE3 = _ReadOnlyPose()  # type: ignore[assignment]
    legs: LegSpec = MAIN_GAUCHE_LEGS
    name: str = "custom"
    family: Family = "general"
    # Derived arrays for the kinematics kernels (internal, set in __post_init__).
    _nominal_pose: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)
    _At: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)
    _Bt: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)
    _Bh: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)
    _AxH: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)
    _fk_scale: float = dataclasses.field(init=False, repr=False, compare=False)
    _leg_axes: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)
    _leg_axes_sin: float = dataclasses.field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "base_points", frozen_array(self.base_points, "base_points", (6, 3)))
        set_(self, "platform_points",
             frozen_array(self.platform_points, "platform_points", (6, 3)))
        if not isinstance(self.legs, LegSpec):
            raise GeometryError(f"legs must be a LegSpec, got {self.legs!r}")
        if not isinstance(self.name, str):
            raise GeometryError(f"name must be a string, got {self.name!r}")
        if self.family not in FAMILIES:
            raise GeometryError(f"unknown family {self.family!r}; known: {', '.join(FAMILIES)}")
        self._check_coincidences()
        self._check_nominal_pose()
        # Transposed (3, 6) copies used by the kinematics kernels (internal).
        set_(self, "_At", np.ascontiguousarray(self.base_points.T))
        set_(self, "_Bt", np.ascontiguousarray(self.platform_points.T))
        # A length [m] beyond which a forward-kinematics iterate is hopeless:
        # the platform size plus the longest stroke.
        set_(self, "_fk_scale", float(np.abs(self.base_points).max()
                                      + np.abs(self.platform_points).max() + self.stroke[1]))
        # The universal joints' zero directions: the legs' unit vectors u_i at
        # the nominal pose (3, 6), and the sine of the largest angle of one
        # from the vertical (inf if one points down), for the working assembly
        # mode (gauche_pin.kinematics.assembly, which defines it).
        H0 = self._nominal_pose
        d0 = H0[:3, :3] @ self._Bt + (H0[:3, 3:] - self._At)
        axes = np.ascontiguousarray(d0 / np.linalg.norm(d0, axis=0))
        set_(self, "_leg_axes", axes)
        set_(self, "_leg_axes_sin", float(np.sqrt(1.0 - axes[2].min() ** 2))
             if axes[2].min() > 0.0 else float("inf"))
        # Homogeneous platform points (4, 6) and the linear map (18, 12) from
        # the top 3×4 of a pose's homogeneous matrix H to A_i × (H·b_i), the
        # moments about the base origin used by the fast FK (internal).
        set_(self, "_Bh", np.vstack([self._Bt, np.ones(6)]))
        eps = np.zeros((3, 3, 3), dtype=float)
        eps[0, 1, 2] = eps[1, 2, 0] = eps[2, 0, 1] = 1.0
        eps[0, 2, 1] = eps[2, 1, 0] = eps[1, 0, 2] = -1.0
        set_(self, "_AxH", np.ascontiguousarray(
            np.einsum("kjm,ij,ni->kimn", eps, self.base_points, self._Bh).reshape(18, 12)))
        for name in ("_nominal_pose", "_At", "_Bt", "_Bh", "_AxH", "_leg_axes"):
            getattr(self, name).setflags(write=False)

    # -- validation -------------------------------------------------------

    def _check_coincidences(self) -> None:
        A, B = self.base_points, self.platform_points
        dA = np.linalg.norm(A[:, None] - A[None], axis=2)
        dB = np.linalg.norm(B[:, None] - B[None], axis=2)
        same_A = dA < COINCIDENCE_TOLERANCE
        same_B = dB < COINCIDENCE_TOLERANCE
        for i in range(6):
            for j in range(i + 1, 6):
                if same_A[i, j] and same_B[i, j]:
                    raise GeometryError(
                        f"legs {i + 1} and {j + 1} share both joints (A and B): "
                        "they are the same line"
                    )
        fam = self.family
        if fam == "general":
            return
        eye = np.eye(6, dtype=bool)
        expected_B = _pair_mask(_PLATFORM_PAIRS) if fam in ("tssm", "mssm") else eye
        expected_A = _pair_mask(_BASE_PAIRS) if fam == "mssm" else eye
        for label, same, expected in (("base", same_A, expected_A),
                                      ("platform", same_B, expected_B)):
            wrong = np.argwhere(np.triu(same != expected, 1))
            if len(wrong):
                i, j = wrong[0]
                what = "coincide" if same[i, j] else "must coincide"
                dist = (dA if label == "base" else dB)[i, j]
                raise GeometryError(
                    f"{fam.upper()} {label} joints of legs {i + 1} and {j + 1} {what} "
                    f"(distance {dist:.3g} m, tolerance {COINCIDENCE_TOLERANCE:.0e} m)"
                )
        if mirror_plane(A, B) is None:
            raise GeometryError(
                f"an {fam.upper()} must be symmetric about a vertical plane through the z "
                "axis (RR-1003 notation: SSM), but no such mirror maps the legs onto each other")

    def _check_nominal_pose(self) -> None:
        rho = self.leg_lengths(self.nominal_pose)
        lo, hi = self.stroke
        bad = np.flatnonzero((rho < lo) | (rho > hi))
        if len(bad):
            i = int(bad[0])
            raise GeometryError(
                f"nominal pose puts leg {i + 1} at {rho[i]:.6g} m, outside the stroke "
                f"[{lo:.6g}, {hi:.6g}] m"
            )

    # -- small conveniences -----------------------------------------------

    def leg_lengths(self, pose: Any) -> np.ndarray:
        """Leg lengths ‖A_i B_i‖ [m] at ``pose`` (same as inverse kinematics)."""
        p, R = split_pose(pose)
        d = self.platform_points @ R.T + (p - self.base_points)
        return np.sqrt(np.einsum("ij,ij->i", d, d))

    @property
    def nominal_leg_lengths(self) -> np.ndarray:
        """Leg lengths at the nominal pose [m]."""
        return self.leg_lengths(self.nominal_pose)

    @property
    def stroke(self) -> tuple[float, float]:
        """(min, max) leg length A_iB_i over the stroke [m] (``legs.stroke``)."""
        return self.legs.stroke

    @property
    def damper_stiffness(self) -> float:
        """Stiffness k of each leg's elastic damper [N/m] (``legs.damper_stiffness``;
        800 N/cm on the main gauche, §4.2)."""
        return self.legs.damper_stiffness

    @property
    def max_damper_deflection(self) -> float:
        """Damper deflection at the jacks' force limit [m] (``legs``)."""
        return self.legs.max_damper_deflection

    def with_legs(self, **changes: Any) -> Geometry:
        """The same platform with some :class:`~gauche_pin.spec.LegSpec` fields
        changed, e.g. ``g.with_legs(damper_stiffness=5e4)``.

        Raises:
            GeometryError: the new legs are invalid, or the nominal pose
                leaves their stroke.
        """
        try:
            legs = dataclasses.replace(self.legs, **changes)
        except (GauchePinError, TypeError) as exc:
            raise GeometryError(f"invalid legs: {exc}") from exc
        return dataclasses.replace(self, legs=legs)

    def out_of_stroke(self, rho: Any) -> np.ndarray:
        """Indices (0-based) of legs whose length lies outside :attr:`stroke`."""
        r = as_array(rho, "rho", (6,))
        return np.flatnonzero((r < self.stroke[0]) | (r > self.stroke[1]))

    def check_stroke(self, rho: Any) -> np.ndarray:
        """Return ``rho`` (6,) [m] as an array, or raise
        :class:`~gauche_pin.errors.StrokeLimitError` for the first leg out of
        its stroke."""
        from .errors import StrokeLimitError

        r = as_array(rho, "rho", (6,))
        bad = self.out_of_stroke(r)
        if len(bad):
            i = int(bad[0])
            raise StrokeLimitError(i + 1, float(r[i]), self.stroke)
        return r

    # -- equality -----------------------------------------------------------

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Geometry):
            return NotImplemented
        return (
            np.array_equal(self.base_points, other.base_points)
            and np.array_equal(self.platform_points, other.platform_points)
            and np.array_equal(self._nominal_pose, other._nominal_pose)
            and self.legs == other.legs
            and self.name == other.name
            and self.family == other.family
        )

    def __hash__(self) -> int:
        return hash(  # + 0.0 folds -0.0 onto 0.0, as == does
            (
                (self.base_points + 0.0).tobytes(),
                (self.platform_points + 0.0).tobytes(),
                (self._nominal_pose + 0.0).tobytes(),
                self.legs,
                self.name,
                self.family,
            )
        )

    def __repr__(self) -> str:
        p = self._nominal_pose[:3, 3]
        return (
            f"Geometry(name={self.name!r}, family={self.family!r}, "
            f"nominal C at ({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g}) m, "
            f"stroke={self.stroke} m, k={self.damper_stiffness:.4g} N/m)"
        )


def mirror_plane(A: np.ndarray, B: np.ndarray, tol: float = 1e-9) -> float | None:
    """Angle [rad] of a vertical mirror plane through the z axis that maps the
    legs (A_i, B_i) onto each other, or None.

    The mirror of leg 1 is some leg j; each choice gives at most one plane
    (the bisector of A_1 and A_j, or the plane through A_1 when j = 1, or
    through B_1 when A_1 is on the axis), which is then checked on every leg.
    """
    def mirrored(P: np.ndarray, gamma: float) -> np.ndarray:
        c, s = np.cos(2.0 * gamma), np.sin(2.0 * gamma)
        return np.column_stack([c * P[:, 0] + s * P[:, 1], s * P[:, 0] - c * P[:, 1], P[:, 2]])

    candidates = []
    for j in range(6):
        for P in (A, B):
            mid = P[0, :2] + P[j, :2]
            if np.hypot(*mid) > tol:
                candidates.append(float(np.arctan2(mid[1], mid[0])))
    for gamma in candidates:
        mA, mB = mirrored(A, gamma), mirrored(B, gamma)
        dA = np.linalg.norm(mA[:, None] - A[None], axis=2)
        dB = np.linalg.norm(mB[:, None] - B[None], axis=2)
        if np.all(np.any((dA < tol) & (dB < tol), axis=1)):
            return gamma
    return None


def _pair_mask(pairs: tuple[tuple[int, int], ...]) -> np.ndarray:
    m = np.eye(6, dtype=bool)
    for i, j in pairs:
        m[i, j] = m[j, i] = True
    return m
