"""``gauche-pin run`` and ``replay``: the report's experiments (on the task's emulator or a
remote robot), and saved runs in the browser.

**Where a run writes.** By default each run gets a fresh numbered folder,
``runs/<name>/001``, ``002``, ... (``<name>`` the task's ``name``), and
``runs/<name>/latest`` links to the newest; a run that fails before writing
leaves no folder. ``--out DIR`` writes into DIR, which must be empty or new
unless ``--overwrite``. The output is checked before anything is simulated:
a bad one (``''``, a file, a folder under a file, one that cannot be
written, a non-empty one) is a one-line error with exit status 2.

**The viewer** (``--view``) draws at most 25 frames per second of robot time
and of wall time (:data:`gauche_pin.viz.live.LIVE_RATE`), on ``--port``
(default: any free one), opening the browser unless ``--no-browser``; after
the run it keeps serving until Ctrl-C, in a terminal or with ``--keep-open``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from .._outputs import RUNS, discard_run_folder, missing_folders, remove_empty_folders, run_folder
from ..errors import ConfigurationError, MissingFileError
from ..hardware.params import PRESETS
from ._common import progress_bar


def _token(args: argparse.Namespace) -> str:
    """The remote robot's token, from ``--token`` or ``--token-file``."""
    if (args.token is None) == (args.token_file is None):
        raise ConfigurationError("a remote robot needs its token: give --token or "
                                 "--token-file (one of them)", key="token")
    if args.token is not None:
        return str(args.token)
    path = Path(args.token_file)
    if not path.is_file():
        raise MissingFileError(str(path), "token file")
    return path.read_text(encoding="utf-8").strip()


def _remote(args: argparse.Namespace) -> Any:
    """The RemoteRobot of ``--robot``, or None (the task's own emulator)."""
    if args.robot is None:
        if args.token is not None or args.token_file is not None:
            raise ConfigurationError("--token and --token-file go with --robot", key="token")
        return None
    if args.preset is not None or args.seed is not None:
        raise ConfigurationError("--preset and --seed choose the task's own emulator; a "
                                 "remote robot is the server's (gauche-pin serve --preset, "
                                 "--seed)", key="robot")
    from ..hardware.remote import RemoteRobot

    return RemoteRobot(args.robot, token=_token(args))


def task_of(args: argparse.Namespace) -> Any:
    """The task ``gauche-pin run`` runs: the file or shipped name
    ``args.task`` with the ``--preset``, ``--seed``, ``--distance``,
    ``--max-time``, ``--calibration`` and ``--controller`` overrides
    (validated)."""
    from ..tasks import load_task

    task = load_task(args.task)  # a file, or a shipped task's name
    if args.preset is not None:  # the same experiment on it (a contour keeps its clearance)
        task = task.on_preset(args.preset)
    changes: dict[str, Any] = {}
    if args.seed is not None:
        changes["seed"] = args.seed
    if args.distance is not None:
        changes["stop_distance"] = args.distance
    if args.max_time is not None:
        changes["max_time"] = args.max_time
    if args.calibration is not None:
        changes["calibration"] = args.calibration
    if changes:
        task = task.replace(**changes)
    if args.controller is not None:
        task = task.with_controller(args.controller)
    return task


