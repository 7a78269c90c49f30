"""The report's own figures of an experiment, each with where it prints it.

A task's summary prints the report's statistics beside the run's (§2.5.1).
Each number is a :class:`ReportFigure` that carries its section and the
report's sentence it comes from, verbatim in French, so that a test can
find the number in that section of the report's text; the numbers of one
experiment on one link, with the set-point and the speed they were obtained
at, are a :class:`ReportRun`. A run is compared only with the report's run
on the same link (:func:`link_of`): the report's two links (§2.3, modelled
by the ``shared_memory`` and ``serial_link`` presets) give different
results, and it ran the wood on one and the spanner on the other.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from ...hardware.params import PRESETS

__all__ = ["LINK_FRENCH", "LINK_WORDS", "ReportFigure", "ReportRun", "compared_preset",
           "link_of"]

LINK_WORDS: dict[str, str] = {"shared_memory": "bus-to-bus (shared-memory) link",
                              "serial_link": "serial link"}
"""The report's two links (§2.3), by preset name, in words."""

LINK_FRENCH: dict[str, str] = {"shared_memory": "liaison bus à bus",
                               "serial_link": "liaison série"}
"""The report's names of its two links (§2.5.1), by preset name."""


@dataclasses.dataclass(frozen=True)
class ReportFigure:
    """One number the report prints.

    Attributes:
        key: what it is, as the summaries name it: ``"mean_all"``,
            ``"std_all"``, ``"mean_contact"``, ``"std_contact"``,
            ``"excess"``, ``"band_2.5_7.5"``, ``"band_4.5_5.5"``,
            ``"setpoint"``, ``"speed"``.
        value: the number as printed, in ``unit``.
        unit: the unit the report prints it in (``"N"``, ``"%"``,
            ``"cm/s"``, ``"N^2"``: the report gives its standard deviations
            in "N²").
        quote: the report's sentence holding it, verbatim (its part within
            one paragraph when a figure interrupts it).
    """

    key: str
    value: float
    unit: str
    quote: str

    @property
    def text(self) -> str:
        """The number and its unit as a summary prints them (``"7.74 N"``)."""
        unit = "N²" if self.unit == "N^2" else self.unit
        return f"{self.value:g} {unit}"


@dataclasses.dataclass(frozen=True)
class ReportRun:
    """The report's figures of one experiment on one link.

    Attributes:
        section: the report's section (``"2.5.1.1"``).
        link: the preset of that link, ``"shared_memory"`` or ``"serial_link"``.
        link_quote: the report's sentence naming that link for this run
            (verbatim; it holds the link's French name, :data:`LINK_FRENCH`).
        figures: its numbers, the set-point [N] and the speed [cm/s] among them.
        note: what the report leaves unsaid about them, if anything.
        plots: the report's figure numbers of the run's plots, by kind
            (``"contour"``, ``"force"``, ``"filtered"``, ``"band"``; e.g.
            the wood's 2.23, 2.25, 2.24 and 2.26).
    """

    section: str
    link: str
    link_quote: str
    figures: tuple[ReportFigure, ...]
    note: str = ""
    plots: tuple[tuple[str, str], ...] = ()

    def get(self, key: str) -> ReportFigure | None:
        """The figure named ``key``, or None."""
        for f in self.figures:
            if f.key == key:
                return f
        return None

    @property
    def setpoint(self) -> float:
        """The report's F_d in this run [N]."""
        return self._required("setpoint")

    @property
    def speed(self) -> float:
        """The report's V_d in this run [m/s]."""
        return self._required("speed") * 1e-2  # printed in cm/s

    def conditions(self) -> str:
        """The report's run in words: "§2.5.1.1, serial link, F_d 4.5 N, V_d 0.03 cm/s"."""
        words = LINK_WORDS.get(self.link, self.link)
        return (f"§{self.section}, {words}, F_d {self.setpoint:g} N, "
                f"V_d {self.speed * 1e2:g} cm/s")

    def _required(self, key: str) -> float:
        figure = self.get(key)
        return math.nan if figure is None else figure.value


def link_of(metadata: Mapping[str, Any]) -> str | None:
    """The report's link a run was on (a preset name of :data:`LINK_WORDS`),
    or None for another link.

    Read from the run's ``link_period`` [s] (the robot's), matched to the
    presets' periods; for a log without it, from the robot's preset (a
    served emulator's for a remote robot), ``"+overrides"`` and all.
    """
    period = metadata.get("link_period")
    if isinstance(period, int | float) and not isinstance(period, bool):
        for name in LINK_WORDS:
            if math.isclose(float(period), PRESETS[name].link_period, rel_tol=1e-9):
                return name
        return None
    preset, _ = _robot_preset(metadata)
    if preset is None:
        return None
    name = preset.split("+", 1)[0]
    return name if name in LINK_WORDS else None


def compared_preset(metadata: Mapping[str, Any]) -> tuple[bool, str | None]:
    """(whether a run's statistics are compared with the report's, the
    emulator preset it ran on or None).

    The report's figures are the 1989 hardware's: a run is compared with
    them on a robot that is not an emulator (real hardware), and on an
    emulator only on a preset fitted to that hardware
    (:data:`~gauche_pin.simulation.tooling.FITTED_PRESETS`). The idealised
    presets answer what a controller does on an idealised main gauche,
    which the report's numbers do not measure.
    """
    from ...simulation.tooling import FITTED_PRESETS

    preset, emulated = _robot_preset(metadata)
    if preset is None:
        return (not emulated, None)
    return (preset.split("+", 1)[0] in FITTED_PRESETS, preset)


def _robot_preset(metadata: Mapping[str, Any]) -> tuple[str | None, bool]:
    """(the emulator preset a run's robot names, its own or its server's, or
    None; whether the robot is an emulator, local or served)."""
    robot = metadata.get("robot")
    robot = robot if isinstance(robot, Mapping) else {}
    server = robot.get("server")
    preset = robot.get("preset", server.get("preset") if isinstance(server, Mapping) else None)
    emulated = robot.get("robot") == "emulator" or isinstance(server, Mapping)
    return (preset if isinstance(preset, str) else None, emulated)
