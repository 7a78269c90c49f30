"""Fitting the emulator to the 1989 hardware: the report's §2.5 statistics as data.

The report prints, for four contour-following runs of its own law (Fig. 2.1)
on the real main gauche, the mean and standard deviation of the force over
all points and over the contact points, and for two of them the share of
the contour followed within 2.5-7.5 N and 4.5-5.5 N
(:data:`~gauche_pin.tasks.contour.REPORT_FIGURES`). The imperfections that
make those numbers (the tool's tip and holder, the objects' surfaces, the
gauges' noise while the jacks run) are the emulator's and the scene's
parameters, whose magnitudes the report does not give. This module states
them as :class:`Knob` s with plausible bounds, runs the report's cases with
the report's law (:class:`~gauche_pin.control.ReportLawController`) on a
setting of them, and measures how far the statistics land from the report's:

* :data:`CASES` -- the report's four runs (object, link, F_d, V_d, targets);
* :func:`evaluate` -- every case over several seeds (a process pool), the
  median of each statistic;
* :func:`misfit` -- the distance to the report: squared relative errors of
  the forces, squared errors of the bands in units of 10 points;
* :func:`sensitivity` -- the one-at-a-time response of every statistic to
  every knob (each moved one grid step from a setting, or to its ``high``
  value);
* :func:`fit` -- a coordinate search over the knobs (each tried at its grid
  neighbours in turn, the better kept, until none improves or the budget is
  spent), saved after every evaluation, resumable from its record; a trial
  runs again only the cases its knob acts on (:meth:`Case.moved_by`: a
  coil-only knob, the two coil cases), the others keep their seeded
  episodes' statistics;
* :func:`validate` -- the fitted presets (``hardware_1989``,
  ``hardware_1989_serial``) with the report's law and the QP controller
  (as shipped, and with its holds retuned for the stack), the same seeds
  for each, each batch's ``stats.json`` and a table of the medians and
  ranges beside the report's values; it takes the batches an earlier
  validation ran (``--resume``) instead of running them again.

:func:`sensitivity` too runs only the cases each trial's knob acts on.

The command line writes each study's JSON and a Markdown table::

    python -m gauche_pin.studies.hardware_1989 fit --seeds 1 --distance 0 --budget 9 \
        --knobs magnet_force,queue_serial,friction_estimate,queue_bus \
        --setting @START.json --out DIR          # stage 3: whole contours
    python -m gauche_pin.studies.hardware_1989 validate --seeds 10 --distance 0 \
        --controllers report_law --out DIR2
    python -m gauche_pin.studies.hardware_1989 validate --seeds 10 --distance 0 \
        --resume DIR2/validation.json --out DIR4  # runs only the QP controllers
    python -m gauche_pin.studies.hardware_1989 sensitivity --seeds 1 --distance 0.05 \
        --resume FIT.json --out DIR3              # around a fit's best setting

**Whole contours or shortened episodes.** The report's statistics are of
whole contours (200-500 s of robot time on the idealised presets, up to the
tasks' 1200 s limit on the fitted ones: the law's force swings slow its
tangent motion, and each corner costs a search). ``distance`` follows that
much contour from the first contact instead, a fraction of the outline with
at most a corner or two. The fit's first two stages did that (50 mm); on
whole contours their hardware lost the wood past its first corner, so the
third stage fits whole contours (``--distance 0``).

The record is ``docs/hardware_1989/``: the current fit (``fit.json``,
``fit.md``, stage 4) and the report's law's validation on it
(``validation.*``, a ``stats.json`` per case); ``stage3/`` holds stage 3
(whole contours, one seed) and its validation, ``stage2_50mm/`` the first
two stages, their sensitivity study and their validation with the QP
controllers. All are measurements on a 2-core VM, whose episodes are
deterministic per seed there.

**Stage 4** moves five knobs, chosen from what stage 3's validation missed
and why, each measured on two seeds of the cases it acts on before the
record (``docs/hardware_1989/stage4_trials.md`` has them):

* the wood's recovery L 4 → 2 mm: its search circles round the corners
  counted as contour out of band (51 % → 62 % in 2.5-7.5 N);
* the elastic dampers' damping 100 → 500 N·s/m and the law's mode change on
  8 readings instead of 2: released at a corner from its preload, the
  platform rang laterally at 6 Hz, 2.4 % of critical, the ringing read as
  1-5 N with no contact and traced as contour; a 2-reading law flipped
  between contact and search and could circle beside the block for good
  (one seed in two: 17 % in band). With both, the wood keeps 78 %;
* the law's μ̂ on the coil 0.6 → 0.8: in steady contact the law holds
  |F| = F_d·sqrt(1 + μ̂²), 5.83 N for 5 N at 0.6, and the coil's contact
  forces were 16-24 % under the report's (at 1.0 its bus bands fell to 26 %);
* the serial link's stack 100 → 150 orders, 12 s of backlog (the coil's
  serial contact force 6.2 → 7.1 N at μ̂ 0.8).

The misfit alone would not take the last (the spanner's deviations grow
with it): stage 4 is aimed at the issue's criteria, not a search. The record
is one evaluation of that setting on two seeds, and the validation of it on
ten.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from .._outputs import output_folder
from ..errors import ConfigurationError, GauchePinError, MissingFileError
from ..simulation.tooling import FITTED_PRESETS, HARDWARE_1989_MAGNET_EDGES
from ..tasks import load_task
from ..tasks.base import Task
from ..tasks.batch import BatchResult, Episode, run_episodes
from ..tasks.contour import REPORT_FIGURES, ContourTask

__all__ = ["CASES", "KNOBS", "Case", "Knob", "case_task", "evaluate", "fit", "misfit",
           "sensitivity"]

STATISTICS: dict[str, str] = {
    "mean_all": "mean_force_N",
    "std_all": "std_force_N",
    "mean_contact": "mean_contact_force_N",
    "std_contact": "std_contact_force_N",
    "excess": "contact_force_excess_percent",
    "band_2.5_7.5": "band_2.5_7.5",
    "band_4.5_5.5": "band_4.5_5.5",
}
"""The report's statistics (:class:`~gauche_pin.tasks.post.report.ReportFigure`
keys) and the task's ``stats.json`` keys they compare with."""

