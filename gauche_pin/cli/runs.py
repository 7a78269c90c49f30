"""``gauche-pin run`` and ``replay``: the report's experiments (on the task's emulator or a
remote robot), and saved runs in the browser."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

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


def _cmd_run(args: argparse.Namespace) -> int:
    from ..tasks import load_task

    task = load_task(args.task)
    changes: dict[str, Any] = {}
    if args.preset is not None:
        changes["preset"] = args.preset
    if args.seed is not None:
        changes["seed"] = args.seed
    if args.distance is not None:
        changes["stop_distance"] = args.distance
    if args.max_time is not None:
        changes["max_time"] = args.max_time
    if changes:
        task = task.replace(**changes)
    out = Path(args.out) if args.out else Path("runs") / task.name
    robot = _remote(args)
    viewer = None
    try:
        if args.view:
            from ..viz import Viewer

            viewer = Viewer.for_task(task)
            print(f"viewer (this machine only): {viewer.url}", file=sys.stderr)
            viewer.open()
        progress = None if args.quiet else progress_bar(sys.stderr)
        result = task.run(robot=robot, out=out, progress=progress, viewer=viewer)
        print(task.summary(result))
        if viewer is not None:
            _serve_until_interrupted(viewer)
    finally:
        if viewer is not None:
            viewer.close()
        if robot is not None:
            robot.close()
    return 0


def _serve_until_interrupted(viewer: Any) -> None:
    """Keep the viewer's page up after the run, until Ctrl-C (interactive
    sessions only)."""
    import time

    if not sys.stdin.isatty():
        return
    print(f"viewer still at {viewer.url}; Ctrl-C to stop", file=sys.stderr)
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass


def _cmd_replay(args: argparse.Namespace) -> int:
    from ..tasks import RunLog
    from ..viz import Viewer, replay

    log = RunLog.load(args.folder)
    with Viewer() as viewer:
        print(f"viewer (this machine only): {viewer.url}", file=sys.stderr)
        viewer.open()
        frames = replay(viewer, log, speed=args.speed)
        print(f"replayed {frames} frames of {args.folder}", file=sys.stderr)
        _serve_until_interrupted(viewer)
    return 0


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """Add ``run`` and ``replay`` to the subcommands ``sub``."""
    p = sub.add_parser("run", help="run an experiment from its TOML definition")
    p.add_argument("task", help="the task file, e.g. controllers/contour_wood.toml")
    p.add_argument("--out", help="output folder (default runs/<name>)")
    p.add_argument("--view", action="store_true",
                   help="show the run in the browser (a local meshcat viewer)")
    p.add_argument("--preset", choices=list(PRESETS),
                   help="override the task's link preset")
    p.add_argument("--seed", type=int, help="override the task's seed")
    p.add_argument("--distance", type=float, help="override the stop distance [m]")
    p.add_argument("--max-time", type=float, help="override the time limit [s]")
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
    p.set_defaults(run=_cmd_replay)
