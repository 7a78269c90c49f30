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
from .surface import SurfaceParams

_PLATFORM_MASS = 3.0
"""[kg] The moving mass the contact's passivity bounds are set for (the
platform and the legs' tips, about 3 kg)."""

_PHYSICS_DT = 1e-3
"""[s] The physics step those bounds assume (the emulator's default)."""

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
            if dataclasses.is_dataclass(value) and not isinstance(value, type):
                value = {k: list(v) if isinstance(v, tuple) else v
                         for k, v in dataclasses.asdict(value).items()}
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
        r_tool: radius of the tool's tip [m] (a grinder's, §2.5.1). Larger
            than the platform's deflection under the preload it rolls round
            convex corners without losing contact; the report says contact
            loss is certain there (§2.5.1.1: "de nombreux points anguleux où
            l'on est assuré de la perte de contact").
        tool_stiffness: normal stiffness of the tool's holder [N/m]
            (§2.5.1: "un ensemble de liaison relativement souple : même dans
            le cas de force de contact faible on a pu observer des
            déformations non négligeables"; 2e4 N/m is 0.25 mm at 5 N).
        holder_damping: the holder's normal damping [N·s/m].
        holder_lateral_stiffness: its stiffness across the normal [N/m].
        holder_lateral_damping: its damping across the normal [N·s/m].
        surface: the object's imperfections
            (:class:`~gauche_pin.simulation.surface.SurfaceParams`: texture,
            friction map, static friction, magnets); none by default.

    **The holder** is massless and in series with a rigid contact, so it is
    the contact's compliance: the tool deflects by F_n/``tool_stiffness``
    along the normal and, while the contact sticks, by
    F_t/``holder_lateral_stiffness`` across it (the penalty and bristle
    springs of :class:`~gauche_pin.simulation.objects.PlanarObjectContact`).
    The dampings must keep the stepped contact passive for the platform's
    3 kg: c_n below the explicit limit, c_t + k_t·dt ≥ 2√(k_t·3 kg) (see
    :mod:`gauche_pin.simulation.friction`); the defaults do.
    """

    kind: ClassVar[str] = "object"
    object: str
    tool_position: tuple[float, float, float] = param(unit="m")
    r_tool: float = param(2e-3, unit="m", gt=0.0, le=0.02)
    tool_stiffness: float = param(2e4, unit="N/m", ge=1e2, le=1e7)
    holder_damping: float = param(343.0, unit="N·s/m", ge=0.0, le=1e4)
    holder_lateral_stiffness: float = param(2e4, unit="N/m", ge=1e2, le=1e7)
    holder_lateral_damping: float = param(490.0, unit="N·s/m", ge=0.0, le=1e4)
    surface: SurfaceParams = dataclasses.field(default_factory=SurfaceParams)

    def check(self) -> None:
        check_object(self.object)
        m = _PLATFORM_MASS
        k, c = self.holder_lateral_stiffness, self.holder_lateral_damping
        need = 2.0 * (k * m) ** 0.5 - k * _PHYSICS_DT
        if c < need:
            raise ConfigurationError(
                f"must be at least 2√(k_t·{m:g} kg) − k_t·dt = {need:.4g} N·s/m for the "
                f"stepped contact to stay passive (holder_lateral_stiffness = {k:g} N/m), got "
                f"{c!r}", key="holder_lateral_damping")

    @property
    def outline(self) -> Outline:
        """The object's outline."""
        return OUTLINES[self.object]()

    def contacts(self, geometry: Geometry) -> tuple[Contact, ...]:
        from .objects import PlanarObjectContact
        from .surface import Surface

        outline = self.outline
        surface = None if self.surface.is_ideal else Surface(outline, self.surface)
        return (PlanarObjectContact(outline, np.array(self.tool_position), r_tool=self.r_tool,
                                    k_n=self.tool_stiffness, c_n=self.holder_damping,
                                    k_t=self.holder_lateral_stiffness,
                                    c_t=self.holder_lateral_damping, surface=surface),)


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