_TASKS = {"contactor_coil": "contour_coil", "wooden_block": "contour_wood",
          "flat_spanner": "contour_spanner"}


@dataclasses.dataclass(frozen=True)
class Case:
    """One of the report's runs: an object on a link, with its set-point, its
    speed and the statistics it printed.

    Attributes:
        label: ``"coil_serial_link"``, ...
        task: the shipped task of the object.
        preset: the link's preset.
        setpoint: F_d [N].
        speed: V_d [m/s].
        targets: the report's statistics by :data:`STATISTICS` key (N, %;
            its "N²" are standard deviations in N).
        object: the object followed (a knob's ``objects`` name).
    """

    label: str
    task: str
    preset: str
    setpoint: float
    speed: float
    targets: dict[str, float]
    object: str

    def moved_by(self, trial: dict[str, float], setting: dict[str, float]) -> bool:
        """Whether a knob that ``trial`` changes from ``setting`` acts on
        this case (else the case runs the same episodes under both)."""
        return any(trial.get(k.name) != setting.get(k.name) and k.applies(self.object,
                                                                        self.preset)
                   for k in KNOBS)


def _cases() -> tuple[Case, ...]:
    out = []
    for obj, runs in REPORT_FIGURES.items():
        for run in runs:
            targets = {f.key: f.value for f in run.figures if f.key in STATISTICS}
            if not any(k.startswith(("mean", "std")) for k in targets):
                continue
            label = f"{_TASKS[obj].removeprefix('contour_')}_{run.link}"
            out.append(Case(label, _TASKS[obj], run.link, run.setpoint, run.speed, targets,
                            obj))
    return tuple(out)


CASES: tuple[Case, ...] = _cases()
"""The report's runs with printed statistics: the coil on both links, the
wood on the bus, the spanner on the serial link."""


@dataclasses.dataclass(frozen=True)
class Knob:
    """A parameter of the fit.

    Attributes:
        name: its name in a setting (``"r_tool"``).
        where: ``"task"`` (a ``[task]`` key), ``"surface"`` (a
            ``[task.surface]`` key), ``"emulator"`` (an ``[emulator]``
            key) or ``"controller"`` (a ``[controller]`` key of the law).
        key: the key there.
        grid: the values it may take, ascending (the fit moves along them).
        base: its value in the base setting (one of the grid's); None: not
            in the base setting, each task keeps its own value (a fit
            moves it only from a start that gives it).
        high: its value in the sensitivity study.
        objects: the objects it applies to (empty: all).
        links: the links (presets) it applies to (empty: all).
        why: why these values are physically plausible.
    """

    name: str
    where: str
    key: str
    grid: tuple[float, ...]
    base: float | None
    high: float
    objects: tuple[str, ...] = ()
    links: tuple[str, ...] = ()
    why: str = ""

    def applies(self, object_: str, link: str) -> bool:
        """Whether the knob acts on a run of ``object_`` over ``link``."""
        return ((not self.objects or object_ in self.objects)
                and (not self.links or link in self.links))

    def value(self, x: float) -> float | int:
        """``x`` as the key takes it: an integer for an integer grid."""
        return round(x) if all(isinstance(g, int) for g in self.grid) else float(x)


