"""Several seeds of one task: episodes in a process pool, medians and spreads.

One run is not a statistic: the same contour setting can keep 69 % of the
contour in a force band with one seed and 39 % with another. A quoted
statistic is therefore the **median over seeds**, with its spread.
:func:`run_seeds` runs one episode per seed (the task's seed, then the next
ones) in a pool of processes, each episode exactly the run ``gauche-pin run
--seed S`` would give, and :class:`BatchResult` gathers their statistics.

Outputs, in the batch's folder::

    seed_0/ ... seed_9/   each episode's own run (log, stats.json, figures)
    stats.json            the preset, the controller, the seeds, every
                          episode's statistics, their median, quartiles, min
                          and max
    manifest.json         every file the batch wrote

``gauche-pin run TASK --seeds 10 [--jobs N]`` is the command line.

**Same result however it is run.** An episode depends on its seed only: the
pool's size, the order the episodes finish in and the machine's cores do not
change any of them (a test runs a batch in one process and in two and
compares the statistics bit for bit). The workers are started fresh
(``spawn``) and run with one BLAS thread each.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import json
import math
import multiprocessing
import os
import shutil
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._outputs import clear_earlier_run, output_folder, record_run
from ..errors import ConfigurationError, MemoryLimitError, OutputPathError, WorkerError
from .base import Task

__all__ = ["BatchResult", "Episode", "batch_disk", "batch_memory", "run_episodes", "run_seeds",
           "spread"]

MAX_SEEDS = 1000
"""The most episodes one batch runs."""

_LOG_COLUMNS = 64
"""An upper bound of a run log's columns, for the memory estimate."""

_LOG_OVERHEAD = 4.0
"""Bytes held per logged number while a run's log is built, written and
analysed, in units of its 8 bytes (rows, the column arrays, the CSV text)."""


@dataclasses.dataclass(frozen=True)
class Episode:
    """One seed's run, as the batch keeps it (the log stays in its folder).

    Attributes:
        seed: the episode's seed.
        stats: the task's statistics (as in its ``stats.json``).
        stop: why the episode ended.
        sim_time: its duration in robot time [s].
        wall_time: its wall-clock time in its worker [s].
        folder: where it wrote its run (None without an output folder).
        metadata: its run's metadata (the log's, as in its ``run.json``).
    """

    seed: int
    stats: dict[str, Any]
    stop: str
    sim_time: float
    wall_time: float
    folder: str | None
    metadata: dict[str, Any] = dataclasses.field(default_factory=dict)


def spread(values: Sequence[float | None]) -> dict[str, float | int | None]:
    """The median, quartiles, min and max of ``values`` (None and NaN left
    out; ``n`` counts the ones kept), all None when none is left."""
    a = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if a.size == 0:
        return {"n": 0, "median": None, "q1": None, "q3": None, "min": None, "max": None}
    q1, median, q3 = np.percentile(a, [25.0, 50.0, 75.0])
    return {"n": int(a.size), "median": float(median), "q1": float(q1), "q3": float(q3),
            "min": float(a.min()), "max": float(a.max())}


