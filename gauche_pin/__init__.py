"""gauche_pin: the INRIA "main gauche" Gough-Stewart platform (Merlet, RR-1003).

SI units throughout: m, N, N·m, rad, s. Poses are :class:`pinocchio.SE3` of
the platform centre C in the base frame.
"""

from ._lazy import lazy_attributes
from .errors import (
    ConfigurationError,
    ConvergenceError,
    ForwardKinematicsError,
    GauchePinError,
    GeometryError,
    InfeasibleLegLengthsError,
    InputShapeError,
    InputTypeError,
    InvalidPoseError,
    MissingFileError,
    NonFiniteError,
    NotARotationError,
    SingularPoseError,
    StrokeLimitError,
)
from .families import main_gauche, mssm, regular, ssm, tssm
from .geometry import Geometry
from .kinematics import (
    FKResult,
    forward_kinematics,
    inverse_jacobian,
    inverse_jacobian_batch,
    inverse_jacobian_euler,
    inverse_kinematics,
    inverse_kinematics_batch,
    jacobian,
    jacobian_euler,
    leg_euler_angles,
    leg_state,
    leg_unit_vectors,
)
from .poses import (
    euler_to_rotation,
    pose_from_coordinates,
    pose_to_coordinates,
    pose_to_report,
    report_pose,
    rotation_to_euler,
)
from .spec import MAIN_GAUCHE_LEGS, LegSpec
from .statics import (
    force_from_leg_forces,
    leg_forces_from_wrench,
    planar_force_from_leg_forces,
    wrench_from_leg_forces,
)

__version__ = "0.1.0"

# The Pinocchio closed-loop model (``gauche_pin.model``) and the other
# sub-packages are imported on first use.
__getattr__ = lazy_attributes(__name__, {"model": ".model"}, ["model"])[0]

__all__ = [
    "MAIN_GAUCHE_LEGS",
    "ConfigurationError",
    "ConvergenceError",
    "FKResult",
    "ForwardKinematicsError",
    "GauchePinError",
    "Geometry",
    "GeometryError",
    "InfeasibleLegLengthsError",
    "InputShapeError",
    "InputTypeError",
    "InvalidPoseError",
    "LegSpec",
    "MissingFileError",
    "NonFiniteError",
    "NotARotationError",
    "SingularPoseError",
    "StrokeLimitError",
    "__version__",
    "euler_to_rotation",
    "force_from_leg_forces",
    "forward_kinematics",
    "inverse_jacobian",
    "inverse_jacobian_batch",
    "inverse_jacobian_euler",
    "inverse_kinematics",
    "inverse_kinematics_batch",
    "jacobian",
    "jacobian_euler",
    "leg_euler_angles",
    "leg_forces_from_wrench",
    "leg_state",
    "leg_unit_vectors",
    "main_gauche",
    "model",
    "mssm",
    "planar_force_from_leg_forces",
    "pose_from_coordinates",
    "pose_to_coordinates",
    "pose_to_report",
    "regular",
    "report_pose",
    "rotation_to_euler",
    "ssm",
    "tssm",
    "wrench_from_leg_forces",
]