KNOBS: tuple[Knob, ...] = (
    Knob("queue_bus", "emulator", "queue_capacity", (4, 25, 50, 75, 100, 150, 200), 4, 100,
         links=("shared_memory",),
         why="the orders the bus-to-bus link's controller stacks (§2.3: 'empilage des ordres "
             "de vitesse ... n'est en général pas exécutée immédiatement'), served one per "
             "20 ms: a backlog of 0.08-4 s; the report prints no depth (inferred)"),
    Knob("queue_serial", "emulator", "queue_capacity",
         (4, 12, 25, 37, 50, 62, 75, 100, 150, 200), 4, 50, links=("serial_link",),
         why="the same stacking behind the serial link, served one per 80 ms: a backlog of "
             "0.3-16 s (a controller's limits take at most 20 s of latency); longer than "
             "the bus's, as the report finds the serial link worse (inferred)"),
    Knob("r_tool", "task", "r_tool", (2e-4, 3e-4, 5e-4, 7e-4, 1e-3, 1.5e-3, 2e-3), 5e-4, 2e-3,
         why="the tip of a grinder's wheel or burr, 0.2-2 mm: below the platform's 1.6 mm "
             "deflection under the preload, contact is lost at convex corners (§2.5.1.1)"),
    Knob("tool_stiffness", "task", "tool_stiffness", (1e4, 2e4, 3e4, 5e4, 8e4, 1.2e5), 2e4, 5e4,
         why="a compliant holder (§2.5.1: 'relativement souple'), 10-120 N/mm: 0.04-0.5 mm "
             "at 5 N, visible deformations without bending the contour out of shape"),
    Knob("roughness", "surface", "roughness", (0.0, 5e-6, 1e-5, 2e-5, 4e-5), 1e-5, 4e-5,
         why="RMS height of sawn wood, moulded plastic and forged steel under a small tip: "
             "0-40 µm"),
    Knob("static_ratio", "surface", "static_ratio", (1.0, 1.15, 1.3, 1.5, 1.8), 1.3, 1.8,
         why="μ_s/μ of dry wood, plastic and steel contacts: 1-1.8"),
    Knob("friction_variation", "surface", "friction_variation", (0.0, 0.1, 0.2, 0.35, 0.5),
         0.2, 0.5, why="the friction 'très variable' along the contour (§2.5): 0-50 % RMS"),
    Knob("chips", "surface", "chips", (0.0, 10.0, 25.0, 50.0), 10.0, 50.0,
         why="chips and dents per metre of a handled object's edges: 0-50"),
    Knob("magnet_force", "surface", "magnet_force", (0.0, 0.5, 1.0, 2.0, 4.0), 1.0, 4.0,
         objects=("contactor_coil",),
         why="the coil's magnet at its end faces 'augmente considérablement la friction' "
             "(§2.5): a pull of 0-4 N, of the order of the 5 N set-point"),
    Knob("force_gain", "controller", "force_gain", (5e-4, 1e-3, 2e-3, 3e-3, 5e-3, 8e-3), 1e-3,
         5e-3, why="c_p of the report's proportional regulator, which it does not print: "
                   "0.05-0.8 (mm/s)/N, a force loop of 0.1-1.6 s⁻¹·(k/10 N/mm)"),
    Knob("friction_estimate", "controller", "friction_estimate", (0.15, 0.3, 0.45, 0.6, 0.8),
         None, 0.6,
         why="the report's law corrects the force by 'un modèle de frottement sec à "
             "coefficient constant, du moins au premier passage' (§2.5): one μ̂ for a run, "
             "which it does not print; 0.15-0.8 spans the dry contacts of plastic, wood and "
             "steel. Above the true μ the correction removes more than the friction and "
             "the law presses above its set-point, more so behind a deep stack (inferred)"),
    Knob("friction_estimate_coil", "controller", "friction_estimate", (0.6, 0.8, 1.0, 1.2),
         None, 1.2, objects=("contactor_coil",),
         why="the law's μ̂ on the coil alone (controllers/report_law.toml's "
             "friction_estimate_by_object): one constant per run (§2.5), and the operator "
             "knows that the coil's magnet 'augmente considérablement la friction'; "
             "0.6-1.2 spans steel on a magnetised steel face. In steady contact the law "
             "holds |F| = F_d·sqrt(1 + μ̂²), 5.83 N for 5 N at 0.6, 7.07 N at 1.0 "
             "(inferred)"),
    Knob("recovery_length_wood", "task", "recovery_length", (1e-3, 2e-3, 3e-3, 4e-3, 6e-3),
         None, 6e-3, objects=("wooden_block",),
         why="L of Fig. 2.14 on the wood, the operator's for that run, which the report "
             "does not print: each search leg turns by θ = 0.5 rad, a search circle of "
             "radius about L/θ, 2-12 mm, round a lost corner; the smaller, the less contour "
             "is left unexplored (§2.5: 'une grande portion du contour risque d'être "
             "inexplorée') and the more legs a distant contact takes"),
    Knob("lost_threshold", "controller", "lost_threshold", (0.5, 1.0, 1.5, 2.0), None, 2.0,
         why="the force under which the law calls the contact lost, which the report does "
             "not print: above the off-contact force the law reads while it moves, about "
             "1.5 N on the fitted hardware (its own velocity steps ring the elastic dampers, "
             "§4.2, and no filter removes the glitches), else a phantom contact is followed "
             "round the corner where the real one broke (measured; inferred)"),
    Knob("contact_threshold", "controller", "contact_threshold", (2.0, 2.5, 3.0),
         None, 3.0, why="the force over which the law calls the contact made again: above "
                        "the lost threshold (hysteresis), within half the 5 N set-point"),
    Knob("damper_damping", "emulator", "damper_damping", (100.0, 200.0, 300.0, 500.0, 800.0),
         100.0, 500.0,
         why="the elastic dampers' viscous damping, which the report does not give (§4.2 "
             "gives their 800 N/cm): proportional to the stiffness, 100 N·s/m damps the "
             "platform's vertical mode (370 rad/s) at about 23 % of critical but its "
             "lateral ones (39 rad/s, the legs near vertical) at 2.4 %; 800 N·s/m takes "
             "those to 19 % (a rubber damper's loss with the joints' friction), within "
             "the 1 ms physics step's stability limit (inferred)"),
    Knob("confirm_cycles", "controller", "confirm_cycles", (2, 4, 8, 16), None, 16,
         why="the fresh readings a threshold must be crossed on before the law changes its "
             "mode, which the report does not print: 2-16 readings, 32-256 ms on the bus "
             "(13 µm-0.1 mm of travel at V_d), against the ringing of a platform released "
             "at a corner, whose forces of 1-5 N flip a 2-reading law between contact and "
             "search every 50 ms (measured; inferred)"),
    Knob("force_noise_moving", "emulator", "force_noise_moving", (0.0, 1.0, 2.0, 3.0), 1.0,
         3.0, why="the switching drives' noise on the gauges while the jacks run (§2.3), "
                  "within §2.4.1's error table (at most 4 counts of total noise)"),
)
"""The fitted parameters, their grids and why each range is plausible."""

