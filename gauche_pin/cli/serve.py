"""``gauche-pin serve``: an emulator served over the wire protocol, on this machine.

The emulator is a task's (``--task``: its preset, seed, ``[emulator]``
overrides and scene) or a preset's (``--preset``, free space). The first
line on standard output is one JSON object, ``{"address": "tcp://127.0.0.1:PORT",
"token": ..., "mode": ...}``: what ``gauche-pin run --robot ADDRESS --token
TOKEN`` (or a :class:`~gauche_pin.hardware.RemoteRobot`) needs. It serves
until SIGINT or SIGTERM, then ends the sessions (their legs stopped), closes
the emulator once no session uses it (the server owns it) and exits
cleanly. Session events are logged on standard error.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import threading
from typing import Any

from ..errors import ConfigurationError
from ..hardware.params import DEFAULT_PRESET, PRESETS


def _emulator(args: argparse.Namespace) -> Any:
    from ..hardware.emulator import Emulator

    if args.task is not None:
        from ..tasks import load_task

        task = load_task(args.task)
        changes = {k: v for k, v in (("preset", args.preset), ("seed", args.seed))
                   if v is not None}
        return (task.replace(**changes) if changes else task).make_robot()
    if args.seed is not None and args.seed < 0:
        raise ConfigurationError(f"must be ≥ 0, got {args.seed}", key="seed")
    return Emulator.from_preset(args.preset or DEFAULT_PRESET,
                                seed=0 if args.seed is None else args.seed)


def _cmd_serve(args: argparse.Namespace) -> int:
    from ..hardware.server import RobotServer

    robot = _emulator(args)
    stop = threading.Event()

    def on_signal(signum: int, frame: Any) -> None:
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    log = logging.getLogger("gauche_pin.hardware.server")
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    try:
        try:
            server = RobotServer(robot, mode=args.mode, port=args.port,
                                 watchdog_periods=args.watchdog_periods, owns_robot=True)
        except BaseException:
            robot.close()
            raise
        with server:  # closing it closes the robot, under its lock, after the sessions
            print(json.dumps({"address": server.address, "token": server.token,
                              "mode": server.mode}), flush=True)
            while not stop.wait(0.5):
                pass
    finally:
        log.removeHandler(handler)
        for sig, old in previous.items():
            signal.signal(sig, old)
    return 0


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """Add ``serve`` to the subcommands ``sub``."""
    p = sub.add_parser("serve", help="serve an emulator over the wire protocol (127.0.0.1)")
    p.add_argument("--task", help="build the emulator of this task file (its preset, seed, "
                                  "overrides and scene)")
    p.add_argument("--preset", choices=list(PRESETS),
                   help="the emulator's preset (default the task's, else shared_memory)")
    p.add_argument("--seed", type=int, help="the emulator's seed (default the task's, else 0)")
    p.add_argument("--mode", choices=["lockstep", "free"], default="lockstep",
                   help="lockstep: the robot advances on the client's ADVANCE (a run repeats "
                        "an in-process one); free: it runs on the wall clock")
    p.add_argument("--port", type=int, default=0, help="TCP port (default 0: chosen by the "
                                                       "system, printed)")
    p.add_argument("--watchdog-periods", type=int, default=32, metavar="N",
                   help="free: stop the legs of a client silent for N link periods "
                        "(default 32)")
    p.set_defaults(run=_cmd_serve)
