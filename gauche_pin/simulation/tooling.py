"""The tool, its holder and the objects' surfaces of a contour scene, per preset (RR-1003 §2.5.1).

A contour run's scene has hardware of its own beside the emulator's: the
tool's tip (a grinder's, §2.5.1), the compliant holder it is mounted on
("un ensemble de liaison relativement souple", §2.5.1) and the surfaces of
the report's "peu académiques" objects (§2.5.1.1). A :class:`Tooling` holds
them. :func:`tooling` gives the one an emulator preset stands for:

* the **idealised** presets (``ideal``, ``shared_memory``, ``serial_link``):
  a 2 mm tip, a 20 N/mm holder and ideal surfaces (:data:`IDEALISED`), what
  the emulator answered before the hardware was fitted: "what would this
  controller do on an idealised main gauche";
* the **fitted** presets (``hardware_1989`` on the bus-to-bus link,
  ``hardware_1989_serial`` on the serial link, :data:`FITTED_PRESETS`): the
  tip, holder and surfaces fitted with the emulator's own fitted values
  (order stacking, gauge noise while moving) so that the report's law
  reproduces the report's §2.5 statistics (:mod:`gauche_pin.studies.hardware_1989`
  documents the fit, its cost and why each value is plausible).

A task's own keys (``[task]`` ``r_tool``, ..., ``[task.surface]``) replace
the preset's; a ``[task.surface]`` table replaces the preset's surface as a
whole.
"""

from __future__ import annotations

import dataclasses

from .surface import SurfaceParams

__all__ = ["FITTED_PRESETS", "IDEALISED", "Tooling", "tooling"]


@dataclasses.dataclass(frozen=True)
class Tooling:
    """The scene's hardware (SI units).

    Attributes:
        r_tool: radius of the tool's tip [m].
        tool_stiffness: normal stiffness of the holder [N/m].
        holder_damping: its normal damping [N·s/m].
        holder_lateral_stiffness, holder_lateral_damping: its lateral
            stiffness [N/m] and damping [N·s/m].
        surface: the object's imperfections.
    """

    r_tool: float
    tool_stiffness: float
    holder_damping: float
    holder_lateral_stiffness: float
    holder_lateral_damping: float
    surface: SurfaceParams


IDEALISED = Tooling(r_tool=2e-3, tool_stiffness=2e4, holder_damping=343.0,
                    holder_lateral_stiffness=2e4, holder_lateral_damping=490.0,
                    surface=SurfaceParams())
"""The idealised presets' scene: a 2 mm tip (it rolls round convex corners
without losing contact: the platform yields 1.6 mm under the 5 N preload),
a 20 N/mm holder (0.25 mm at 5 N) and perfect surfaces."""

FITTED_PRESETS: dict[str, str] = {"hardware_1989": "shared_memory",
                                  "hardware_1989_serial": "serial_link"}
"""The presets fitted to the 1989 hardware, and the report's link each is on."""

HARDWARE_1989_MAGNET_EDGES: dict[str, tuple[int, ...]] = {"contactor_coil": (5, 15)}
"""The coil's magnet edges: its two end faces (the left face and the right
flange's lower end), where a contactor's magnetic circuit ends (§2.5: "sur
deux de ces arêtes un aimant"); which two the report does not say (inferred)."""


def _hardware_1989(object_: str) -> Tooling:
    """The fitted scene of ``object_`` (values from the fit of
    :mod:`gauche_pin.studies.hardware_1989`, see :data:`HARDWARE_1989_FIT`)."""
    f = HARDWARE_1989_FIT
    edges = HARDWARE_1989_MAGNET_EDGES.get(object_, ())
    surface = SurfaceParams(roughness=f["roughness"], static_ratio=f["static_ratio"],
                            friction_variation=f["friction_variation"], chips=f["chips"],
                            magnet_edges=edges,
                            magnet_force=f["magnet_force"] if edges else 0.0)
    return dataclasses.replace(IDEALISED, r_tool=f["r_tool"],
                               tool_stiffness=f["tool_stiffness"], surface=surface)


HARDWARE_1989_FIT: dict[str, float] = {
    "r_tool": 3e-4,
    "tool_stiffness": 3e4,
    "roughness": 1e-5,
    "static_ratio": 1.3,
    "friction_variation": 0.2,
    "chips": 10.0,
    "magnet_force": 0.5,
}
"""The fitted scene knobs (names of
:data:`gauche_pin.studies.hardware_1989.KNOBS`): tip radius [m], holder
stiffness [N/m], roughness [m], μ_s/μ, friction variation, chips [1/m],
the coil's magnet pull [N]. The fit's first stage
(``docs/hardware_1989/stage2_50mm/fit_stage1.json``) moved the tip (0.5 →
0.3 mm) and the holder (20 → 30 N/mm). Its third, on whole contours
(``docs/hardware_1989/stage3/fit.json``), moved the magnet's pull 1 → 0.5 N. The
other surface values are the fit's starting ones (no stage reached them; the
sensitivity study, ``docs/hardware_1989/stage2_50mm/sensitivity.md``,
measures what each would change on 50 mm episodes), each within the
plausible range its knob states."""


def tooling(preset: str, object_: str) -> Tooling:
    """The scene hardware the emulator preset ``preset`` (``"+overrides"``
    and all) stands for, for ``object_``: the fitted one on
    :data:`FITTED_PRESETS`, else :data:`IDEALISED`."""
    if preset.split("+", 1)[0] in FITTED_PRESETS:
        return _hardware_1989(object_)
    return IDEALISED