def base_setting() -> dict[str, float]:
    """Every knob at its base value (those with a base)."""
    return {k.name: k.base for k in KNOBS if k.base is not None}


def case_task(case: Case, setting: dict[str, float], *, distance: float | None = None,
              controller: str = "report_law") -> Task:
    """The task of ``case`` with the knobs of ``setting`` (names of
    :data:`KNOBS`; those missing stay at the task's own values), the
    report's F_d and V_d, on its link, run by ``controller``.

    Args:
        distance: follow this much contour [m] instead of once round.
        controller: a controller file or shipped name; ``"hybrid_force"``
            keeps the task's own QP controller.

    Raises:
        ConfigurationError: an unknown knob, or a value out of its key's bounds.
    """
    unknown = sorted(set(setting) - {k.name for k in KNOBS})
    if unknown:
        raise ConfigurationError(f"unknown knob {unknown[0]!r}; known: "
                                 f"{', '.join(k.name for k in KNOBS)}", key="setting")
    task = load_task(case.task)
    obj = task.params.object
    changes: dict[str, Any] = {"preset": case.preset}
    surface: dict[str, Any] = {}
    emulator: dict[str, Any] = {}
    law: dict[str, Any] = {}
    for knob in KNOBS:
        if knob.name not in setting or not knob.applies(obj, case.preset):
            continue
        value = knob.value(setting[knob.name])
        {"task": changes, "surface": surface, "emulator": emulator,
         "controller": law}[knob.where][knob.key] = value
    if surface.get("magnet_force", 0.0) > 0.0:
        surface["magnet_edges"] = HARDWARE_1989_MAGNET_EDGES[obj]
    if "r_tool" in changes:
        changes["start"] = _contour(task).start_for_tip(changes["r_tool"])
    if surface:
        changes["surface"] = dataclasses.replace(task.params.tooling().surface, **surface)
    if distance is not None:
        changes.update(close_contour=False, stop_distance=distance)
    task = task.replace(**changes)
    if emulator:
        task = task.replace_emulator(**emulator)
    if controller != "hybrid_force":
        task = task.with_controller(controller)
    return task.replace_controller(force_setpoint=case.setpoint, speed=case.speed, **law)


def _contour(task: Task) -> ContourTask:
    """``task``, a contour task (every case's is)."""
    if not isinstance(task, ContourTask):
        raise ConfigurationError(f"a case's task must be a contour task, got {task.kind!r}",
                                 key="task")
    return task


def _spread_of(agg: dict[str, Any], key: str) -> dict[str, Any] | None:
    """The :func:`~gauche_pin.tasks.batch.spread` of the :data:`STATISTICS`
    key ``key`` in a batch's aggregate (None when it has none)."""
    name = STATISTICS[key]
    if name.startswith("band_"):
        lo, hi = (float(x) for x in name.split("_")[1:])
        band = next((b for b in agg.get("bands", []) if b["low_N"] == lo
                     and b["high_N"] == hi), None)
        return None if band is None else band["percent"]
    spread: dict[str, Any] | None = agg.get(name)
    return spread


def _statistics(agg: dict[str, Any]) -> dict[str, float | None]:
    """Each statistic's median over a batch's episodes."""
    out: dict[str, float | None] = {}
    for key in STATISTICS:
        spread = _spread_of(agg, key)
        out[key] = None if spread is None else spread["median"]
    return out


def _episodes(tasks: dict[Any, Task], seeds: int, jobs: int | None
              ) -> dict[Any, BatchResult]:
    """``seeds`` episodes (seeds 0 to seeds − 1) of every task, all in one
    process pool of ``jobs`` workers (default the machine's cores), so that
    short and long episodes share the workers; one batch per task."""
    work = [(key, s) for key in tasks for s in range(seeds)]
    jobs = min((os.cpu_count() or 1) if jobs is None else jobs, len(work))
    start = time.perf_counter()
    episodes = run_episodes([(tasks[key], s, None) for key, s in work], jobs)
    wall = time.perf_counter() - start
    done: dict[Any, list[Episode]] = {key: [] for key in tasks}
    for (key, _), episode in zip(work, episodes, strict=True):
        done[key].append(episode)
    return {key: BatchResult(tasks[key].name, tuple(eps), wall, jobs, (), eps[0].metadata)
            for key, eps in done.items()}


