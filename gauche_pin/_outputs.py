"""Output folders that never destroy an earlier result (internal).

Every command that writes files (``gauche-pin run``, ``atlas``,
``reproduce``, the examples) checks its output folder **before** any long
work: :func:`output_folder` refuses a path that is a file, that cannot be
created or written, or that already holds files (unless ``overwrite``), with
a one-line :class:`~gauche_pin.errors.OutputPathError`. :func:`new_run_folder`
gives a run its own fresh folder ``<root>/<name>/<NNN>`` and points
``<root>/<name>/latest`` at it; :func:`run_folder` is the choice of a run's
command: the folder it was given, checked, or a fresh numbered one. The
functions of the API that write one named file (a figure, a log, a
calibration table, the URDF) check it with :func:`output_file`: an existing
file is replaced only when asked (``overwrite=True``).

**One run per folder.** A run records the files it wrote in its folder's
:data:`MANIFEST`. Writing a run into a folder that holds an earlier one
(``overwrite``) first removes the files that run listed
(:func:`clear_earlier_run`), and only those: a file the manifest does not
name (the user's notes, a README) is never deleted, nor is any folder.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path, PurePosixPath

from .errors import OutputPathError

__all__ = ["MANIFEST", "RUNS", "clear_earlier_run", "discard_run_folder", "missing_folders",
           "new_run_folder", "output_file", "output_folder", "record_run", "remove_empty_folders",
           "run_folder"]

RUNS = Path("runs")
"""Where the numbered run folders go by default (``runs/<name>/NNN``)."""

MANIFEST = "manifest.json"
"""The file, in a run's folder, that lists the files the run wrote (paths
relative to the folder): ``{"files": ["log.csv", ...]}``."""

LATEST = "latest"
"""The link, beside the numbered run folders, to the newest one."""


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
            entries = "1 entry" if len(earlier) == 1 else f"{len(earlier)} entries"
            raise OutputPathError(str(p), f"the {what} already holds {entries} ({shown}); "
                                  "pass --overwrite (overwrite=True) to write into it, or "
                                  "choose another folder")
    return p


def output_file(path: str | Path, *, overwrite: bool = False, what: str = "output file") -> Path:
    """``path`` as a file that may be written: its folder exists (created if
    missing) and is writable, and no file is there yet unless ``overwrite``.

    Raises:
        OutputPathError: an empty path, a path that is a folder, a folder
            that cannot be created or written, or an existing file without
            ``overwrite``.
    """
    text = os.fspath(path)
    if not isinstance(text, str) or text.strip() == "":
        raise OutputPathError(repr(text), f"the {what} is empty; give a file name")
    p = Path(text)
    if p.is_dir():
        raise OutputPathError(str(p), f"the {what} is a folder; give a file name")
    output_folder(p.parent, overwrite=True, what=f"folder of the {what}")
    if p.exists() and not overwrite:
        raise OutputPathError(str(p), f"the {what} exists (an earlier result); pass "
                              "overwrite=True to replace it, or choose another name")
    return p


def new_run_folder(root: str | Path, name: str) -> Path:
    """A fresh, numbered folder for a run: ``<root>/<name>/001``, ``002``, ...
    (one more than the highest there), and ``<root>/<name>/latest`` pointing
    at it (a symbolic link; a text file holding the folder's name where the
    file system has no links).

    Args:
        root: the folder of every task's runs (``runs``).
        name: the task's name, one path component (``wood``).

    Raises:
        OutputPathError: a name that is not one folder name, or folders that
            cannot be created or written.
    """
    _check_name(name)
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
    latest = base / LATEST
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


def _check_name(name: str) -> None:
    if (not isinstance(name, str) or name.strip() in ("", ".", "..") or "/" in name
            or "\\" in name or "\0" in name):
        raise OutputPathError(repr(name), "a run's name must be one folder name (no '/'); "
                              "set the task's name")


def run_folder(out: str | Path | None, name: str, *, root: str | Path = RUNS,
               overwrite: bool = False) -> Path:
    """The folder a run writes into, checked before the run starts.

    Args:
        out: the folder asked for (``--out``), checked by
            :func:`output_folder` (an empty one, or any with ``overwrite``);
            None: a fresh numbered folder ``<root>/<name>/NNN``
            (:func:`new_run_folder`), created now.
        name: the run's name (the task's), for the numbered folder.
        root: where the numbered folders go.
        overwrite: accept a non-empty ``out`` (see :func:`clear_earlier_run`).

    Raises:
        OutputPathError: ``out`` is empty (``""``: give a folder or nothing),
            a file, under a file, not writable, or non-empty without
            ``overwrite``; or ``<root>/<name>`` cannot be made.
    """
    if out is None:
        return new_run_folder(root, name)
    return output_folder(out, overwrite=overwrite)


def discard_run_folder(folder: str | Path) -> bool:
    """Undo :func:`new_run_folder` after a run that wrote nothing: remove
    ``folder`` if it is a numbered run folder and still empty, and point
    ``latest`` back at the newest run left (or remove the link if none is).
    Anything else (a folder that holds files, one not numbered) is left as
    it is. Returns whether the folder was removed.
    """
    path = Path(folder)
    if not path.name.isdigit() or not path.is_dir() or path.is_symlink():
        return False
    try:
        path.rmdir()  # only ever removes an empty folder
    except OSError:
        return False
    base = path.parent
    latest = base / LATEST
    try:
        pointed = os.readlink(latest) if latest.is_symlink() else (
            latest.read_text(encoding="utf-8").strip() if latest.is_file() else None)
    except OSError:
        return True
    if pointed != path.name:
        return True  # a newer run took the link meanwhile
    left = [int(e.name) for e in base.iterdir() if e.is_dir() and e.name.isdigit()]
    if left:
        _point_latest(base, f"{max(left):03d}")
    elif latest.is_symlink() or latest.is_file():
        latest.unlink()
    return True


def missing_folders(path: str | Path) -> list[Path]:
    """``path`` and its ancestors that do not exist yet, deepest first: the
    folders a command would create, to remove again (if still empty, with
    :func:`remove_empty_folders`) when it fails before writing."""
    p = Path(path)
    return [q for q in (p, *p.parents) if q != Path(".") and not q.exists()
            and not q.is_symlink()]


def remove_empty_folders(folders: Iterable[str | Path]) -> None:
    """Remove each of ``folders`` that is an empty folder (in the order
    given, deepest first); anything else stays."""
    for folder in folders:
        try:
            Path(folder).rmdir()  # only ever removes an empty folder
        except OSError:
            pass


def _manifest_files(folder: Path) -> list[PurePosixPath]:
    """The files the manifest in ``folder`` lists (safe relative paths only)."""
    path = folder / MANIFEST
    if not path.is_file():
        return []
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise OutputPathError(str(path), f"is not a run's manifest ({exc}); move it "
                              "away or choose another folder") from exc
    names = data.get("files") if isinstance(data, dict) else None
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise OutputPathError(str(path), "is not a run's manifest (no list of files); move "
                              "it away or choose another folder")
    out = []
    for name in names:
        rel = PurePosixPath(name)
        if name and not rel.is_absolute() and ".." not in rel.parts and rel != PurePosixPath("."):
            out.append(rel)
    return out


def clear_earlier_run(folder: str | Path, keep: Iterable[str | Path] = ()) -> list[Path]:
    """Remove the files of the earlier run in ``folder``: those its manifest
    lists (regular files only, never a folder or a link), except ``keep``,
    and the manifest itself. Files the manifest does not name stay. Returns
    the files removed.

    Raises:
        OutputPathError: a manifest that cannot be read, or a listed file
            that cannot be removed.
    """
    base = Path(folder)
    kept = {_relative(base, k) for k in keep}
    removed = []
    for rel in _manifest_files(base):
        path = base.joinpath(*rel.parts)
        if str(rel) in kept or path.is_symlink() or not path.is_file():
            continue
        try:
            path.unlink()
        except OSError as exc:
            raise OutputPathError(str(path), f"the earlier run's file cannot be removed: "
                                  f"{exc.strerror or exc}") from exc
        removed.append(path)
    manifest = base / MANIFEST
    if manifest.is_file() and not manifest.is_symlink() and MANIFEST not in kept:
        manifest.unlink()
    return removed


def record_run(folder: str | Path, files: Iterable[str | Path]) -> Path:
    """Write the manifest of a run that wrote ``files`` into ``folder``,
    after removing the files an earlier run's manifest there lists that this
    run did not write (:func:`clear_earlier_run`): the folder then holds one
    run. Returns the manifest's path.

    Raises:
        OutputPathError: a file outside ``folder``, or one that cannot be
            removed or written.
    """
    base = Path(folder)
    names = sorted({_relative(base, f) for f in files} - {MANIFEST})
    clear_earlier_run(base, keep=names)
    path = base / MANIFEST
    try:
        path.write_text(json.dumps({"files": names}, indent=2) + "\n", encoding="utf-8")
    except OSError as exc:
        raise OutputPathError(str(path), f"cannot be written: {exc.strerror or exc}") from exc
    return path


def _relative(base: Path, file: str | Path) -> str:
    """``file`` (absolute, or relative to the working directory or to
    ``base``) as a POSIX path relative to ``base``."""
    path = Path(file)
    for candidate in (path, base / path):
        try:
            return PurePosixPath(candidate.absolute().relative_to(base.absolute())).as_posix()
        except ValueError:
            continue
    raise OutputPathError(str(file), f"is not in the run's folder {base}")
