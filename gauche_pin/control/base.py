"""Controller base class, registry and TOML loading.

A controller turns a :class:`~gauche_pin.hardware.Reading` into a
:class:`~gauche_pin.control.command.Command` once per cycle, through the
robot interface only. Each controller class has a frozen parameter dataclass
whose fields are the keys of its TOML table::

    [controller]
    type = "hybrid_force"        # the registry name of the class
    force_setpoint = 5.0         # [N]

    [controller.limits]          # nested parameter tables
    period = 0.016               # [s]

:func:`load_controller` builds the controller a file names, or a shipped
file (``controllers/*.toml``, installed with the package) by its name,
``load_controller("hybrid_force")``; an unknown type
or key, a wrong type or an out-of-range value raises a
:class:`~gauche_pin.errors.ConfigurationError` naming the file and the key.
"""

from __future__ import annotations

import abc
import math
from pathlib import Path
from typing import Any, ClassVar

from .._config import build, load_toml
from .._shipped import resolve
from ..errors import ConfigurationError
from ..families import main_gauche
from ..geometry import Geometry
from ..hardware.interface import Reading, Robot
from .command import Command

__all__ = ["CONTROLLERS", "PER_OBJECT_FRICTION", "Controller", "for_object", "link_limits",
           "load_controller"]

CONTROLLERS: dict[str, type[Controller]] = {}
"""Controller classes by registry name."""


class Controller(abc.ABC):
    """A controller of the platform's legs.

    Subclasses set ``kind`` (the registry name) and ``Params`` (their frozen
    parameter dataclass), and take ``(geometry, params)``.
    """

    kind: ClassVar[str] = ""
    Params: ClassVar[type]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.kind:
            CONTROLLERS[cls.kind] = cls

    def __init__(self, geometry: Geometry | None, params: Any) -> None:
        self.geometry = main_gauche() if geometry is None else geometry
        if not isinstance(params, self.Params):
            raise ConfigurationError(f"params must be {self.Params.__name__}, got "
                                     f"{type(params).__name__}")
        self.params = params

    @classmethod
    def from_params(cls, geometry: Geometry | None = None, **params: Any) -> Controller:
        """Build from keyword parameters (the fields of ``Params``)."""
        return cls(geometry, build(cls.Params, params))

    @classmethod
    def for_robot(cls, robot: Robot, **params: Any) -> Controller:
        """Build for ``robot`` from keyword parameters: its geometry, and the
        limits' period and latency its link's (``robot.link_period``,
        ``robot.order_latency``) unless given."""
        table = link_limits(params, robot.link_period, robot.order_latency)
        return cls(robot.geometry, build(cls.Params, table))

    @classmethod
    def from_toml(cls, path: str | Path, geometry: Geometry | None = None,
                  robot: Robot | None = None) -> Controller:
        """Build from a TOML file's ``[controller]`` table (its ``type`` must
        name this class, or be absent), for ``robot`` when given (see
        :func:`load_controller`)."""
        controller = load_controller(path, geometry, robot)
        if not isinstance(controller, cls):
            raise ConfigurationError(f"the file describes a {type(controller).kind!r} "
                                     f"controller, not {cls.kind!r}", str(path), "controller.type")
        return controller

    @abc.abstractmethod
    def update(self, reading: Reading) -> Command:
        """The order for this cycle; never raises for a numerical failure."""

    def reset(self) -> None:  # noqa: B027 - optional hook
        """Forget the controller's state (estimates, modes, warm starts)."""


def controller_from_table(table: dict[str, Any], geometry: Geometry | None = None,
                          source: str | None = None, prefix: str = "controller.") -> Controller:
    """A controller from a ``[controller]`` table (``type`` plus parameters)."""
    if not isinstance(table, dict):
        raise ConfigurationError(f"must be a table, got {table!r}", source, prefix.rstrip("."))
    values = dict(table)
    kind = values.pop("type", None)
    if not isinstance(kind, str) or kind not in CONTROLLERS:
        raise ConfigurationError(
            f"unknown controller type {kind!r}; known: {', '.join(sorted(CONTROLLERS))}",
            source, prefix + "type")
    cls = CONTROLLERS[kind]
    params: Any = build(cls.Params, values, source, prefix)
    try:  # checks against the platform's hardware (geometry.legs) happen here
        return cls(geometry, params)
    except ConfigurationError as exc:
        if exc.source is not None:
            raise
        key = prefix + exc.key if exc.key is not None else prefix.rstrip(".")
        raise ConfigurationError(exc.message, source, key) from exc


