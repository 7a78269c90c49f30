"""The working assembly mode: the poses the platform can really take (RR-1003 §3.2).

Six leg lengths fix the platform only up to its *assembly modes*, the
several poses that share those lengths (§3.2: forward kinematics has no
closed form and several solutions; the iterative methods find the one near
their starting point). One of them is the mirror image of the pose through
the base plane, the platform below the base. The main gauche works in one
mode only, that of its nominal pose, with the platform above the base. This
module is where that mode is defined; inverse kinematics (:func:`leg_state`),
forward kinematics, the atlases' ``reachable`` mask and ``gauche-pin ik``
all read it here.

A pose (p, R) of the platform centre C is in the **working assembly mode**
when, checked in this order:

1. ``"below_base"``: every leg points up, from its base joint to its
   platform joint: (B_i − A_i)·z > 0. On the main gauche, whose joints A_i
   lie in the base plane z = 0, this is every B_i above the base; the
   mirror pose, with the same lengths, has every leg pointing down.
2. ``"upside_down"``: the platform is upright, its z axis pointing up:
   (R·z)·z = R_zz > 0 (a tilt below 90°).
3. ``"joint_limit"``: every universal joint at A_i is within its limits:
   each of its two axes turns by less than ±90° (:data:`UNIVERSAL_JOINT_LIMIT`,
   the limits of ``leg{i}_u1`` and ``leg{i}_u2`` in the URDF written by
   :mod:`gauche_pin.model.urdf`, whose zero points the leg along its
   direction u_i at the nominal pose). With both angles within ±90° the leg
   direction n_i = Rx(α)·Ry(β)·u_i covers exactly the half-space n_i·u_i > 0:
   the leg makes less than 90° with its nominal direction (the closed-loop
   model, :meth:`~gauche_pin.model.ClosedLoopModel.closed_configuration`,
   refuses the same poses).

The leg strokes are a separate condition (``Geometry.out_of_stroke``): a pose
is *reachable* when it is in the working mode and every leg length is within
its stroke.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from .._checks import as_array
from ..geometry import Geometry
from ._kernels import legs_batch, pose_matrix_fast, rotations_check_batch

__all__ = [
    "ASSEMBLY_MODES",
    "UNIVERSAL_JOINT_LIMIT",
    "WORKING",
    "AssemblyMode",
    "assembly_mode",
    "in_working_mode_batch",
]

UNIVERSAL_JOINT_LIMIT = math.pi / 2
"""Limit of each of the two axes of a leg's universal joint at A_i, ± [rad]
(the URDF's ``leg{i}_u1``, ``leg{i}_u2``)."""

WORKING = "working"
"""The name of the working assembly mode."""

ASSEMBLY_MODES: dict[str, str] = {
    WORKING: "in the working assembly mode",
    "below_base": "below the base",
    "upside_down": "upside down",
    "joint_limit": "beyond the universal joints' ±90°",
}
"""The names :func:`assembly_mode` gives (the working mode, then each
condition it checks, in order), and their words."""


@dataclasses.dataclass(frozen=True)
class AssemblyMode:
    """Where a pose stands against the working assembly mode.

    Attributes:
        name: ``"working"``, or the first condition broken:
            ``"below_base"`` (a leg pointing down), ``"upside_down"`` (the
            platform's z axis pointing down) or ``"joint_limit"`` (a leg
            90° or more from its nominal direction); see the module.
        legs: the legs (1-based) that break it; empty for ``"working"`` and
            ``"upside_down"``.
        angles: (6,) the angle of each leg from its nominal direction u_i
            [rad]; the universal joints allow less than 90°.
    """

    name: str
    legs: tuple[int, ...] = ()
    angles: tuple[float, ...] = ()

    @property
    def working(self) -> bool:
        """Whether the pose is in the working assembly mode."""
        return self.name == WORKING

    def describe(self) -> str:
        """The mode in words: ``"working"``, or e.g. ``"below the base: legs
        1, 2, 3, 4, 5, 6 point down (B_i below A_i)"``."""
        if self.name == WORKING:
            return WORKING
        which = ", ".join(str(i) for i in self.legs)
        many = len(self.legs) > 1
        if self.name == "below_base":
            return (f"below the base: leg{'s' if many else ''} {which} "
                    f"point{'' if many else 's'} down (B_i below A_i)")
        if self.name == "upside_down":
            return "upside down: the platform's z axis points down"
        worst = max(self.angles[i - 1] for i in self.legs)
        return (f"beyond the universal joints' ±90°: leg{'s' if many else ''} {which} "
                f"{'are' if many else 'is'} up to {math.degrees(worst):.4g}° from "
                "the nominal direction (limit 90°)")


def assembly_mode(geometry: Geometry, pose: Any) -> AssemblyMode:
    """The assembly mode of the platform at ``pose`` (see the module).

    Args:
        geometry: the platform.
        pose: :class:`pinocchio.SE3` (or 4×4 homogeneous matrix) of C [m].

    Raises:
        NonFiniteError, NotARotationError, InputShapeError: bad pose.
    """
    H = pose_matrix_fast(pose)
    d = H[:3, :3] @ geometry._Bt + (H[:3, 3:] - geometry._At)
    return mode_of(geometry, d, float(H[2, 2]))


def mode_of(geometry: Geometry, d: np.ndarray, rzz: float) -> AssemblyMode:
    """:func:`assembly_mode` from the leg vectors d = B_i − A_i (3, 6) [m]
    and R_zz (internal)."""
    cos = np.einsum("ij,ij->j", d, geometry._leg_axes) / np.sqrt(np.einsum("ij,ij->j", d, d))
    angles = tuple(float(a) for a in np.arccos(np.clip(cos, -1.0, 1.0)))
    down = np.flatnonzero(~(d[2] > 0.0))
    if len(down):
        return AssemblyMode("below_base", tuple(int(i) + 1 for i in down), angles)
    if not rzz > 0.0:
        return AssemblyMode("upside_down", (), angles)
    beyond = np.flatnonzero(~(cos > 0.0))
    if len(beyond):
        return AssemblyMode("joint_limit", tuple(int(i) + 1 for i in beyond), angles)
    return AssemblyMode(WORKING, (), angles)


def working_fast(geometry: Geometry, d: np.ndarray, rzz: float, rho_bound: float) -> bool:
    """Whether leg vectors d (3, 6) [m] with R_zz ``rzz`` and every length at
    most ``rho_bound`` [m] are in the working mode: the control cycle's
    check (internal), a few hundred nanoseconds for any pose with its legs
    well up.

    Its quick test is sufficient: when every d_z,i > s·ρ_max, with s the
    sine of the largest angle of a nominal leg direction u_i from the
    vertical, each leg is above the cone of half-angle 90° − (that angle)
    about z, so n_i·u_i > 0 and d_z,i > 0. Otherwise the full check decides.
    """
    if not rzz > 0.0:
        return False
    if min(d[2].tolist()) > geometry._leg_axes_sin * rho_bound:
        return True
    return bool((d[2] > 0.0).all() and (np.einsum("ij,ij->j", d, geometry._leg_axes) > 0.0).all())


def working_mask(geometry: Geometry, d: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(N,) bool, pose by pose, of leg vectors d (N, 3, 6) [m] and rotations
    R (N, 3, 3) in the working mode (internal; the atlases' kernel)."""
    ok = (d[:, 2] > 0.0).all(axis=1)
    ok &= R[:, 2, 2] > 0.0
    ok &= (np.einsum("nij,ij->nj", d, geometry._leg_axes) > 0.0).all(axis=1)
    return ok


def in_working_mode_batch(geometry: Geometry, positions: Any, rotations: Any) -> np.ndarray:
    """(N,) bool: which of N poses are in the working assembly mode.

    Args:
        geometry: the platform.
        positions: (N, 3) positions of C [m].
        rotations: (N, 3, 3) rotation matrices (validated).
    """
    P = as_array(positions, "positions", (None, 3))
    Rs = as_array(rotations, "rotations", (len(P), 3, 3))
    rotations_check_batch(Rs)
    return working_mask(geometry, legs_batch(geometry, P, Rs)[1], Rs)
