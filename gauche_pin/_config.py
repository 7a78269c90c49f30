"""Frozen-dataclass parameters from TOML and keyword overrides (internal).

Controllers, tasks and the emulator describe their parameters as frozen
dataclasses whose fields are the keys of their TOML tables (STYLE: "keys map
one-to-one to the constructor arguments"). This module coerces TOML values
to the fields' types and turns every problem into a
:class:`~gauche_pin.errors.ConfigurationError` naming the file and the key.

Supported field types: ``float``, ``int``, ``bool``, ``str``, ``Literal[...]``
of strings, tuples of numbers (fixed length, or ``tuple[float, ...]``),
``X | None``, and nested parameter dataclasses (a TOML sub-table).

**Declared bounds.** A field's unit and range are declared once, where the
field is defined, with :func:`param`::

    @dataclasses.dataclass(frozen=True)
    class LegSpec(Params):
        max_speed: float = param(0.02, unit="m/s", gt=0.0)

:class:`Params` (the base of every parameter dataclass) enforces them on
construction and on :func:`dataclasses.replace`: the value's type (from the
annotation, with the TOML coercions above: a list becomes a tuple, an int a
float), then its bounds (every element of a tuple of numbers), then the
class's own cross-field :meth:`Params.check`. A violation raises a
:class:`~gauche_pin.errors.ConfigurationError` naming the key, the value,
the limit and the unit, e.g. ``key 'max_speed': must be > 0 m/s, got -1.0``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

from .errors import ConfigurationError, GauchePinError, MissingFileError

__all__ = ["Bounds", "Params", "bounds_of", "build", "coerce", "load_toml", "param", "validate"]

T = TypeVar("T")


def load_toml(path: str | Path, what: str = "configuration file") -> dict[str, Any]:
    """Read a TOML file.

    Raises:
        MissingFileError: no such file.
        ConfigurationError: invalid TOML (the message names the file).
    """
    p = Path(path)
    if not p.is_file():
        raise MissingFileError(str(p), what)
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigurationError(f"invalid TOML: {exc}", str(p)) from exc
    except UnicodeDecodeError as exc:
        raise ConfigurationError(f"not UTF-8 text (TOML must be UTF-8): byte "
                                 f"{exc.object[exc.start:exc.start + 1]!r} at offset "
                                 f"{exc.start}", str(p)) from exc


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def coerce(cls: type, key: str, value: Any, source: str | None = None,
           prefix: str = "") -> Any:
    """``value`` converted to the type of field ``key`` of dataclass ``cls``."""
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    where = prefix + key
    if key not in fields:
        known = ", ".join(sorted(n for n in fields if not n.startswith("_")))
        raise ConfigurationError(f"unknown key; known: {known}", source, where)
    return _coerce(_hints(cls)[key], value, source, where)


def _coerce(hint: Any, value: Any, source: str | None, where: str) -> Any:
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        if isinstance(value, hint):
            return value
        if not isinstance(value, dict):
            raise ConfigurationError(f"expected a table, got {value!r}", source, where)
        return build(typing.cast(Any, hint), value, source, prefix=f"{where}.")
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        if len(inner) == 1:
            return _coerce(inner[0], value, source, where)
    if origin is typing.Literal:
        if value not in args or (isinstance(value, bool)
                                 and not any(isinstance(a, bool) for a in args)):
            raise ConfigurationError(f"expected one of {', '.join(map(repr, args))}, got "
                                     f"{value!r}", source, where)
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigurationError(f"expected true or false, got {value!r}", source, where)
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise ConfigurationError(f"expected an integer, got {value!r}", source, where)
        return value if type(value) is int else int(value)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ConfigurationError(f"expected a number, got {value!r}", source, where)
        x = value if type(value) is float else float(value)
        if not math.isfinite(x):
            raise ConfigurationError(f"expected a finite number, got {value!r}", source, where)
        return x
    if hint is str:
        if not isinstance(value, str):
            raise ConfigurationError(f"expected a string, got {value!r}", source, where)
        return value
    if origin is tuple:
        if hasattr(value, "tolist") and getattr(value, "ndim", 0) == 1:  # a numpy vector
            value = value.tolist()
        variable = len(args) == 2 and args[1] is Ellipsis
        nouns: dict[Any, str] = {float: "numbers", int: "integers", str: "strings",
                                 bool: "booleans"}
        noun = nouns.get(args[0] if args else None, "values")
        expected = f"a list of {noun}" if variable else f"a list of {len(args)} {noun}"
        if isinstance(value, str | bytes) or not isinstance(value, list | tuple):
            raise ConfigurationError(f"expected {expected}, got {value!r}", source, where)
        if variable:
            kinds = [args[0]] * len(value)
        else:
            kinds = list(args)
            if len(value) != len(kinds):
                raise ConfigurationError(f"expected {expected}, got {value!r}", source, where)
        return tuple(_coerce(k, v, source, f"{where}[{i}]")
                     for i, (k, v) in enumerate(zip(kinds, value, strict=True)))
    if hint is Any:
        return value
    if isinstance(hint, type):  # any other class: an instance of it
        if isinstance(value, hint):
            return value
        raise ConfigurationError(f"expected a {hint.__name__}, got {value!r}", source, where)
    raise ConfigurationError(f"unsupported field type {hint!r}", source, where)  # pragma: no cover


@typing.overload
def build(base: type[T], values: dict[str, Any], source: str | None = None,
          prefix: str = "") -> T: ...


@typing.overload
def build(base: T, values: dict[str, Any], source: str | None = None,
          prefix: str = "") -> T: ...


def build(base: Any, values: dict[str, Any], source: str | None = None,
          prefix: str = "") -> Any:
    """A validated dataclass: ``base`` (a class, or an instance to start from)
    with the fields of ``values``. Any error raised by the dataclass's own
    checks is re-raised as a ConfigurationError naming ``source``."""
    cls = base if isinstance(base, type) else type(base)
    converted = {k: coerce(cls, k, v, source, prefix) for k, v in values.items()}
    try:
        if isinstance(base, type):
            return base(**converted)
        return dataclasses.replace(base, **converted)  # type: ignore[type-var]
    except ConfigurationError as exc:
        if exc.source is None and (source is not None or prefix):
            key = None if exc.key is None else prefix + exc.key
            raise ConfigurationError(exc.message, source, key) from exc
        raise
    except GauchePinError as exc:
        raise ConfigurationError(str(exc), source, prefix.rstrip(".") or None) from exc
    except TypeError as exc:  # a required field is missing
        raise ConfigurationError(str(exc), source, prefix.rstrip(".") or None) from exc


# -- declared bounds -----------------------------------------------------------------

_META = "gauche_pin"


@dataclasses.dataclass(frozen=True)
class Bounds:
    """A field's unit and range (see the module docstring).

    Attributes:
        unit: the SI unit, as text (``"m/s"``, ``"N"``, ``""`` for none).
        ge, gt, le, lt: inclusive and strict lower and upper bounds (None:
            no bound).
        nonempty: for strings, whether ``""`` is refused.
    """

    unit: str = ""
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    nonempty: bool = False

    def violated(self, x: float) -> bool:
        """Whether the number ``x`` breaks a bound."""
        return ((self.ge is not None and not x >= self.ge)
                or (self.gt is not None and not x > self.gt)
                or (self.le is not None and not x <= self.le)
                or (self.lt is not None and not x < self.lt))

    def text(self) -> str:
        """The range in words: ``"in (0, 0.02] m/s"``, ``"≥ 0 N"``, ..."""
        low = (self.ge, "[") if self.ge is not None else (self.gt, "(")
        high = (self.le, "]") if self.le is not None else (self.lt, ")")
        unit = f" {self.unit}" if self.unit else ""
        if low[0] is not None and high[0] is not None:
            return f"in {low[1]}{low[0]:g}, {high[0]:g}{high[1]}{unit}"
        if low[0] is not None:
            return f"{'≥' if low[1] == '[' else '>'} {low[0]:g}{unit}"
        if high[0] is not None:
            return f"{'≤' if high[1] == ']' else '<'} {high[0]:g}{unit}"
        return "a number" + (f" [{self.unit}]" if self.unit else "")


def param(default: Any = dataclasses.MISSING, *, unit: str = "", ge: float | None = None,
          gt: float | None = None, le: float | None = None, lt: float | None = None,
          nonempty: bool = False, default_factory: Any = dataclasses.MISSING) -> Any:
    """A dataclass field with its unit and bounds (checked by :class:`Params`)."""
    meta = {_META: Bounds(unit, ge, gt, le, lt, nonempty)}
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def bounds_of(cls: type, name: str) -> Bounds:
    """The declared :class:`Bounds` of field ``name`` of dataclass ``cls``
    (an empty one when none is declared)."""
    for f in dataclasses.fields(cls):
        if f.name == name:
            return f.metadata.get(_META, Bounds())
    raise KeyError(name)


_PLAN: dict[type, list[tuple[str, Any, Bounds | None]]] = {}


def _plan(cls: type) -> list[tuple[str, Any, Bounds | None]]:
    """(name, resolved type, bounds) of the init fields, cached per class."""
    plan = _PLAN.get(cls)
    if plan is None:
        hints = _hints(cls)
        plan = [(f.name, hints[f.name], f.metadata.get(_META)) for f in dataclasses.fields(cls)
                if f.init]
        _PLAN[cls] = plan
    return plan


def _numbers(value: Any) -> list[float]:
    if isinstance(value, tuple):
        return [x for x in value if isinstance(x, int | float) and not isinstance(x, bool)]
    if isinstance(value, int | float) and not isinstance(value, bool):
        return [value]
    return []


def validate(obj: Any) -> None:
    """Check (and coerce in place) every init field of the frozen dataclass
    ``obj`` against its annotation and declared bounds.

    Raises:
        ConfigurationError: the first violation, naming the key, the value,
            the limit and the unit.
    """
    for name, hint, b in _plan(type(obj)):
        value = getattr(obj, name)
        coerced = _coerce(hint, value, None, name)
        if coerced is not value:
            object.__setattr__(obj, name, coerced)
        if b is None:
            continue
        if b.nonempty and coerced == "":
            raise ConfigurationError("must not be empty", key=name)
        for x in _numbers(coerced):
            if b.violated(x):
                raise ConfigurationError(f"must be {b.text()}, got {coerced!r}", key=name)


class Params:
    """Base of the frozen parameter dataclasses: ``__post_init__`` runs
    :func:`validate` (types and declared bounds), then :meth:`check`."""

    def __post_init__(self) -> None:
        validate(self)
        self.check()

    def check(self) -> None:
        """Cross-field checks of a subclass (raise ConfigurationError)."""
