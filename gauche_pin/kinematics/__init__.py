"""Inverse and forward kinematics and Jacobians of a six-leg platform (RR-1003 §3),
and the working assembly mode they keep to (:mod:`.assembly`)."""

from .assembly import (
    ASSEMBLY_MODES,
    UNIVERSAL_JOINT_LIMIT,
    AssemblyMode,
    assembly_mode,
    in_working_mode_batch,
)
from .forward import (
    AUTO_STRATEGY,
    DEFAULT_TOLERANCE,
    METHODS,
    REPORT_STRATEGY,
    FKAttempt,
    FKResult,
    StrokeLimitFKError,
    forward_kinematics,
)
from .inverse import (
    LegState,
    inverse_kinematics,
    inverse_kinematics_batch,
    leg_euler_angles,
    leg_state,
    leg_unit_vectors,
)
from .jacobian import (
    inverse_jacobian,
    inverse_jacobian_batch,
    inverse_jacobian_euler,
    jacobian,
    jacobian_batch,
    jacobian_euler,
)

__all__ = [
    "ASSEMBLY_MODES",
    "AUTO_STRATEGY",
    "DEFAULT_TOLERANCE",
    "METHODS",
    "REPORT_STRATEGY",
    "UNIVERSAL_JOINT_LIMIT",
    "AssemblyMode",
    "FKAttempt",
    "FKResult",
    "LegState",
    "StrokeLimitFKError",
    "assembly_mode",
    "forward_kinematics",
    "in_working_mode_batch",
    "inverse_jacobian",
    "inverse_jacobian_batch",
    "inverse_jacobian_euler",
    "inverse_kinematics",
    "inverse_kinematics_batch",
    "jacobian",
    "jacobian_batch",
    "jacobian_euler",
    "leg_euler_angles",
    "leg_state",
    "leg_unit_vectors",
]
