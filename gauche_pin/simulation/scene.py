"""Scenes: what surrounds the platform, as data (RR-1003 §2.5, §2.8).

A :class:`Scene` describes the environment of an experiment: the object
fixed on the platform and the tool fixed in space (§2.5), or the crank the
platform turns (§2.8). It is the emulator's setup, what an operator installs
around a real robot: a task states its scene, an
:class:`~gauche_pin.hardware.Emulator` is built with it
(``Emulator(..., scene=...)``) and turns it into contacts
(:meth:`Scene.contacts`), and on hardware the operator sets it up by hand.
Procedures use the scene's description only for what the operator knows
(where the tool was put), never the contacts' state.

Importing this module is cheap: the contact models are imported when
:meth:`Scene.contacts` builds them.
"""

from __future__ import annotations

import abc
import dataclasses
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from .._config import Params, param
from ..errors import ConfigurationError
from .outline import OUTLINES, Outline

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry import Geometry
    from .contact import Contact

__all__ = ["SCENES", "CrankScene", "ObjectScene", "Scene", "check_object"]

SCENES: dict[str, type[Scene]] = {}
"""Scene classes by ``kind``."""


class Scene(abc.ABC):
    """An experiment's environment (see the module docstring).

    Subclasses are frozen parameter dataclasses with a ``kind``.
    """

    kind: ClassVar[str] = ""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.kind:
            SCENES[cls.kind] = cls

    @abc.abstractmethod
    def contacts(self, geometry: Geometry) -> tuple[Contact, ...]:
        """The emulator's contact models of the scene, the main one first."""

    def describe(self) -> dict[str, Any]:
        """JSON-ready description: ``kind`` and the fields."""
        out: dict[str, Any] = {"kind": self.kind}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            out[f.name] = list(value) if isinstance(value, tuple) else value
        return out

    @staticmethod
    def from_description(data: dict[str, Any]) -> Scene:
        """The inverse of :meth:`describe`.

        Raises:
            ConfigurationError: an unknown kind or key, or a bad value.
        """
        from .._config import build

        values = dict(data)
        kind = values.pop("kind", None)
        if kind not in SCENES:
            raise ConfigurationError(f"unknown scene kind {kind!r}; known: "
                                     f"{', '.join(sorted(SCENES))}", key="scene.kind")
        return build(SCENES[kind], values, prefix="scene.")


def check_object(name: str, key: str = "object") -> None:
    """Refuse an object that is not one of :data:`~.outline.OUTLINES`.

    Raises:
        ConfigurationError: naming ``key``, the value and the known objects.
    """
    if name not in OUTLINES:
        raise ConfigurationError(f"must be one of {', '.join(OUTLINES)}, got {name!r}", key=key)


@dataclasses.dataclass(frozen=True)
class ObjectScene(Scene, Params):
    """A planar object fixed on the platform, a tool fixed in space (§2.5).

    Attributes:
        object: the object, a name of :data:`~gauche_pin.simulation.outline.OUTLINES`
            (``"contactor_coil"``, ``"wooden_block"``, ``"flat_spanner"``).
        tool_position: (3,) the tool tip's centre, base frame [m].
        r_tool: radius of the tool's tip [m] (a grinder's, §2.5.1).
        tool_stiffness: normal stiffness of the tool and its holder [N/m]
            (§2.5.1: the holder is compliant; 2e4 N/m is 0.25 mm at 5 N).
    """

    kind: ClassVar[str] = "object"
    object: str
    tool_position: tuple[float, float, float] = param(unit="m")
    r_tool: float = param(2e-3, unit="m", gt=0.0, le=0.02)
    tool_stiffness: float = param(2e4, unit="N/m", ge=1e2, le=1e7)

    def check(self) -> None:
        check_object(self.object)

    @property
    def outline(self) -> Outline:
        """The object's outline."""
        return OUTLINES[self.object]()

    def contacts(self, geometry: Geometry) -> tuple[Contact, ...]:
        from .objects import PlanarObjectContact

        return (PlanarObjectContact(self.outline, np.array(self.tool_position),
                                    r_tool=self.r_tool, k_n=self.tool_stiffness),)


@dataclasses.dataclass(frozen=True)
class CrankScene(Scene, Params):
    """A crank whose handle the platform holds at C (§2.8).

    Attributes:
        centre: (3,) a world point of the crank's axis [m].
        radius: the crank's radius [m].
        friction_torque: Coulomb friction torque of its bearing [N·m].
        stiffness: stiffness holding the handle on its circle [N/m].
    """

    kind: ClassVar[str] = "crank"
    centre: tuple[float, float, float] = param(unit="m")
    radius: float = param(0.03, unit="m", gt=0.0, le=0.5)
    friction_torque: float = param(0.02, unit="N·m", ge=0.0, le=1.0)
    stiffness: float = param(1e5, unit="N/m", ge=1e3, le=1e7)

    def contacts(self, geometry: Geometry) -> tuple[Contact, ...]:
        from .crank import Crank

        return (Crank(np.array(self.centre), radius=self.radius,
                      friction_torque=self.friction_torque, stiffness=self.stiffness),)
