"""Output folders that never destroy an earlier result (internal).

Every command that writes files (``gauche-pin run``, ``atlas``,
``reproduce``, the examples) checks its output folder **before** any long
work: :func:`output_folder` refuses a path that is a file, that cannot be
created or written, or that already holds files (unless ``overwrite``), with
a one-line :class:`~gauche_pin.errors.OutputPathError`. :func:`new_run_folder`
gives a run its own fresh folder ``<root>/<name>/<NNN>`` and points
``<root>/<name>/latest`` at it.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .errors import OutputPathError

__all__ = ["new_run_folder", "output_folder"]


def output_folder(path: str | Path, *, overwrite: bool = False, what: str = "output folder",
                  allow: frozenset[str] = frozenset()) -> Path:
    """``path`` as a folder that exists, is writable, and holds no earlier
    result (unless ``overwrite``), checked before any work starts.

    Args:
        path: the folder (created with its parents if missing).
        overwrite: accept a folder that already holds files; the files the
            work writes then replace theirs (nothing else is deleted).
        what: what the folder is for, in the messages.
        allow: file names that may be there already without ``overwrite``
            (e.g. a README of a committed folder).

    Raises:
        OutputPathError: an empty path, a path that is a file or under a
            file, a folder that cannot be created or written, or a non-empty
            folder without ``overwrite``.
    """
    text = os.fspath(path)
    if not isinstance(text, str) or text.strip() == "":
        raise OutputPathError(repr(text), f"the {what} is empty; give a folder")
    p = Path(text)
    for parent in (p, *p.parents):
        if parent.exists() and not parent.is_dir():
            where = "is a file" if parent == p else f"is under the file {parent}"
            raise OutputPathError(str(p), f"the {what} {where}")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputPathError(str(p), f"the {what} cannot be created: "
                              f"{exc.strerror or exc}") from exc
    if not os.access(p, os.W_OK | os.X_OK):
        raise OutputPathError(str(p), f"the {what} is not writable")
    try:  # what os.access cannot tell (read-only mounts, /proc, quotas)
        with tempfile.NamedTemporaryFile(dir=p, prefix=".gauche-pin-check-"):
            pass
    except OSError as exc:
        raise OutputPathError(str(p), f"the {what} is not writable: "
                              f"{exc.strerror or exc}") from exc
    if not overwrite:
        earlier = sorted(e.name for e in p.iterdir() if e.name not in allow)
        if earlier:
            shown = ", ".join(earlier[:3]) + (", ..." if len(earlier) > 3 else "")
            raise OutputPathError(str(p), f"the {what} already holds {len(earlier)} "
                                  f"entries ({shown}); pass --overwrite (overwrite=True) to "
                                  "write into it, or choose another folder")
    return p


def new_run_folder(root: str | Path, name: str) -> Path:
    """A fresh, numbered folder for a run: ``<root>/<name>/001``, ``002``, ...
    (one more than the highest there), and ``<root>/<name>/latest`` pointing
    at it (a symbolic link; a text file holding the folder's name where the
    file system has no links).

    Raises:
        OutputPathError: the folders cannot be created or written.
    """
    base = output_folder(Path(root) / name, overwrite=True, what="runs folder")
    taken = [int(e.name) for e in base.iterdir() if e.is_dir() and e.name.isdigit()]
    number = max(taken, default=0) + 1
    while True:
        folder = base / f"{number:03d}"
        try:
            folder.mkdir()
            break
        except FileExistsError:  # another run took it meanwhile
            number += 1
        except OSError as exc:
            raise OutputPathError(str(folder), f"the run folder cannot be created: "
                                  f"{exc.strerror or exc}") from exc
    _point_latest(base, folder.name)
    return folder


def _point_latest(base: Path, target: str) -> None:
    latest = base / "latest"
    staging = base / f".latest-{os.getpid()}"
    try:
        if staging.is_symlink() or staging.exists():
            staging.unlink()
        staging.symlink_to(target, target_is_directory=True)
        os.replace(staging, latest)
    except OSError as exc:  # no symbolic links here: a text file naming the folder
        if staging.is_symlink():
            staging.unlink()
        if latest.is_dir() and not latest.is_symlink():  # never delete a user's folder
            raise OutputPathError(str(latest), "is a folder, not the link to the newest "
                                  "run; rename it") from exc
        latest.write_text(target + "\n", encoding="utf-8")
