"""The robot interface and its implementations (RR-1003 §2.3-2.4, §4.5).

Controllers and tasks use the interface only: :class:`Robot`,
:class:`Reading`, :class:`CommandStatus` and :class:`ForceCalibration`
(:mod:`~gauche_pin.hardware.interface`), and, for tests and logging, the
optional ground-truth protocol :class:`SupportsTruth`
(:mod:`~gauche_pin.hardware.truth`). Importing them is cheap.

The implementations are imported on first use, so that importing the
interface loads no physics:

* :class:`Emulator` -- the main gauche in simulation, with the real robot's
  faults (:class:`EmulatorParams`, :data:`PRESETS`, :func:`preset`);
* :class:`RemoteRobot` -- a robot over the wire protocol of
  ``docs/protocol.md``, e.g. an emulator served by ``gauche-pin serve``
  (:class:`RobotServer`).
"""

from __future__ import annotations

from .._lazy import lazy_attributes
from .interface import CommandStatus, ForceCalibration, Reading, Robot
from .truth import SupportsTruth, TruthState, truth_of

__all__ = ["PRESETS", "CommandStatus", "Emulator", "EmulatorParams", "ForceCalibration",
           "Reading", "RemoteRobot", "Robot", "RobotServer", "SupportsTruth", "TruthState",
           "preset", "truth_of"]

_HOME = {
    "Emulator": ".emulator",
    "EmulatorParams": ".params",
    "PRESETS": ".params",
    "preset": ".params",
    "RemoteRobot": ".remote",
    "RobotServer": ".server",
}


__getattr__, __dir__ = lazy_attributes(__name__, _HOME, __all__)
