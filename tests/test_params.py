"""One validation kit: every parameter class declares its units and bounds
once, on its fields, and the kit enforces them (gauche_pin._config)."""

from __future__ import annotations

import dataclasses
import importlib
import math
import pkgutil
import typing
from typing import Any

import pytest

import gauche_pin
import gauche_pin as gp
from gauche_pin._config import Bounds, Params, bounds_of, param, validate


def _all_params() -> list[type]:
    for m in pkgutil.walk_packages(gauche_pin.__path__, "gauche_pin."):
        if not m.name.startswith("gauche_pin.viz") and not m.name.endswith("__main__"):
            importlib.import_module(m.name)
    found: list[type] = []
    todo = list(Params.__subclasses__())
    while todo:
        cls = todo.pop()
        if dataclasses.is_dataclass(cls) and cls not in found:
            found.append(cls)
        todo += cls.__subclasses__()
    return sorted(found, key=lambda c: f"{c.__module__}.{c.__qualname__}")


PARAMS = _all_params()

REQUIRED: dict[str, dict[str, Any]] = {  # the classes whose fields have no default
    "ObjectScene": {"object": "wooden_block", "tool_position": (0.0, -0.0225, 0.5249)},
    "CrankScene": {"centre": (0.0, 0.03, 0.5099)},
    "CalibrationParams": {"mass": 2.0},  # the known mass: none given is refused
}


def _default(cls: type) -> Any:
    return cls(**REQUIRED.get(cls.__name__, {}))


def test_the_parameter_classes_all_use_the_kit() -> None:
    names = {c.__name__ for c in PARAMS}
    assert {"LegSpec", "EmulatorParams", "LimitParams", "CycleParams", "HybridForceParams",
            "JointPositionParams", "CartesianPositionParams", "VelocityParams", "TaskParams",
            "ContourParams", "CrankParams", "ObjectScene", "CrankScene",
            "DynamicsParams"} <= names


def _violations(bounds: Bounds, integer: bool) -> list[tuple[str, float]]:
    """Values just beyond each declared bound."""
    out = []
    for name, edge, side in (("ge", bounds.ge, -1), ("gt", bounds.gt, 0),
                             ("le", bounds.le, +1), ("lt", bounds.lt, 0)):
        if edge is None:
            continue
        if integer:
            value: float = int(edge) + side if side else int(edge)
        else:
            value = edge + side * max(1e-9, abs(edge) * 1e-6)
        out.append((name, value))
    return out


def _kind(cls: type, name: str) -> tuple[Any, bool, Any]:
    """(the number type, whether it is a tuple of them, the non-None type)."""
    hint = typing.get_type_hints(cls)[name]
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    inner = args[0] if args and typing.get_origin(hint) is not tuple else hint
    is_tuple = typing.get_origin(inner) is tuple
    return (typing.get_args(inner)[0] if is_tuple else inner), is_tuple, inner


CASES = [(cls, f.name) for cls in PARAMS for f in dataclasses.fields(cls)
         if f.init and _violations(bounds_of(cls, f.name), False)
         and _kind(cls, f.name)[0] in (int, float)]


def test_the_bounds_cases_are_many() -> None:
    assert len(CASES) >= 60


@pytest.mark.parametrize(("cls", "name"), CASES,
                         ids=[f"{c.__name__}.{n}" for c, n in CASES])
def test_every_declared_bound_is_enforced_naming_the_key(cls: type, name: str) -> None:
    default = _default(cls)  # the defaults satisfy every bound and check
    b = bounds_of(cls, name)
    element, is_tuple, inner = _kind(cls, name)
    for kind, value in _violations(b, element is int):
        if is_tuple:
            current = getattr(default, name) or tuple(0.0 for _ in typing.get_args(inner))
            bad: Any = (value, *tuple(current)[1:])
        else:
            bad = value
        with pytest.raises(gp.ConfigurationError) as info:
            dataclasses.replace(default, **{name: bad})
        assert info.value.key == name, (kind, bad, str(info.value))
        assert b.text() in str(info.value) and repr(bad) in str(info.value)
        assert isinstance(info.value, ValueError)


def test_types_are_coerced_and_checked_from_the_annotations() -> None:
    @dataclasses.dataclass(frozen=True)
    class Sample(Params):
        speed: float = param(0.01, unit="m/s", gt=0.0, le=0.02)
        counts: tuple[int, int] = param((1, 2), ge=0)
        name: str = param("x", nonempty=True)
        delays: tuple[float, ...] = param((), unit="s", ge=0.0)

    s = Sample(counts=[3, 4], delays=[0, 0.5])  # TOML gives lists, and ints for floats
    assert s.counts == (3, 4) and s.delays == (0.0, 0.5) and type(s.delays[0]) is float
    assert s.delays == (0.0, 0.5)
    for changes, key, text in (({"speed": 0.03}, "speed", "in (0, 0.02] m/s, got 0.03"),
                               ({"speed": math.nan}, "speed", "finite"),
                               ({"speed": "fast"}, "speed", "expected a number"),
                               ({"speed": True}, "speed", "expected a number"),
                               ({"counts": (1, -1)}, "counts", "≥ 0"),
                               ({"counts": (1, 2.5)}, "counts[1]", "integer"),
                               ({"counts": (1,)}, "counts", "2 integers"),
                               ({"name": ""}, "name", "empty"),
                               ({"delays": (0.1, -0.1)}, "delays", "≥ 0 s")):
        with pytest.raises(gp.ConfigurationError) as info:
            dataclasses.replace(s, **changes)
        assert info.value.key == key and text in str(info.value), str(info.value)
    validate(s)  # a valid instance validates again
    object.__setattr__(s, "speed", -1.0)  # corrupted behind the kit's back ...
    with pytest.raises(gp.ConfigurationError, match="speed"):
        validate(s)  # ... is found
    assert Bounds(unit="N", ge=0.0).text() == "≥ 0 N"
    assert Bounds(gt=0.0, lt=3.14159).text() == "in (0, 3.14159)"
    assert Bounds(le=1.0).text() == "≤ 1"