@dataclasses.dataclass(frozen=True)
class BatchResult:
    """What :func:`run_seeds` produced.

    Attributes:
        name: the task's name.
        episodes: the episodes, in seed order.
        wall_time: the batch's wall-clock time [s].
        jobs: the processes it ran in.
        files: the files written (empty without an output folder).
        metadata: the first episode's run metadata (its robot, link,
            controller; the seed aside, every episode's is the same).
    """

    name: str
    episodes: tuple[Episode, ...]
    wall_time: float
    jobs: int
    files: tuple[Path, ...]
    metadata: dict[str, Any]

    @property
    def seeds(self) -> tuple[int, ...]:
        return tuple(e.seed for e in self.episodes)

    def values(self, key: str) -> list[Any]:
        """A statistic of every episode, in seed order (None where absent)."""
        return [e.stats.get(key) for e in self.episodes]

    def per_seed(self) -> dict[str, Any]:
        """The statistics with every number a list over the episodes, in seed
        order (bands by their limits): what a task's summary shows as a
        median and a spread."""
        out: dict[str, Any] = {}
        first = self.episodes[0].stats if self.episodes else {}
        for key, value in first.items():
            if isinstance(value, bool) or not isinstance(value, int | float):
                continue
            out[key] = self.values(key)
        bands = first.get("bands")
        if isinstance(bands, list):
            out["bands"] = []
            for k, band in enumerate(bands):
                percents = []
                for e in self.episodes:
                    theirs = e.stats.get("bands", [])
                    percents.append(theirs[k]["percent"] if k < len(theirs) else None)
                out["bands"].append({"low_N": band["low_N"], "high_N": band["high_N"],
                                     "percent": percents})
        return out

    def aggregate(self) -> dict[str, Any]:
        """The statistics' :func:`spread` over the episodes (the JSON of the
        batch's ``stats.json``)."""
        data = self.per_seed()
        out: dict[str, Any] = {k: spread(v) for k, v in data.items() if k != "bands"}
        if "bands" in data:
            out["bands"] = [{"low_N": b["low_N"], "high_N": b["high_N"],
                             "percent": spread(b["percent"])} for b in data["bands"]]
        return out

    def stops(self) -> dict[str, int]:
        """How many episodes ended on each stop reason."""
        counts: dict[str, int] = {}
        for e in self.episodes:
            counts[e.stop] = counts.get(e.stop, 0) + 1
        return counts

    def to_json(self) -> dict[str, Any]:
        """The batch's ``stats.json``."""
        robot = self.metadata.get("robot", {})
        return {
            "name": self.name,
            "preset": robot.get("preset") if isinstance(robot, dict) else None,
            "controller": self.metadata.get("controller"),
            "controller_file": self.metadata.get("controller_file"),
            "seeds": list(self.seeds),
            "stops": self.stops(),
            "median_and_spread": self.aggregate(),
            "episodes": [{"seed": e.seed, "stop": e.stop, "sim_time_s": e.sim_time,
                          "wall_time_s": e.wall_time, "folder": e.folder, "stats": e.stats}
                         for e in self.episodes],
            "wall_time_s": self.wall_time,
            "jobs": self.jobs,
        }


def show_spread(values: Any, unit: str, spec: str = ".2f") -> str:
    """Several runs' statistic: ``"5.17 N [5.10, 5.22]"``, the median and the
    range over the runs (``"n/a"`` when none has it)."""
    if not isinstance(values, list | tuple):
        values = [values]
    s = spread(values)
    if s["median"] is None:
        return "n/a"
    med, lo, hi = (format(s[k], spec) for k in ("median", "min", "max"))
    return f"{med} {unit} [{lo}, {hi}]" if unit else f"{med} [{lo}, {hi}]"


def batch_memory(task: Task, jobs: int) -> int:
    """Estimated memory of ``jobs`` episodes run at once [B]: each holds its
    log, one row per link period of at most ``max_time``."""
    p = task.params
    rows = float(p.max_time) / float(task.emulator_params.link_period) + 1.0
    return int(jobs * rows * _LOG_COLUMNS * 8 * _LOG_OVERHEAD)


_LOG_BYTES_PER_ROW = 700
"""Bytes of ``log.csv`` per control cycle (a contour run's: about 640)."""

_FIGURE_BYTES = 3_000_000
"""An upper bound of a run's figures and JSON files [B]."""


def batch_disk(task: Task) -> int:
    """Estimated disk space one episode may write [B]: its log at most
    ``max_time`` long, and its figures."""
    rows = float(task.params.max_time) / float(task.emulator_params.link_period) + 1.0
    return int(rows * _LOG_BYTES_PER_ROW + _FIGURE_BYTES)


def _seed_folder(folder: Path, seed: int) -> Path:
    """Where the episode of ``seed`` writes its run, in the batch's folder."""
    return folder / f"seed_{seed}"


def _episode(task: Task, seed: int, folder: str | None) -> Episode:
    """One episode in a worker (a module-level function: it is pickled)."""
    one = task.replace(seed=seed)
    result = one.run(out=folder)
    return Episode(seed, result.stats, result.stop, result.sim_time, result.wall_time, folder,
                   result.log.metadata)


