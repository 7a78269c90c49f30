"""Physics of the platform: closed-loop dynamics and contacts (RR-1003 §2, §4).

* :class:`PlatformDynamics` -- Pinocchio constrained dynamics of the platform
  and its legs, with velocity-servoed jacks and elastic dampers;
* contacts (:class:`Contact`): :class:`PlanarObjectContact` (a fixed tool
  against an :class:`Outline` on the platform, §2.5), :class:`Crank` (§2.8),
  :class:`PegInHole` (§2.9), with Coulomb friction (:class:`BristleFriction`);
* scenes (:class:`Scene`): an experiment's environment as data, which an
  emulator turns into contacts (:class:`ObjectScene`, :class:`CrankScene`).

Names are imported on first use: ``gauche_pin.simulation.scene`` or
``.outline`` load no physics.
"""

from __future__ import annotations

from .._lazy import lazy_attributes

__all__ = [
    "NO_CONTACT",
    "OUTLINES",
    "BristleFriction",
    "Contact",
    "ContactInfo",
    "Crank",
    "CrankScene",
    "DynamicsParams",
    "ObjectScene",
    "Outline",
    "PegInHole",
    "PlanarObjectContact",
    "PlatformDynamics",
    "Scene",
    "contactor_coil",
    "flat_spanner",
    "wooden_block",
]

_HOME = {
    "NO_CONTACT": ".contact", "Contact": ".contact", "ContactInfo": ".contact",
    "Crank": ".crank", "DynamicsParams": ".dynamics", "PlatformDynamics": ".dynamics",
    "BristleFriction": ".friction", "PlanarObjectContact": ".objects",
    "OUTLINES": ".outline", "Outline": ".outline", "contactor_coil": ".outline",
    "flat_spanner": ".outline", "wooden_block": ".outline", "PegInHole": ".peg",
    "Scene": ".scene", "ObjectScene": ".scene", "CrankScene": ".scene",
}


__getattr__, __dir__ = lazy_attributes(__name__, _HOME, __all__)
