"""The Pinocchio closed-loop model of the platform: URDF generation and loading.

:mod:`~gauche_pin.model.urdf` (the generator and the assumed
:class:`MassProperties`) is light; :mod:`~gauche_pin.model.closed_loop`
builds Pinocchio models and is imported on first use.
"""

from __future__ import annotations

from .._lazy import lazy_attributes

__all__ = [
    "ClosedLoopModel",
    "LoopClosure",
    "MassProperties",
    "build_model",
    "load_model",
    "loops_text",
    "model_file",
    "urdf_text",
    "write_model_files",
]

_HOME = {
    "ClosedLoopModel": ".closed_loop", "LoopClosure": ".closed_loop",
    "build_model": ".closed_loop", "load_model": ".closed_loop", "model_file": ".closed_loop",
    "MassProperties": ".urdf", "loops_text": ".urdf", "urdf_text": ".urdf",
    "write_model_files": ".urdf",
}


__getattr__, __dir__ = lazy_attributes(__name__, _HOME, __all__)
