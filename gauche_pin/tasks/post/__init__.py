"""Post-processing of a run's log: the report's statistics and figures.

Pure functions of a :class:`~gauche_pin.tasks.log.RunLog` (live, or loaded
from a run folder):

* :mod:`.stats` -- the force statistics by contour length (§2.5.1) and the
  filtered contour;
* :mod:`.polygon` -- the polygonal model and its reference path (§2.6);
* :mod:`.friction` -- μ per polygon edge (§2.7);
* :mod:`.circle` -- the circle fit of the crank (§2.8);
* :mod:`.plots` -- the report's figures of a run (matplotlib, imported on
  use).
"""

from .circle import Circle, fit_circle
from .friction import EdgeFriction, edge_friction
from .polygon import Polygon, ReferencePath, fit_polygon, reference_trajectory
from .stats import ContourStats, contour_stats, filtered_contour

__all__ = [
    "Circle",
    "ContourStats",
    "EdgeFriction",
    "Polygon",
    "ReferencePath",
    "contour_stats",
    "edge_friction",
    "filtered_contour",
    "fit_circle",
    "fit_polygon",
    "reference_trajectory",
]