def _init_worker() -> None:
    """A worker's BLAS on one thread: the pool's processes share the cores."""
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[name] = "1"


def _not_in_a_worker(jobs: int | None, who: str) -> None:
    """Refuse a pool started from a worker that is importing the main script."""
    if multiprocessing.parent_process() is not None and (jobs is None or jobs > 1):
        raise WorkerError(f"{who} was called while a batch's worker imported the main "
                          "script: call it under `if __name__ == '__main__':`")


def run_episodes(work: Sequence[tuple[Task, int, str | None]], jobs: int,
                 done: Callable[[Episode], None] | None = None) -> list[Episode]:
    """Episodes ``(task, seed, folder)`` run ``jobs`` at a time in spawned
    workers with one BLAS thread each (1: here, one after the other),
    returned in the order of ``work``; ``done`` is called as each ends.

    Raises:
        WorkerError: a worker died (from a script, call this under
            ``if __name__ == "__main__":``).
    """
    _not_in_a_worker(jobs, "run_episodes")
    if jobs <= 1:
        out = []
        for task, seed, folder in work:
            out.append(_episode(task, seed, folder))
            if done is not None:
                done(out[-1])
        return out
    results: dict[int, Episode] = {}
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(jobs, mp_context=context,
                                                initializer=_init_worker) as pool:
        futures = {pool.submit(_episode, task, seed, folder): i
                   for i, (task, seed, folder) in enumerate(work)}
        try:
            for future in concurrent.futures.as_completed(futures):
                results[futures[future]] = episode = future.result()
                if done is not None:
                    done(episode)
        except concurrent.futures.process.BrokenProcessPool as exc:
            for f in futures:
                f.cancel()
            raise WorkerError(
                "a worker process of the batch died before finishing its episode; if "
                "run_seeds is called from a script, call it under `if __name__ == "
                "'__main__':` (the workers are started fresh and import the script), or "
                "run it with jobs=1") from exc
        except BaseException:
            for f in futures:
                f.cancel()
            raise
    return [results[i] for i in range(len(work))]


