"""The report's experiments as runnable tasks (RR-1003 chapter 2).

Each task reads a declarative TOML definition (``controllers/``), runs on
any :class:`~gauche_pin.hardware.Robot` (by default the emulator of its
preset and scene) through the controllers of :mod:`gauche_pin.control`, and
writes a :class:`RunLog`, the report's figures and its statistics.

Where things are:

=======================  ====================================================
``tasks/base.py``        :class:`Task`, :class:`TaskParams`, the registry and
                         :func:`load_task`: what every experiment has
``tasks/log.py``         :class:`RunLog`, the run's log (``log.csv``,
                         ``run.json``)
``tasks/following.py``   the force-following loop (:func:`follow`) shared by
                         the §2.5 and §2.8 experiments
``tasks/contour.py``     **experiment** §2.5: contour following
                         (:class:`ContourTask`)
``tasks/crank.py``       **experiment** §2.8: the crank (:class:`CrankTask`)
``tasks/sensor_test.py`` **experiment** §2.4.1: the force sensors' error test
                         (:class:`SensorTestTask`)
``tasks/calibration.py`` **experiment** §2.4.2: the force sensors' calibration
                         (:class:`CalibrationTask`)
``tasks/hooks/``         the controller hooks the experiments plug in: the
                         lost-contact recovery of Figs 2.13-2.14
                         (:class:`ContactRecovery`), the line fit of §2.5
                         (:class:`LineFit`), the polygon guide of §2.6
                         (:class:`PolygonGuide`)
``tasks/post/``          the post-processing of a run's log: statistics
                         (§2.5.1), polygon and reference path (§2.6),
                         friction per edge (§2.7), circle (§2.8), figures
=======================  ====================================================

**The next experiment** (calibration, assembly, localisation, the delayed
jack) is one module ``tasks/<experiment>.py`` holding its ``Params`` (a
:class:`TaskParams` subclass: the ``[task]`` keys, units and bounds declared
on the fields), its :class:`Task` subclass (``kind``, ``scene``,
``execute`` on the Robot interface only, ``details`` for its summary), and
``controllers/<experiment>.toml``; its post-processing goes in
``tasks/post/``, its controller hooks in ``tasks/hooks/``. Registering the
``kind`` is enough for ``gauche-pin run`` to run it.
"""

from .base import TASKS, Task, TaskParams, TaskResult, load_task
from .calibration import CalibrationParams, CalibrationTask
from .contour import ContourParams, ContourTask
from .crank import CrankParams, CrankTask
from .following import FollowingTask, follow
from .hooks import ContactRecovery, LineFit, PolygonGuide
from .log import CONTOUR_COLUMNS, MODE_CODES, RunLog
from .post import (
    Circle,
    ContourStats,
    EdgeFriction,
    Polygon,
    ReferencePath,
    contour_stats,
    edge_friction,
    filtered_contour,
    fit_circle,
    fit_polygon,
    reference_trajectory,
)
from .sensor_test import SensorTestParams, SensorTestTask

__all__ = [
    "CONTOUR_COLUMNS",
    "MODE_CODES",
    "TASKS",
    "CalibrationParams",
    "CalibrationTask",
    "Circle",
    "ContactRecovery",
    "ContourParams",
    "ContourStats",
    "ContourTask",
    "CrankParams",
    "CrankTask",
    "EdgeFriction",
    "FollowingTask",
    "LineFit",
    "Polygon",
    "PolygonGuide",
    "ReferencePath",
    "RunLog",
    "SensorTestParams",
    "SensorTestTask",
    "Task",
    "TaskParams",
    "TaskResult",
    "contour_stats",
    "edge_friction",
    "filtered_contour",
    "fit_circle",
    "fit_polygon",
    "follow",
    "load_task",
    "reference_trajectory",
]