def _cmd_run(args: argparse.Namespace) -> int:
    task = task_of(args)
    _check_viewer_options(args)
    if args.overwrite and args.out is None:
        raise ConfigurationError("--overwrite goes with --out DIR (without --out, every run "
                                 "gets a new folder runs/<name>/NNN)", key="overwrite")
    if args.seeds is not None:
        return _run_seeds(args, task)
    if args.jobs is not None:
        raise ConfigurationError("--jobs goes with --seeds N", key="jobs")
    # The output first, before connecting, serving or simulating anything.
    made = missing_folders(RUNS / task.name if args.out is None else args.out)
    out = run_folder(args.out, task.name, overwrite=args.overwrite)
    robot = viewer = None
    try:
        robot = _remote(args)
        viewer = _viewer(args, task)
        progress = None if args.quiet else progress_bar(sys.stderr)
        try:
            result = task.run(robot=robot, out=out, progress=progress, viewer=viewer,
                              overwrite=args.overwrite)
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr)
            _discard(out, made, args.out is None)
            return 130
        print(task.summary(result))
        if args.out is None:
            print(f"  {out.parent / 'latest'} links to it (the newest run of {task.name})")
        if viewer is not None:
            _serve_until_interrupted(viewer, args.keep_open)
    except BaseException:
        _discard(out, made, args.out is None)
        raise
    finally:
        if viewer is not None:
            viewer.close()
        if robot is not None:
            robot.close()
    return 0


def _run_seeds(args: argparse.Namespace, task: Any) -> int:
    """``--seeds N``: N episodes from the task's seed on, in a process pool,
    their statistics' medians and spreads printed beside the report's."""
    from ..tasks.batch import run_seeds, summary

    for flag, given in (("--view", args.view), ("--robot", args.robot is not None)):
        if given:
            raise ConfigurationError(f"{flag} runs one episode; it does not go with --seeds",
                                     key=flag[2:])
    if args.seeds < 1:
        raise ConfigurationError(f"must be at least 1 episode, got {args.seeds}", key="seeds")
    made = missing_folders(RUNS / task.name if args.out is None else args.out)
    out = run_folder(args.out, task.name, overwrite=args.overwrite)

    def progress(episode: Any, done: int, count: int) -> None:
        if not args.quiet:
            print(f"seed {episode.seed}: {episode.stop}, {episode.sim_time:.1f} s of robot "
                  f"time in {episode.wall_time:.1f} s ({done}/{count})", file=sys.stderr,
                  flush=True)

    try:
        batch = run_seeds(task, args.seeds, out=out, jobs=args.jobs, overwrite=args.overwrite,
                          progress=progress)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        _discard(out, made, args.out is None)
        return 130
    except BaseException:
        _discard(out, made, args.out is None)
        raise
    print(summary(task, batch))
    if args.out is None:
        print(f"  {out.parent / 'latest'} links to it (the newest run of {task.name})")
    return 0


def _discard(folder: Path, made: list[Path], numbered: bool) -> None:
    """After a failed run: remove the folders made for it that are still
    empty (pointing ``latest`` back at the newest run left)."""
    if numbered:
        discard_run_folder(folder)
    remove_empty_folders(made)


def _check_viewer_options(args: argparse.Namespace) -> None:
    """``--port``, ``--no-browser`` and ``--keep-open`` go with a viewer."""
    if not getattr(args, "view", True):
        for flag, given in (("--port", args.port is not None), ("--no-browser", args.no_browser),
                            ("--keep-open", args.keep_open)):
            if given:
                raise ConfigurationError(f"{flag} goes with --view", key=flag[2:])


def _viewer(args: argparse.Namespace, task: Any = None) -> Any:
    """The viewer of ``--view`` (or of ``replay``) on ``--port``, its page
    opened unless ``--no-browser``; None without ``--view``."""
    if not getattr(args, "view", True):
        return None
    from ..viz import Viewer

    port = 0 if args.port is None else args.port
    viewer = Viewer(port=port) if task is None else Viewer.for_task(task, port=port)
    print(f"viewer (this machine only): {viewer.url}", file=sys.stderr)
    if not args.no_browser:
        viewer.open()
    return viewer


def _serve_until_interrupted(viewer: Any, keep_open: bool = False) -> None:
    """Keep the viewer's page up after the run until Ctrl-C: with
    ``keep_open``, or in an interactive session (stdin a terminal)."""
    import time

    if not (keep_open or sys.stdin.isatty()):
        print("viewer closed with the run (--keep-open keeps it up until Ctrl-C)",
              file=sys.stderr)
        return
    try:  # a Ctrl-C from the moment the page is announced is a clean stop
        sys.stdout.flush()  # the summary, before waiting
        print(f"viewer still at {viewer.url}; Ctrl-C to stop", file=sys.stderr, flush=True)
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        print("viewer stopped", file=sys.stderr)


