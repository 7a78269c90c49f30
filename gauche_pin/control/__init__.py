"""Controllers of the platform (RR-1003 §2.2, §4.5).

* :class:`HybridForceController` -- the report's Cartesian force-feedback
  controller (Fig. 2.1), posed as a QP under the actuators' limits;
* :class:`ReportLawController` -- the same law with the report's own last
  step, ρ̇ = J⁻¹·(V_n + V_t), no QP: the baseline;
* :class:`JointPositionController`, :class:`CartesianPositionController`,
  :class:`VelocityController` -- position and velocity control through the
  same interface.

Controllers read a :class:`~gauche_pin.hardware.Reading` and return a
:class:`Command`; :func:`load_controller` builds one from a TOML file.
"""

from .base import CONTROLLERS, Controller, load_controller
from .command import Command, Diagnostics, Mode, Status
from .cycle import CycleParams, QPController, nominal_moving_mass
from .hybrid import ContactState, HybridForceController, HybridForceParams
from .leg_qp import LegSpeedQP, LimitParams
from .motion import (
    CartesianPositionController,
    CartesianPositionParams,
    JointPositionController,
    JointPositionParams,
    VelocityController,
    VelocityParams,
)
from .qp import QPProblem, QPResult, QPSolver, available_solvers, make_solver
from .report_law import ReportLawController, ReportLawParams

__all__ = [
    "CONTROLLERS",
    "CartesianPositionController",
    "CartesianPositionParams",
    "Command",
    "ContactState",
    "Controller",
    "CycleParams",
    "Diagnostics",
    "HybridForceController",
    "HybridForceParams",
    "JointPositionController",
    "JointPositionParams",
    "LegSpeedQP",
    "LimitParams",
    "Mode",
    "QPController",
    "QPProblem",
    "QPResult",
    "QPSolver",
    "ReportLawController",
    "ReportLawParams",
    "Status",
    "VelocityController",
    "VelocityParams",
    "available_solvers",
    "load_controller",
    "make_solver",
    "nominal_moving_mass",
]