def run_seeds(task: Task, count: int, *, out: str | Path | None = None, jobs: int | None = None,
              overwrite: bool = False,
              progress: Callable[[Episode, int, int], None] | None = None,
              memory_limit: float | None = None) -> BatchResult:
    """Run ``count`` episodes of ``task``, seeds ``task.params.seed`` to
    ``task.params.seed + count − 1``, ``jobs`` at a time.

    Args:
        task: the task (its own robot each episode: the emulator of its
            preset and scene).
        count: episodes, 1 to :data:`MAX_SEEDS`.
        out: the batch's folder (``seed_<S>/`` per episode, ``stats.json``,
            ``manifest.json``), checked before any episode starts; None
            writes nothing.
        jobs: processes (default: the machine's cores, at most ``count``);
            1 runs the episodes here, one after the other.
        overwrite: write into a non-empty ``out`` (an earlier run's files
            there are replaced).
        progress: called as each episode ends, with it, the episodes done
            and ``count``.
        memory_limit: the most memory the batch may take [B] (default half
            the memory available, see
            :func:`~gauche_pin.analysis.atlas.memory_limit`).

    Raises:
        ConfigurationError: a bad ``count`` or ``jobs``.
        MemoryLimitError: ``jobs`` episodes at once would need more than
            the limit (checked before any starts; fewer jobs may fit).
        OutputPathError: ``out`` cannot take the batch, or has less free
            space than the episodes may write (:func:`batch_disk`).
        WorkerError: a worker died (from a script, call this under
            ``if __name__ == "__main__":``: the workers are spawned and
            import the script).
    """
    _not_in_a_worker(jobs, "run_seeds")
    if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= MAX_SEEDS:
        raise ConfigurationError(f"must be a whole number of episodes in [1, {MAX_SEEDS}], got "
                                 f"{count!r}", key="seeds")
    cores = os.cpu_count() or 1
    if jobs is None:
        jobs = min(cores, count)
    elif isinstance(jobs, bool) or not isinstance(jobs, int) or not 1 <= jobs <= 256:
        raise ConfigurationError(f"must be a whole number of processes in [1, 256], got "
                                 f"{jobs!r}", key="jobs")
    jobs = min(jobs, count)
    from ..analysis.atlas import memory_limit as available

    limit, where = (float(memory_limit), "the limit given") if memory_limit is not None \
        else available()
    need = batch_memory(task, jobs)
    if need > limit:
        raise MemoryLimitError(f"{jobs} episodes of {task.name} at once", need, limit, where,
                               "run fewer at once (--jobs), or shorten max_time")
    folder = None if out is None else output_folder(out, overwrite=overwrite)
    if folder is not None:
        disk = count * batch_disk(task)
        free = shutil.disk_usage(folder).free
        if disk > free:
            raise OutputPathError(str(folder), f"{count} episodes may write about "
                                  f"{disk / 1e6:.0f} MB (at most max_time of log each) and "
                                  f"{free / 1e6:.0f} MB are free there; free some space, run "
                                  "fewer seeds, or shorten max_time")
        clear_earlier_run(folder)
    seeds = [int(task.params.seed) + k for k in range(count)]
    paths: dict[int, str | None] = {s: None for s in seeds}
    if folder is not None:
        for s in seeds:  # each episode's folder is checked now, not after the others ran
            paths[s] = str(output_folder(_seed_folder(folder, s), overwrite=overwrite,
                                         what="episode folder"))
    start = time.perf_counter()
    count_done = 0

    def one_done(episode: Episode) -> None:
        nonlocal count_done
        count_done += 1
        if progress is not None:
            progress(episode, count_done, count)

    episodes = tuple(run_episodes([(task, s, paths[s]) for s in seeds], jobs, one_done))
    wall = time.perf_counter() - start
    result = BatchResult(task.name, episodes, wall, jobs, (), episodes[0].metadata)
    if folder is None:
        return result
    stats = folder / "stats.json"
    stats.write_text(json.dumps(result.to_json(), indent=2) + "\n", encoding="utf-8")
    files = [stats]
    for s in seeds:
        files.extend(p for p in sorted(_seed_folder(folder, s).rglob("*")) if p.is_file())
    manifest = record_run(folder, files)
    return dataclasses.replace(result, files=(*files, manifest))


def summary(task: Task, batch: BatchResult) -> str:
    """The batch's summary for a terminal: the median and the range over the
    seeds of each statistic, beside the report's (the task's
    ``force_lines``, when it has them)."""
    from .base import _robot_words

    robot = batch.metadata.get("robot", {})
    robot = dict(robot) if isinstance(robot, dict) else {}
    robot.pop("seed", None)
    seeds = batch.seeds
    span = f"seeds {seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else f"seed {seeds[0]}"
    words = _robot_words(robot).replace(", seed None", "")
    kind = batch.metadata.get("controller")
    where = batch.metadata.get("controller_file")
    by = f", {kind} controller" if kind else ""
    by += f" ({Path(where).name})" if where else ""
    stops = ", ".join(f"{why} ×{n}" for why, n in batch.stops().items())
    sim = spread([e.sim_time for e in batch.episodes])
    lines = [f"{batch.name}: {task.kind}, {words}{by}, {span}",
             f"  {len(seeds)} episodes in {batch.wall_time:.1f} s of wall time, "
             f"{batch.jobs} at a time; each {sim['median']:.1f} s of robot time (median)",
             f"  stopped on: {stops}",
             "  statistics: the median over the seeds [min, max]"]
    force_lines = getattr(task, "force_lines", None)
    if callable(force_lines):
        lines += force_lines(batch.per_seed(), batch.metadata, show_spread)
    if batch.files:
        folder = batch.files[-1].parent
        lines.append(f"  written to {folder}/: stats.json (every seed's statistics, their "
                     f"median and spread), seed_*/ (each episode's run), manifest.json")
    return "\n".join(lines)