def link_limits(table: dict[str, Any], period: float, latency: float,
                source: str | None = None, prefix: str = "") -> dict[str, Any]:
    """A controller's table with its ``limits`` period and latency set to a
    link's, ``period`` [s] and ``latency`` [s], unless it gives them; a
    period it gives must be the link's.

    Raises:
        ConfigurationError: ``limits`` is not a table, or names another
            period.
    """
    out = dict(table)
    given = out.get("limits", {})
    if not isinstance(given, dict):
        raise ConfigurationError("must be a table", source, prefix + "limits")
    limits = dict(given)
    limits.setdefault("period", period)
    limits.setdefault("latency", latency)
    if abs(limits["period"] - period) > 1e-12:
        raise ConfigurationError(f"the control period must be the link's {period} s, got "
                                 f"{limits['period']!r}", source, prefix + "limits.period")
    out["limits"] = limits
    return out


def load_controller(path: str | Path, geometry: Geometry | None = None,
                    robot: Robot | None = None) -> Controller:
    """The controller of a TOML file's ``[controller]`` table; for ``robot``
    when given (its geometry, and its link's period and latency unless the
    file gives them, see :func:`link_limits`).

    Args:
        path: a controller or task file, or the name of a shipped one
            (``"hybrid_force"``, ``"contour_wood"``: any shipped
            ``controllers/*.toml`` holding a ``[controller]`` table).
        geometry: the platform (default the robot's, else the main gauche).
        robot: the robot the controller will drive.

    Raises:
        MissingFileError: neither a file nor a shipped name (the message
            lists the shipped ones).
        ConfigurationError: a malformed file, with the file and key named.
    """
    path = resolve(path, "controller", "controller file", "load_controller(NAME)")
    data = load_toml(path, "controller file")
    if "controller" not in data:
        raise ConfigurationError("missing [controller] table", str(path), "controller")
    table = data["controller"]
    if isinstance(table, dict):
        table = for_object(table, None, str(path))
    if robot is not None:
        if not isinstance(table, dict):
            raise ConfigurationError("must be a table", str(path), "controller")
        table = link_limits(table, robot.link_period, robot.order_latency, str(path),
                            "controller.")
        geometry = robot.geometry if geometry is None else geometry
    return controller_from_table(table, geometry, str(path))


PER_OBJECT_FRICTION = "friction_estimate_by_object"
"""A controller file's table of μ̂ per object (object name → μ̂, see
:func:`for_object`)."""


def for_object(table: dict[str, Any], handled: str | None, source: str | None = None
               ) -> dict[str, Any]:
    """A controller file's ``[controller]`` table for a run on the object
    ``handled`` (a name of :data:`~gauche_pin.simulation.outline.OUTLINES`,
    or None): its :data:`PER_OBJECT_FRICTION` table checked and removed, and
    the entry of ``handled``, when it has one, as ``friction_estimate``. An
    operator sets one μ̂ per run (§2.5) and knows which object is on the
    platform.

    Raises:
        ConfigurationError: not a table, an unknown object, or a μ̂ that is
            not a finite number ≥ 0, naming the key.
    """
    if PER_OBJECT_FRICTION not in table:
        return table
    from ..simulation.outline import OUTLINES  # the scene layer, only when a file has one

    out = dict(table)
    by_object = out.pop(PER_OBJECT_FRICTION)
    key = f"controller.{PER_OBJECT_FRICTION}"
    if not isinstance(by_object, dict):
        raise ConfigurationError(f"must be a table of object name → μ̂, got {by_object!r}",
                                 source, key)
    for name, mu in by_object.items():
        if name not in OUTLINES:
            raise ConfigurationError(f"unknown object {name!r}; known: {', '.join(OUTLINES)}",
                                     source, f"{key}.{name}")
        if isinstance(mu, bool) or not isinstance(mu, int | float) \
                or not math.isfinite(mu) or mu < 0.0:
            raise ConfigurationError(f"μ̂ of {name} must be a finite number ≥ 0, got {mu!r}",
                                     source, f"{key}.{name}")
    if handled is not None and handled in by_object:
        out["friction_estimate"] = float(by_object[handled])
    return out
