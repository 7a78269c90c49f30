"""The browser viewer (meshcat), an optional part of gauche_pin (SPEC §8).

Nothing else in gauche_pin imports this package, and importing it is cheap:
meshcat and tornado are imported when the first :class:`Viewer` is made, and
a missing one raises :class:`MissingOptionalDependencyError` (an
``ImportError``) with the ``pip install`` line.

* :class:`Viewer` -- the scene (:mod:`~gauche_pin.viz.scene`): ``draw``,
  ``show_objects``, ``follow`` an emulator live, ``close``;
* :func:`replay` -- a saved run log, frame by frame
  (:mod:`~gauche_pin.viz.replay`);
* :class:`ViewerServer` -- the 127.0.0.1-only server with a per-session
  token (:mod:`~gauche_pin.viz.server`), imported on first use;
* the colour map and scales: :mod:`~gauche_pin.viz.colours`.

Example::

    from gauche_pin.viz import Viewer
    with Viewer() as viewer:          # serves http://127.0.0.1:PORT/TOKEN/
        viewer.open()
        stop = viewer.follow(emulator)
        emulator.advance(10.0)
        stop()
"""

from __future__ import annotations

from typing import Any

from .cache import RecordingWindow, SceneCache
from .colours import ARROW_SCALE, COMPRESSION_THICKNESS, force_colours
from .dependencies import MissingOptionalDependencyError
from .replay import replay
from .scene import Viewer, ViewerClosedError

__all__ = [
    "ARROW_SCALE",
    "COMPRESSION_THICKNESS",
    "MissingOptionalDependencyError",
    "RecordingWindow",
    "SceneCache",
    "Viewer",
    "ViewerClosedError",
    "ViewerServer",
    "force_colours",
    "replay",
]


def __getattr__(name: str) -> Any:
    # The server imports tornado: only when asked for.
    if name == "ViewerServer":
        from .server import ViewerServer
        return ViewerServer
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