def evaluate(setting: dict[str, float], *, seeds: int = 2, distance: float | None = 0.08,
             jobs: int | None = None, cases: Sequence[Case] = CASES,
             controller: str = "report_law") -> dict[str, dict[str, float | None]]:
    """Every case's statistics on ``setting``: the median over ``seeds``
    episodes (seeds 0 to seeds − 1), by case label and :data:`STATISTICS` key.
    Every case's episodes share one process pool (``jobs`` workers)."""
    tasks = {case.label: case_task(case, setting, distance=distance, controller=controller)
             for case in cases}
    return {label: _statistics(batch.aggregate())
            for label, batch in _episodes(tasks, seeds, jobs).items()}


BAND_SCALE = 10.0
"""[points] The bands' errors count in units of this (the issue's ±10 points)."""


def misfit(results: dict[str, dict[str, float | None]], cases: Sequence[Case] = CASES) -> float:
    """The distance of ``results`` to the report: Σ over the printed
    statistics of ((ours − report)/report)² for the forces and their
    deviations, ((ours − report)/10 points)² for the bands; a statistic a
    run could not give (no contact) counts 1."""
    total = 0.0
    for case in cases:
        ours = results[case.label]
        for key, target in case.targets.items():
            value = ours.get(key)
            if value is None or not math.isfinite(value):
                total += 1.0
                continue
            scale = BAND_SCALE if key.startswith("band") else abs(target)
            total += ((value - target) / scale) ** 2
    return total


def _history_of(resume: dict[str, Any] | None, seeds: int,
                distance: float | None) -> list[dict[str, Any]]:
    """The evaluations of an earlier study's record (a copy of its
    ``history``), checked to have run ``seeds`` seeds over ``distance``."""
    if resume is None:
        return []
    if (resume.get("seeds"), resume.get("distance")) != (seeds, distance):
        raise ConfigurationError(
            f"the record to resume ran {resume.get('seeds')} seed(s) over "
            f"{resume.get('distance')} m, not {seeds} over {distance} m", key="resume")
    return [dict(h) for h in resume.get("history", ())]


def _made(history: Sequence[dict[str, Any]], trial: dict[str, float]) -> dict[str, Any] | None:
    """The evaluation of ``trial`` in ``history``, if it was made."""
    return next((h for h in history if h["setting"] == trial), None)


def _moved(knob: Knob, setting: dict[str, float], moves: str) -> float | None:
    """The value ``knob`` takes in a one-at-a-time trial around ``setting``:
    its ``high`` value (``moves="high"``), or one grid step up from its value
    there, down at the grid's top (``"step"``); None if the setting does not
    give it or the move changes nothing."""
    here = setting.get(knob.name)
    if here is None:
        return None
    if moves == "high":
        return None if knob.high == here else knob.high
    if here not in knob.grid:
        return None
    i = knob.grid.index(here)
    return knob.grid[i + 1] if i + 1 < len(knob.grid) else knob.grid[i - 1]


