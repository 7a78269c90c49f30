"""The viewer's optional dependencies, imported only when a viewer is built.

``import gauche_pin.viz`` stays cheap: meshcat (which pulls in IPython,
Pillow and pyzmq, about 0.25 s) is imported by the functions here, the
first time a :class:`~gauche_pin.viz.Viewer` is made, and tornado by
:mod:`gauche_pin.viz.server`, the first time a server is made.
A missing package raises :class:`MissingOptionalDependencyError`, an
``ImportError`` that says what to install.
"""

from __future__ import annotations

import importlib
import warnings
from types import ModuleType

from ..errors import MissingOptionalDependencyError

__all__ = [
    "MESHCAT_REQUIREMENT",
    "MissingOptionalDependencyError",
    "import_meshcat",
    "import_umsgpack",
]

MESHCAT_REQUIREMENT = "meshcat>=0.3.2,<0.4"
"""The meshcat versions whose ``Visualizer(window=...)`` and bundled viewer
page this package relies on."""


def _import(package: str, requirement: str) -> ModuleType:
    try:
        with warnings.catch_warnings():
            # meshcat's server module imports zmq.eventloop.ioloop, which
            # warns on pyzmq >= 17; the viewer never uses it.
            warnings.filterwarnings("ignore", category=DeprecationWarning, module="zmq")
            warnings.filterwarnings("ignore", category=DeprecationWarning,
                                    message=r".*zmq\.eventloop\.ioloop.*")
            return importlib.import_module(package)
    except ImportError as exc:
        if exc.name is not None and exc.name.split(".")[0] != package.split(".")[0]:
            raise  # the package is there but one of its own imports failed
        raise MissingOptionalDependencyError(package.split(".")[0], requirement) from exc


def import_meshcat() -> ModuleType:
    """The ``meshcat`` package (imported on first use).

    Raises:
        MissingOptionalDependencyError: meshcat is not installed.
    """
    # meshcat/__init__.py imports its geometry, commands and visualizer
    # modules, which callers then use as attributes.
    return _import("meshcat", MESHCAT_REQUIREMENT)


def import_umsgpack() -> ModuleType:
    """``umsgpack`` (u-msgpack-python, a dependency of meshcat) to pack commands."""
    return _import("umsgpack", MESHCAT_REQUIREMENT)
