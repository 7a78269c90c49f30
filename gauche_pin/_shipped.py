"""The TOML files shipped with the package, found by name from any directory.

The clone's ``controllers/*.toml`` are installed as the namespace package
``gauche_pin.controllers``. A file is a *task* when it holds a ``[task]``
table and a *controller* definition when it holds a ``[controller]`` table
(a task file usually holds both). :func:`shipped` lists them by name (the
file's stem) and :func:`resolve` turns a name or a path into a file.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

from .errors import MissingFileError


def shipped_files() -> list[Path]:
    """The ``*.toml`` of the installed ``controllers/`` folder, or of the
    clone's beside the package (an editable install, whose mapped folder is
    not importable), sorted by name."""
    try:
        root = resources.files("gauche_pin.controllers")
        files = [Path(str(f)) for f in root.iterdir() if f.name.endswith(".toml")]
    except (ModuleNotFoundError, TypeError, OSError):
        files = list((Path(__file__).resolve().parents[1] / "controllers").glob("*.toml"))
    return sorted(files, key=lambda f: f.name)


def shipped(table: str) -> dict[str, Path]:
    """The shipped files that hold a ``[table]`` table, by stem. A file that
    cannot be parsed is left out here; loading it by path names its fault."""
    found = {}
    for path in shipped_files():
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            continue
        if isinstance(data.get(table), dict):
            found[path.stem] = path
    return found


def resolve(name: str | Path, table: str, what: str, usage: str) -> Path:
    """The file ``name`` names: a path to an existing file, else the name of a
    shipped file holding ``[table]`` (``"contour_wood"`` or
    ``"contour_wood.toml"``).

    Args:
        name: a path, or a shipped file's name.
        table: the table the shipped file must hold (``"task"``, ``"controller"``).
        what: the kind of file, for the message (``"task file"``).
        usage: how a shipped one is asked for, for the message.

    Raises:
        MissingFileError: neither a file nor a shipped name; the message
            lists the shipped ones.
    """
    path = Path(name)
    if path.is_file():
        return path
    found = shipped(table)
    if str(name) and len(path.parts) == 1:
        stem = path.stem if path.suffix == ".toml" else path.name
        if stem in found:
            return found[stem]
    raise MissingFileError(str(name), what, hint=(
        f"not a file nor a shipped one; the shipped ones: {', '.join(found) or 'none'} "
        f"({usage}), or give the path of a file"))