def sensitivity(base: dict[str, float] | None = None, *, seeds: int = 2,
                distance: float | None = 0.08, jobs: int | None = None, moves: str = "step",
                resume: dict[str, Any] | None = None,
                progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """One at a time: every statistic at the base setting and with each knob
    the base gives moved (``moves``: ``"step"``, one grid step up, down at
    the grid's top; ``"high"``, to its ``high`` value), and the misfit of
    each. Every trial runs the same seeds, and only the cases its knob acts
    on (:meth:`Case.moved_by`; listed in its row's ``ran``): the others are
    the base's seeded episodes, whose results it takes. ``resume`` is an
    earlier study's record (a fit's, of the same seeds and distance): a
    trial with one of its evaluations' settings takes its results instead
    of running again (marked ``reused``)."""
    if moves not in ("step", "high"):
        raise ConfigurationError(f"moves must be 'step' or 'high', got {moves!r}", key="moves")
    setting = base_setting() if base is None else dict(base)
    known = _history_of(resume, seeds, distance)
    trials: list[tuple[str, float | None]] = [("base", None)]
    trials += [(k.name, v) for k in KNOBS if (v := _moved(k, setting, moves)) is not None]
    rows: dict[str, Any] = {}
    for name, value in trials:
        trial = dict(setting)
        if value is not None:
            trial[name] = value
        t0 = time.perf_counter()
        done = _made(known, trial)
        cases = list(CASES) if value is None else [c for c in CASES
                                                   if c.moved_by(trial, setting)]
        if done is not None:
            results, cases = done["results"], []
        else:
            results = {**({} if value is None else rows["base"]["results"]),
                       **evaluate(trial, seeds=seeds, distance=distance, jobs=jobs,
                                  cases=cases)}
        rows[name] = {"value": value, "from": setting.get(name) if value is not None else None,
                      "results": results, "misfit": misfit(results),
                      "ran": [c.label for c in cases],
                      "wall_time_s": time.perf_counter() - t0, "reused": done is not None}
        if progress is not None:
            progress(f"{name} = {value}: misfit {rows[name]['misfit']:.3f} "
                     f"({rows[name]['wall_time_s']:.0f} s)")
    return {"base": setting, "seeds": seeds, "distance": distance, "moves": moves,
            "rows": rows, "wall_time_s": sum(r["wall_time_s"] for r in rows.values())}


def fit(start: dict[str, float] | None = None, *, seeds: int = 2,
        distance: float | None = 0.08, budget: int = 40, jobs: int | None = None,
        knobs: Sequence[str] | None = None, resume: dict[str, Any] | None = None,
        progress: Callable[[str], None] | None = None,
        record: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Coordinate search over the knobs' grids from ``start`` (default the
    base setting): each knob in turn is tried one grid step down and up, the
    best setting kept; a sweep that improves nothing ends the search, as does
    spending ``budget`` evaluations. ``knobs`` names the knobs the search
    moves, in that order (default every knob of :data:`KNOBS`, in its
    order); the others stay at ``start``. ``resume`` is an earlier fit's
    study (its ``history``, of the same seeds and distance): its evaluations
    count as made (a setting it holds is not run again) and against the
    budget, so a fit continues where it ended. Returns the best setting, its misfit
    and results, and every evaluation made (the fit's cost); ``record`` is
    given that study as it stands after every evaluation (to save it as the
    fit goes: an interrupted fit keeps what it measured)."""
    if start is not None:
        setting = dict(start)
    else:
        setting = base_setting() if resume is None else dict(resume["setting"])
    by_name = {k.name: k for k in KNOBS}
    unknown = [n for n in knobs or () if n not in by_name]
    if unknown:
        raise ConfigurationError(f"unknown knob(s) {unknown} to fit; the knobs are "
                                 f"{sorted(by_name)}")
    moved = list(KNOBS) if knobs is None else [by_name[n] for n in knobs]
    history = _history_of(resume, seeds, distance)
    best = math.inf

    def study() -> dict[str, Any]:
        best_row = min(history, key=lambda h: h["misfit"])
        return {"setting": best_row["setting"], "misfit": best_row["misfit"],
                "results": best_row["results"], "evaluations": len(history),
                "history": history, "seeds": seeds, "distance": distance, "budget": budget,
                "wall_time_s": sum(h["wall_time_s"] for h in history)}

    def run(trial: dict[str, float]) -> float:
        done = _made(history, trial)
        if done is not None:
            return float(done["misfit"])
        t0 = time.perf_counter()
        # Only the cases a changed knob acts on run again: the others are the
        # same seeded episodes as the current setting's (deterministic).
        here = _made(history, setting)
        cases = CASES if here is None else [c for c in CASES if c.moved_by(trial, setting)]
        results = {**({} if here is None else here["results"]),
                   **evaluate(trial, seeds=seeds, distance=distance, jobs=jobs, cases=cases)}
        m = misfit(results)
        history.append({"setting": dict(trial), "misfit": m, "results": results,
                        "ran": [c.label for c in cases],
                        "wall_time_s": time.perf_counter() - t0})
        if progress is not None:
            changed = {k: v for k, v in trial.items() if v != setting.get(k)}
            progress(f"evaluation {len(history)}: {changed or 'start'} -> misfit {m:.3f}")
        if record is not None:
            record(study())
        return m

    best = run(setting)
    improved = True
    while improved and len(history) < budget:
        improved = False
        for knob in moved:
            here = setting.get(knob.name)
            i = knob.grid.index(here) if here in knob.grid else None
            if i is None:
                continue
            for j in (i - 1, i + 1):
                if not 0 <= j < len(knob.grid) or len(history) >= budget:
                    continue
                trial = {**setting, knob.name: knob.grid[j]}
                m = run(trial)
                if m < best:
                    best, setting, improved = m, trial, True
                    break
    return study()


def fitted_task(case: Case, controller: str = "report_law", *,
                distance: float | None = None) -> Task:
    """The task of ``case`` on the fitted preset of its link
    (``hardware_1989`` or ``hardware_1989_serial``), at the report's F_d and
    V_d, run by ``controller`` (``"hybrid_force"``: the task's own QP
    controller), once round or for ``distance`` [m] of contour."""
    preset = next(f for f, link in FITTED_PRESETS.items() if link == case.preset)
    task = load_task(case.task).on_preset(preset)  # as gauche-pin run --preset does
    if distance is not None:
        task = task.replace(close_contour=False, stop_distance=distance)
    if controller != "hybrid_force":
        task = task.with_controller(controller)
    return task.replace_controller(force_setpoint=case.setpoint, speed=case.speed)


VALIDATION_CONTROLLERS = ("report_law", "hybrid_force", "hybrid_force_deep_stack")
"""The controllers the validation runs: the report's law, the QP controller
as shipped (tuned for a prompt link) and the QP controller with its holds
retuned for the stack (``controllers/hybrid_force_deep_stack.toml``)."""


def validate(out: str | Path, *, seeds: int = 10, distance: float | None = None,
             jobs: int | None = None, controllers: Sequence[str] = VALIDATION_CONTROLLERS,
             cases: Sequence[Case] = CASES, resume: Sequence[str | Path] = ()
             ) -> dict[str, Any]:
    """Every case on its fitted preset, ``seeds`` episodes (seeds 0 to
    seeds − 1, the same for every controller) per controller, once round or
    for ``distance`` [m]: each batch's ``stats.json`` (its preset, seeds,
    every episode's statistics and their median and spread) in
    ``out/<case>/<controller>/``, and ``validation.json`` and
    ``validation.md``: the medians and ranges beside the report's values.
    ``out`` must be new or empty (checked before any episode).

    ``resume`` names earlier validations' ``validation.json`` (of the same
    seeds and distance, their batches' ``stats.json`` beside them): a case
    and controller one of them ran is taken from it (its ``stats.json``
    copied; the record names it under ``reused``), not run again. The
    episodes are seeded, so that is the batch this code would run, as long
    as the emulator and the controllers are unchanged since.

    Raises:
        ConfigurationError: a resumed record of other seeds, distance or preset.
        MissingFileError: a resumed record, or one of its ``stats.json``, is missing.
    """
    folder = output_folder(out)
    tasks = {(case.label, name): fitted_task(case, name, distance=distance)
             for case in cases for name in controllers}
    reused: dict[tuple[str, str], tuple[dict[str, Any], Path]] = {}
    for path in resume:
        record = _record(str(path), "cases")
        if record.get("seeds") != seeds or record.get("distance") != distance:
            raise ConfigurationError(
                f"{path} ran {record.get('seeds')} seeds over distance "
                f"{record.get('distance')}, not {seeds} over {distance}", key="resume")
        for label, row in record.get("cases", {}).items():
            for name, done in row.get("controllers", {}).items():
                if (label, name) not in tasks or (label, name) in reused:
                    continue
                if done["preset"] != tasks[label, name].params.preset:
                    raise ConfigurationError(
                        f"{path} ran {label} on {done['preset']!r}, not on the fitted "
                        f"{tasks[label, name].params.preset!r}", key="resume")
                stats = Path(path).parent / label / name / "stats.json"
                if not stats.is_file():
                    raise MissingFileError(str(stats), "resumed batch's stats.json")
                reused[label, name] = (done, stats)
    t0 = time.perf_counter()
    todo = {key: task for key, task in tasks.items() if key not in reused}
    batches = _episodes(todo, seeds, jobs) if todo else {}
    rows: dict[str, Any] = {c.label: {"targets": c.targets, "controllers": {}} for c in cases}
    for (label, name), batch in batches.items():
        where = folder / label / name
        where.mkdir(parents=True)
        (where / "stats.json").write_text(json.dumps(batch.to_json(), indent=2) + "\n",
                                          encoding="utf-8")
        agg = batch.aggregate()
        rows[label]["controllers"][name] = {
            "preset": tasks[label, name].params.preset, "seeds": list(batch.seeds),
            "median": _statistics(agg), "range": _ranges(agg), "stops": batch.stops()}
    for (label, name), (done, stats) in reused.items():
        where = folder / label / name
        where.mkdir(parents=True)
        shutil.copyfile(stats, where / "stats.json")
        rows[label]["controllers"][name] = done
    for row in rows.values():  # in the order of ``controllers``
        row["controllers"] = {n: row["controllers"][n] for n in controllers}
    study = {"seeds": seeds, "distance": distance, "controllers": list(controllers),
             "wall_time_s": time.perf_counter() - t0,
             "jobs": next(iter(batches.values())).jobs if batches else None,
             "reused": sorted({f"{label}/{name}: {stats.parent.parent.parent}"
                               for (label, name), (_, stats) in reused.items()}),
             "cases": rows}
    (folder / "validation.json").write_text(json.dumps(study, indent=2) + "\n",
                                            encoding="utf-8")
    (folder / "validation.md").write_text(validation_table(study), encoding="utf-8")
    return study


def _ranges(agg: dict[str, Any]) -> dict[str, list[float | None]]:
    """Each statistic's [min, max] over a batch's episodes."""
    out: dict[str, list[float | None]] = {}
    for key in STATISTICS:
        spread = _spread_of(agg, key)
        out[key] = [None, None] if spread is None else [spread["min"], spread["max"]]
    return out


def validation_table(study: dict[str, Any]) -> str:
    """The validation in Markdown: per case and statistic, the report's
    value and each controller's median [min-max] over the seeds."""
    names = study["controllers"]
    head = ["case", "statistic", "report"] + [f"{n} median [min-max]" for n in names]
    length = ("whole contours" if study.get("distance") is None
              else f"{1e3 * study['distance']:g} mm of contour from the first contact")
    lines = [f"Medians over {study['seeds']} seeds, {length}, fitted presets.", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, row in study["cases"].items():
        for key, target in row["targets"].items():
            cells = [label, key, f"{target:g}"]
            for n in names:
                r = row["controllers"][n]
                lo, hi = r["range"][key]
                cells.append(f"{_fmt(r['median'][key])} [{_fmt(lo)}-{_fmt(hi)}]")
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def sensitivity_table(study: dict[str, Any]) -> str:
    """The one-at-a-time table in Markdown: the misfit and each statistic's
    change from the base when each knob is moved (from its base value to
    the trial's)."""
    rows = study["rows"]
    base = rows["base"]["results"]
    head = ["knob: base → trial", "misfit"] + [f"{c.label} {k}" for c in CASES
                                                for k in c.targets]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines.append(f"| base (ours / report) | {_fmt(rows['base'].get('misfit'))} | " + " | ".join(
        f"{_fmt(base[c.label].get(k))} / {c.targets[k]:g}" for c in CASES for k in c.targets)
        + " |")
    for name, row in rows.items():
        if name == "base":
            continue
        cells = []
        for c in CASES:
            for k in c.targets:
                a, b = base[c.label].get(k), row["results"][c.label].get(k)
                cells.append("n/a" if a is None or b is None else f"{b - a:+.2f}")
        was = "" if row.get("from") is None else f"{row['from']:g} → "
        lines.append(f"| {name}: {was}{row['value']:g} | {_fmt(row.get('misfit'))} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def fit_table(study: dict[str, Any]) -> str:
    """The fit's evaluations in Markdown, in order: the knob each changed
    from the best setting so far (a one-at-a-time step around the fit's
    path), its misfit and every case's statistics."""
    head = ["#", "change", "misfit"] + [f"{c.label} {k}" for c in CASES for k in c.targets]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines.append("| | report | | " + " | ".join(f"{c.targets[k]:g}" for c in CASES
                                                 for k in c.targets) + " |")
    best: dict[str, float] | None = None
    best_misfit = math.inf
    for i, row in enumerate(study["history"], 1):
        trial = row["setting"]
        if best is None:
            change = "start"
        else:
            moved = [f"{k} {best[k]:g} → {v:g}" for k, v in trial.items() if best.get(k) != v]
            change = ", ".join(moved) or "none"
        cells = [str(i), change, f"{row['misfit']:.2f}"]
        cells += [_fmt(row["results"][c.label].get(k)) for c in CASES for k in c.targets]
        lines.append("| " + " | ".join(cells) + " |")
        if row["misfit"] < best_misfit:
            best, best_misfit = dict(trial), row["misfit"]
    return "\n".join(lines) + "\n"


def _fmt(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.2f}"


def _record(path: str, holds: str = "setting") -> dict[str, Any]:
    """A study's JSON record, checked to hold the object ``holds`` (a
    ``fit.json``'s ``setting``, a ``validation.json``'s ``cases``)."""
    file = Path(path)
    if not file.is_file():
        raise MissingFileError(str(file), "study record")
    try:
        record = json.loads(file.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ConfigurationError(f"not JSON: {exc}", source=str(file)) from exc
    if not isinstance(record, dict) or not isinstance(record.get(holds), dict):
        raise ConfigurationError(f"not a study record with a {holds!r} object",
                                 source=str(file), key=holds)
    return record


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gauche_pin.studies.hardware_1989",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("study", choices=("sensitivity", "fit", "evaluate", "validate"))
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--distance", type=float, default=0.08,
                        help="contour followed per episode [m]; 0: once round")
    parser.add_argument("--budget", type=int, default=40, help="fit: most evaluations")
    parser.add_argument("--jobs", type=int)
    parser.add_argument("--setting", help="a JSON object of knob values, or @FILE: the best "
                                          "setting of a study's JSON record (default the base)")
    parser.add_argument("--moves", choices=("step", "high"), default="step",
                        help="sensitivity: one grid step, or each knob's high value")
    parser.add_argument("--controllers", help="validate: the controllers, comma-separated "
                                              "(default report_law, hybrid_force, "
                                              "hybrid_force_deep_stack)")
    parser.add_argument("--resume", help="fit: an earlier fit's fit.json to continue; "
                                         "sensitivity: a fit.json whose evaluations to reuse; "
                                         "validate: earlier validation.json files, "
                                         "comma-separated, whose batches to reuse")
    parser.add_argument("--knobs", help="fit: the knobs to move, comma-separated, in order "
                                        "(default all)")
    parser.add_argument("--out", required=True, help="a new or empty folder")
    args = parser.parse_args(argv)
    try:
        if args.study == "validate":
            validate(args.out, seeds=args.seeds, jobs=args.jobs,
                     distance=None if args.distance == 0 else args.distance,
                     controllers=(VALIDATION_CONTROLLERS if args.controllers is None
                                  else args.controllers.split(",")),
                     resume=() if args.resume is None else args.resume.split(","))
            print(f"wrote {args.out}/validation.md", file=sys.stderr)
            return 0
        out = output_folder(args.out)
        resume = None if args.resume is None else _record(args.resume)
        if args.setting is not None and args.setting.startswith("@"):
            setting = _record(args.setting[1:])["setting"]
        elif args.setting is not None:
            setting = json.loads(args.setting)
        else:
            setting = base_setting() if resume is None else resume["setting"]
        distance = None if args.distance == 0 else args.distance
        def say(text: str) -> None:
            print(text, file=sys.stderr, flush=True)

        if args.study == "sensitivity":
            study = sensitivity(setting, seeds=args.seeds, distance=distance, jobs=args.jobs,
                                moves=args.moves, progress=say, resume=resume)
            (out / "sensitivity.md").write_text(sensitivity_table(study), encoding="utf-8")
        elif args.study == "fit":
            def save(state: dict[str, Any]) -> None:
                (out / "fit.json").write_text(json.dumps(state, indent=2) + "\n",
                                              encoding="utf-8")

            study = fit(setting, seeds=args.seeds, distance=distance, budget=args.budget,
                        jobs=args.jobs, progress=say, record=save, resume=resume,
                        knobs=None if args.knobs is None else args.knobs.split(","))
            (out / "fit.md").write_text(fit_table(study), encoding="utf-8")
        else:
            results = evaluate(setting, seeds=args.seeds, distance=distance, jobs=args.jobs)
            study = {"setting": setting, "results": results, "misfit": misfit(results)}
        (out / f"{args.study}.json").write_text(json.dumps(study, indent=2) + "\n",
                                                encoding="utf-8")
    except (GauchePinError, json.JSONDecodeError) as exc:
        print(json.dumps({"error": type(exc).__name__, "message": str(exc)},
                         ensure_ascii=False), file=sys.stderr)
        return 2
    print(f"wrote {out}/{args.study}.json", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