def _cmd_replay(args: argparse.Namespace) -> int:
    from ..tasks import RunLog
    from ..viz import replay

    log = RunLog.load(args.folder)
    with _viewer(args) as viewer:
        try:
            frames = replay(viewer, log, speed=args.speed)
        except KeyboardInterrupt:
            print("replay interrupted", file=sys.stderr)
            return 130
        print(f"replayed {frames} frames of {args.folder}", file=sys.stderr)
        _serve_until_interrupted(viewer, args.keep_open)
    return 0


def _add_viewer_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", type=int, metavar="PORT",
                   help="the viewer's TCP port on 127.0.0.1 (default: any free one)")
    p.add_argument("--no-browser", action="store_true",
                   help="do not open the browser (open the printed URL yourself)")
    p.add_argument("--keep-open", action="store_true",
                   help="keep the viewer up after the run until Ctrl-C, also when not run "
                        "from a terminal (in a terminal it always does)")


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """Add ``run`` and ``replay`` to the subcommands ``sub``."""
    p = sub.add_parser("run", help="run an experiment from its TOML definition")
    p.add_argument("task", help="a task file (e.g. controllers/contour_wood.toml), or the name "
                                "of a shipped one: contour_wood, contour_coil, contour_spanner, "
                                "crank")
    p.add_argument("--out", metavar="DIR",
                   help="output folder, new or empty (default: a new numbered folder "
                        "runs/<name>/NNN, runs/<name>/latest linking to the newest)")
    p.add_argument("--overwrite", action="store_true",
                   help="with --out: write into a non-empty folder (an earlier run's files "
                        "there are replaced; other files stay)")
    p.add_argument("--view", action="store_true",
                   help="show the run in the browser (a local meshcat viewer, at most 25 "
                        "frames/s)")
    _add_viewer_options(p)
    p.add_argument("--preset", choices=list(PRESETS),
                   help="override the task's link preset")
    p.add_argument("--controller", metavar="NAME|FILE",
                   help="run with another controller: a controller file, or a shipped one's "
                        "name (report_law: the report's own law, no QP); its keys replace "
                        "the task's [controller] keys, the task's others stay")
    p.add_argument("--seed", type=int, help="override the task's seed")
    p.add_argument("--seeds", type=int, metavar="N",
                   help="run N episodes, seeds SEED to SEED+N-1, in a process pool, and print "
                        "each statistic's median and range over them (one folder per seed)")
    p.add_argument("--jobs", type=int, metavar="J",
                   help="with --seeds: processes at once (default: the machine's cores)")
    p.add_argument("--distance", type=float, help="override the stop distance [m]")
    p.add_argument("--max-time", type=float, help="override the time limit [s]")
    p.add_argument("--calibration", metavar="FILE|calibrate|true|none",
                   help="the force calibration to run with: a calibration.toml written by "
                        "'gauche-pin run calibration', 'calibrate' (calibrate first), 'true' "
                        "(an emulator's true table) or 'none'")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--robot", metavar="tcp://HOST:PORT",
                   help="run on a remote robot (e.g. gauche-pin serve) instead of the task's "
                        "emulator")
    p.add_argument("--token", help="the remote robot's token")
    p.add_argument("--token-file", help="a file holding the remote robot's token")
    p.set_defaults(run=_cmd_run)
    p = sub.add_parser("replay", help="show a saved run in the browser")
    p.add_argument("folder", help="a run's output folder (its log.csv and run.json)")
    p.add_argument("--speed", type=float, default=1.0, help="replay speed (× real time)")
    _add_viewer_options(p)
    p.set_defaults(run=_cmd_replay)
