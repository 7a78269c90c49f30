"""Inverse kinematics: leg lengths, unit vectors and leg angles (RR-1003 §3.1).

For a pose (p, R) of the platform centre C, leg i runs from the base joint
A_i to the platform joint B_i = p + R·b_i; its length is ρ_i = ‖A_i B_i‖ and
its unit vector n_i = A_i B_i / ρ_i.

Every pose has leg lengths, including those the platform cannot take (below
the base, upside down, beyond the universal joints): :func:`leg_state` says
whether a pose is in the working assembly mode
(:mod:`~gauche_pin.kinematics.assembly`); the bare lengths of
:func:`inverse_kinematics` (the control cycle's) do not.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .._checks import as_array
from ..geometry import Geometry
from ._kernels import (
    leg_vectors,
    legs_at,
    legs_batch,
    pose_matrix_fast,
    rotations_check_batch,
    split_pose_fast,
)
from .assembly import AssemblyMode, mode_of

__all__ = [
    "LegState",
    "inverse_kinematics",
    "inverse_kinematics_batch",
    "leg_euler_angles",
    "leg_state",
    "leg_unit_vectors",
]


def inverse_kinematics(geometry: Geometry, pose: Any) -> np.ndarray:
    """Leg lengths ρ (6,) [m] of the platform at ``pose``.

    Args:
        geometry: the platform.
        pose: :class:`pinocchio.SE3` (or 4×4 homogeneous matrix) of the
            platform centre C in the base frame [m].

    The lengths of any pose are returned, whether or not the platform can
    take it: :func:`leg_state` (``.assembly``) and ``geometry.out_of_stroke``
    tell.

    Raises:
        NonFiniteError, NotARotationError, InputShapeError: bad pose.
    """
    return legs_at(geometry, pose_matrix_fast(pose))[1]


def leg_unit_vectors(geometry: Geometry, pose: Any) -> np.ndarray:
    """Unit vectors n_i (6, 3) from A_i to B_i, in world axes."""
    p, R = split_pose_fast(pose)
    _, d, rho = leg_vectors(geometry._At, geometry._Bt, p, R)
    return (d / rho).T


def _leg_angles(n: np.ndarray) -> np.ndarray:
    """(ψ_i, θ_i) with Rz(ψ)·Rx(θ)·z = n, for n of shape (..., 3)."""
    psi = np.arctan2(n[..., 0], -n[..., 1])
    theta = np.arccos(np.clip(n[..., 2], -1.0, 1.0))
    return np.stack([psi, theta], axis=-1)


def leg_euler_angles(geometry: Geometry, pose: Any) -> np.ndarray:
    """The legs' own Euler angles (§3.1), (6, 2) [rad].

    Leg i's axis is n_i = Rz(ψ_i)·Rx(θ_i)·z, in the report's z-x-z convention
    (the third angle, a spin about the leg axis, does not affect a leg).
    θ_i ∈ [0, π] is the leg's angle from the vertical.
    """
    return _leg_angles(leg_unit_vectors(geometry, pose))


@dataclasses.dataclass(frozen=True)
class LegState:
    """Everything inverse kinematics knows about the legs at one pose.

    Attributes:
        lengths: ρ_i (6,) [m].
        unit_vectors: n_i (6, 3), from A_i to B_i, world axes.
        euler_angles: (ψ_i, θ_i) (6, 2) [rad], see :func:`leg_euler_angles`.
        base_points: A_i (6, 3) [m], base frame.
        platform_points: B_i (6, 3) [m], base frame.
        lever_arms: CB_i (6, 3) [m], from C to B_i in world axes.
        assembly: the pose against the working assembly mode
            (:class:`~gauche_pin.kinematics.assembly.AssemblyMode`;
            ``assembly.working`` is False below the base, upside down or
            beyond a universal joint's limits).
    """

    lengths: np.ndarray
    unit_vectors: np.ndarray
    euler_angles: np.ndarray
    base_points: np.ndarray
    platform_points: np.ndarray
    lever_arms: np.ndarray
    assembly: AssemblyMode


def leg_state(geometry: Geometry, pose: Any) -> LegState:
    """Leg lengths, unit vectors, leg angles, joint positions and the
    assembly mode at ``pose``."""
    p, R = split_pose_fast(pose)
    CB, d, rho = leg_vectors(geometry._At, geometry._Bt, p, R)
    n = (d / rho).T
    return LegState(
        lengths=rho,
        unit_vectors=n,
        euler_angles=_leg_angles(n),
        base_points=geometry.base_points.copy(),
        platform_points=(CB + p[:, None]).T,
        lever_arms=CB.T,
        assembly=mode_of(geometry, d, float(R[2, 2])),
    )


def inverse_kinematics_batch(geometry: Geometry, positions: Any, rotations: Any,
                             *, check: bool = True) -> np.ndarray:
    """Leg lengths for N poses at once, (N, 6) [m].

    Args:
        geometry: the platform.
        positions: (N, 3) positions of C [m].
        rotations: (N, 3, 3) rotation matrices (see
            :func:`~gauche_pin.euler_to_rotation`, which is vectorised).
        check: validate that every matrix is a rotation (costs about a third
            of the run time; the finiteness and shape checks always run).
    """
    P, Rs = _batch_inputs(positions, rotations, check)
    return legs_batch(geometry, P, Rs)[2]


def _batch_inputs(positions: Any, rotations: Any, check: bool) -> tuple[np.ndarray, np.ndarray]:
    P = as_array(positions, "positions", (None, 3))
    Rs = as_array(rotations, "rotations", (len(P), 3, 3))
    if check:
        rotations_check_batch(Rs)
    return P, Rs
