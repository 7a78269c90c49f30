"""Analysis of the platform (RR-1003 §2.4.3-2.4.4, §4.2-4.4, §5).

Every quantity is given at one pose (``stiffness(geometry, pose)``) and over
a stack of inverse Jacobians (``stiffness_of(Jinv)``), and any of them can be
mapped over two pose coordinates with :func:`atlas` and drawn like the
report's figures with :func:`plot_atlas`. Singular poses are found, typed
and explained with :mod:`.singularity`. :mod:`.reproduction` compares every
checkable number of the report with ours (``gauche-pin reproduce``).

SI units throughout (m, N, N·m, rad, s); the report's units only where a
function says so (``*_to_report``, ``report_values``).
"""

from .atlas import COORDINATES, QUANTITIES, Atlas, Extremum, Quantity, atlas, grid_axis, quantity
from .plots import REPORT_FIGURES, ReportFigure, plot_atlas, report_figure
from .quantities import (
    AXES,
    REPORT_FORCE_COUNT,
    StiffnessModes,
    compliance,
    compliance_of,
    compliance_to_report,
    condition_number,
    condition_number_of,
    force_error,
    force_error_of,
    manipulability,
    manipulability_of,
    max_cartesian_velocity,
    max_cartesian_velocity_of,
    max_load,
    max_load_of,
    stiffness,
    stiffness_modes,
    stiffness_modes_of,
    stiffness_of,
    stiffness_to_report,
)
from .singularity import (
    LineSetClass,
    NotALineError,
    NullTwist,
    SingularityIndices,
    characteristic_length,
    classify,
    line_rank,
    null_twists,
    null_twists_of,
    plucker_lines,
    singularity_indices,
)

__all__ = [
    "AXES",
    "COORDINATES",
    "QUANTITIES",
    "REPORT_FIGURES",
    "REPORT_FORCE_COUNT",
    "Atlas",
    "Extremum",
    "LineSetClass",
    "NotALineError",
    "NullTwist",
    "Quantity",
    "ReportFigure",
    "SingularityIndices",
    "StiffnessModes",
    "atlas",
    "characteristic_length",
    "classify",
    "compliance",
    "compliance_of",
    "compliance_to_report",
    "condition_number",
    "condition_number_of",
    "force_error",
    "force_error_of",
    "grid_axis",
    "line_rank",
    "manipulability",
    "manipulability_of",
    "max_cartesian_velocity",
    "max_cartesian_velocity_of",
    "max_load",
    "max_load_of",
    "null_twists",
    "null_twists_of",
    "plot_atlas",
    "plucker_lines",
    "quantity",
    "report_figure",
    "singularity_indices",
    "stiffness",
    "stiffness_modes",
    "stiffness_modes_of",
    "stiffness_of",
    "stiffness_to_report",
]
