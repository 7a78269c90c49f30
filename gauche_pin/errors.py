"""Every exception gauche_pin raises: the error catalogue.

Every error derives from :class:`GauchePinError` and mixes in the builtin
exception a caller would naturally catch (``ValueError`` for bad input,
``RuntimeError`` for a method that did not converge, ``ConnectionError`` for
a lost link, ...). Each carries the offending data as attributes, and its
message names the value and the limit that was violated.

Every class initialises through :meth:`GauchePinError.__init__` with its
message and its data as keywords; that is also how it pickles (across
processes, e.g. from a Dask worker or over the robot link), whatever its own
constructor's signature. This module imports nothing from the rest of the
package: the one object it refers to from above (a forward-kinematics
result) is typed by the small :class:`PoseResult` protocol.
"""

from __future__ import annotations

from typing import Any, Protocol

__all__ = [
    "AssemblyModeError",
    "ConfigurationError",
    "ContactNotFoundError",
    "ConvergenceError",
    "ForwardKinematicsError",
    "GauchePinError",
    "GeometryError",
    "InfeasibleLegLengthsError",
    "InputShapeError",
    "InputTypeError",
    "InvalidPoseError",
    "LinkError",
    "LinkTimeoutError",
    "MemoryLimitError",
    "MissingFileError",
    "MissingOptionalDependencyError",
    "NonFiniteError",
    "NotALineError",
    "NotARotationError",
    "OutputPathError",
    "PoseResult",
    "ProtocolError",
    "RobotClosedError",
    "SimulationDivergedError",
    "SingularPoseError",
    "StrokeLimitError",
    "StrokeLimitFKError",
    "SubspaceError",
    "TruthUnavailableError",
    "UnsafeMoveError",
    "ViewerClosedError",
    "WorkerError",
]


class PoseResult(Protocol):
    """What an error needs of a forward-kinematics result
    (:class:`gauche_pin.kinematics.FKResult`)."""

    @property
    def converged(self) -> bool: ...

    @property
    def residual(self) -> float: ...

    @property
    def iterations(self) -> int: ...

    @property
    def method(self) -> str: ...


def _rebuild(cls: type[GauchePinError], message: str, data: dict[str, Any]) -> GauchePinError:
    """Unpickle an error without calling its own constructor."""
    try:
        error = cls.__new__(cls)
    except TypeError:  # MemoryError's __new__ refuses a subclass laid out on Exception
        error = BaseException.__new__(cls)
    GauchePinError.__init__(error, message, **data)
    return error


class GauchePinError(Exception):
    """Base class of every error raised by gauche_pin.

    Args:
        message: the text of the error.
        **data: the offending values, set as attributes of the same names.
    """

    def __init__(self, message: str = "", /, **data: Any) -> None:
        Exception.__init__(self, message)
        for key, value in data.items():
            setattr(self, key, value)
        self._message = message
        self._data = data

    def __reduce__(self) -> Any:
        return (_rebuild, (type(self), self._message, self._data))


# -- bad input -----------------------------------------------------------------------


class InputShapeError(GauchePinError, ValueError):
    """An array argument has the wrong shape.

    Attributes:
        name: Name of the argument.
        shape: Shape that was received.
        expected: Shape that was expected, as text (``"(6, 3)"``, ``"(N, 3)"``).
    """

    name: str
    shape: tuple[int, ...]
    expected: str

    def __init__(self, name: str, shape: tuple[int, ...], expected: str) -> None:
        shape = tuple(shape)
        GauchePinError.__init__(self, f"{name} has shape {shape}, expected {expected}",
                                name=name, shape=shape, expected=expected)


class InputTypeError(GauchePinError, TypeError):
    """An argument is of the wrong type (text where numbers are expected, a
    missing reading, ...).

    Attributes:
        name: Name of the argument.
        value: What was received (its repr is in the message, shortened).
        expected: What was expected, as text (``"numbers"``, ``"a Reading"``).
    """

    name: str
    value: Any
    expected: str

    def __init__(self, name: str, value: Any, expected: str) -> None:
        shown = repr(value)
        if len(shown) > 80:
            shown = shown[:77] + "..."
        kind = getattr(getattr(value, "dtype", None), "name", None) or type(value).__name__
        GauchePinError.__init__(self, f"{name} must be {expected}, got {kind} {shown}",
                                name=name, value=value, expected=expected)


class NonFiniteError(GauchePinError, ValueError):
    """An argument holds NaN or an infinite value.

    Attributes:
        name: Name of the argument.
        value: The offending array or scalar.
    """

    name: str
    value: Any

    def __init__(self, name: str, value: Any) -> None:
        GauchePinError.__init__(self, f"{name} must be finite, got {value!r}", name=name,
                                value=value)


class NotARotationError(GauchePinError, ValueError):
    """A matrix given as a rotation is not in SO(3).

    Attributes:
        matrix: The matrix received.
        orthogonality_error: max |RᵀR − I|.
        determinant: det R.
        tolerance: The tolerance on the orthogonality error.
    """

    matrix: Any
    orthogonality_error: float
    determinant: float
    tolerance: float

    def __init__(self, matrix: Any, orthogonality_error: float, determinant: float,
                 tolerance: float) -> None:
        GauchePinError.__init__(
            self, "rotation matrix is not in SO(3): max|RᵀR − I| = "
            f"{orthogonality_error:.3g} (limit {tolerance:.1g}), det R = {determinant:.6g} "
            "(must be +1)", matrix=matrix, orthogonality_error=orthogonality_error,
            determinant=determinant, tolerance=tolerance)


class InvalidPoseError(GauchePinError, ValueError):
    """A pose is malformed (for example a 4×4 matrix whose last row is not 0 0 0 1)."""


class GeometryError(GauchePinError, ValueError):
    """A platform geometry is invalid (coincident joints, bad stroke, ...)."""


class NotALineError(GauchePinError, ValueError):
    """A 6-vector given as a line is not one (zero direction, or p·q ≠ 0).

    Attributes:
        index: Row of the offending line (0-based).
        value: The measured quantity (|p|, or |p·q|/(|p|·|q|)).
        limit: The limit it violates.
        what: Which condition failed.
    """

    index: int
    value: float
    limit: float
    what: str

    def __init__(self, index: int, value: float, limit: float, what: str) -> None:
        GauchePinError.__init__(self, f"line {index}: {what} = {value:.3g} (limit {limit:.3g})",
                                index=index, value=value, limit=limit, what=what)


class ConfigurationError(GauchePinError, ValueError):
    """A configuration file or parameter set is malformed.

    Attributes:
        message: The message without the source and key prefix.
        source: File (or other source) holding the configuration.
        key: The offending key, dotted for nested tables.
    """

    message: str
    source: str | None
    key: str | None

    def __init__(self, message: str, source: str | None = None, key: str | None = None) -> None:
        where = ""
        if source is not None:
            where += f"{source}: "
        if key is not None:
            where += f"key {key!r}: "
        GauchePinError.__init__(self, where + message, message=message, source=source, key=key)


class MissingFileError(GauchePinError, FileNotFoundError):
    """A file the library needs does not exist.

    Attributes:
        path: The missing path.
        what: What the file is (``"task file"``, ...).
        hint: What to give instead (the shipped task files' names, ...), or "".
    """

    path: str
    what: str
    hint: str

    def __init__(self, path: str, what: str = "file", hint: str = "") -> None:
        GauchePinError.__init__(self, f"{what} not found: {path}" + (f"; {hint}" if hint else ""),
                                path=path, what=what, hint=hint)


class OutputPathError(GauchePinError, OSError):
    """An output folder cannot take the results: a file in the way, a folder
    that cannot be created or written, or one that holds an earlier result
    (refused unless overwriting is asked for).

    Attributes:
        path: the path.
        reason: what is wrong, and what to do.
    """

    path: str
    reason: str

    def __init__(self, path: str, reason: str) -> None:
        GauchePinError.__init__(self, f"{path}: {reason}", path=path, reason=reason)


class MissingOptionalDependencyError(GauchePinError, ImportError):
    """An optional package is not installed.

    Attributes:
        package: the missing package's import name (``"meshcat"``); also
            ``name``, as for any ImportError.
        requirement: what to install (``"meshcat>=0.3.2,<0.4"``).
        feature: what needs it (``"the browser viewer"``).
    """

    package: str
    requirement: str
    feature: str

    def __init__(self, package: str, requirement: str,
                 feature: str = "the browser viewer") -> None:
        GauchePinError.__init__(
            self, f"{feature} needs {package}, which is not installed: "
            f"pip install '{requirement}'", package=package, requirement=requirement,
            feature=feature, name=package)


# -- limits ----------------------------------------------------------------------------


class StrokeLimitError(GauchePinError, ValueError):
    """A leg length lies outside the leg's stroke.

    Attributes:
        leg: Leg index, 1-based as in the report.
        value: The leg length [m].
        limits: The stroke (min, max) [m].
    """

    leg: int
    value: float
    limits: tuple[float, float]

    def __init__(self, leg: int, value: float, limits: tuple[float, float]) -> None:
        GauchePinError.__init__(
            self, f"leg {leg} length {value:.6g} m is outside its stroke "
            f"[{limits[0]:.6g}, {limits[1]:.6g}] m", leg=leg, value=value, limits=limits)


class SingularPoseError(GauchePinError, ValueError):
    """A pose is singular (or too close to it) for the requested operation.

    Attributes:
        condition_number: Condition number of the inverse Jacobian at the pose.
        limit: The largest condition number accepted.
        what: The operation, or ``""``.
    """

    condition_number: float
    limit: float
    what: str

    def __init__(self, condition_number: float, limit: float, what: str = "") -> None:
        prefix = f"{what}: " if what else ""
        GauchePinError.__init__(
            self, f"{prefix}pose is singular: condition number of the inverse Jacobian "
            f"{condition_number:.3g} exceeds {limit:.1g}", condition_number=condition_number,
            limit=limit, what=what)


class UnsafeMoveError(GauchePinError, RuntimeError):
    """A robot refused or stopped a move because it was unsafe.

    Attributes:
        reason: short machine-readable reason (``"out_of_stroke"``,
            ``"force"``, ``"timeout"``, ...).
        value: the offending value (a force [N], a length [m], a time [s]).
        limit: the limit it violates, same unit.
    """

    reason: str
    value: Any
    limit: Any

    def __init__(self, message: str, reason: str, value: Any = None, limit: Any = None) -> None:
        GauchePinError.__init__(self, message, reason=reason, value=value, limit=limit)


class AssemblyModeError(GauchePinError, ValueError):
    """A pose is outside the platform's working assembly mode (legs pointing
    up, platform upright, universal joints within ±90°: see
    :mod:`gauche_pin.kinematics.assembly`).

    Attributes:
        what: which pose (``"the guess"``, ...).
        mode: the condition it breaks (``"below_base"``, ``"upside_down"``,
            ``"joint_limit"``).
        legs: the legs (1-based) that break it; empty for ``"upside_down"``.
        description: the violation in words.
    """

    what: str
    mode: str
    legs: tuple[int, ...]
    description: str

    def __init__(self, what: str, mode: str, description: str, legs: tuple[int, ...] = (),
                 hint: str = "") -> None:
        tail = f"; {hint}" if hint else ""
        GauchePinError.__init__(
            self, f"{what} is outside the working assembly mode: {description}{tail}",
            what=what, mode=mode, legs=tuple(legs), description=description)


class MemoryLimitError(GauchePinError, MemoryError):
    """A computation would need more memory than it may take; it is refused
    before anything large is allocated.

    Attributes:
        what: the computation (``"an atlas of 5000 × 5000 poses"``).
        estimate: its estimated memory [B].
        limit: the memory it may take [B].
        source: where the limit comes from (``"half the available memory"``).
    """

    what: str
    estimate: float
    limit: float
    source: str

    def __init__(self, what: str, estimate: float, limit: float, source: str = "",
                 hint: str = "") -> None:
        where = f" ({source})" if source else ""
        tail = f"; {hint}" if hint else ""
        GauchePinError.__init__(
            self, f"{what} needs about {_bytes(estimate)} of memory, above the limit of "
            f"{_bytes(limit)}{where}{tail}", what=what, estimate=float(estimate),
            limit=float(limit), source=source)


def _bytes(n: float) -> str:
    """A size in bytes as text: 512 B, 3.1 MB, 24 GB (powers of 1000)."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} B"


class ContactNotFoundError(GauchePinError, RuntimeError):
    """A force-following run never made the contact it needs: its contact
    search went the whole guard distance without the force reaching the
    contact threshold, or the run stopped before enough contact to analyse.

    Attributes:
        reason: why the run ended (``"search exhausted"``, ``"time limit"``, ...).
        searched: distance the search went [m].
        search_distance: the search's guard distance [m].
        keys: the task file's keys to change (``"task.start"``, ...).
        source: the task file, or None for a task built in Python.
        log: the run's log (a :class:`~gauche_pin.tasks.log.RunLog`), or None.
    """

    reason: str
    searched: float
    search_distance: float
    keys: tuple[str, ...]
    source: str | None
    log: Any

    def __init__(self, message: str, reason: str, searched: float, search_distance: float,
                 keys: tuple[str, ...] = (), source: str | None = None, log: Any = None) -> None:
        where = f"{source}: " if source is not None else ""
        GauchePinError.__init__(self, where + message, reason=reason, searched=searched,
                                search_distance=search_distance, keys=tuple(keys),
                                source=source, log=log)


# -- numerical failures ----------------------------------------------------------------


class SimulationDivergedError(GauchePinError, FloatingPointError):
    """A simulation's state became NaN or infinite (a numerical blow-up).

    Attributes:
        time: Simulated time of the step that diverged [s].
        quantity: What was found non-finite (e.g. ``"leg forces"``).
        value: The offending values.
        limit: Text of the bound that was probably violated (e.g. the step
            size against its stability limit), or ``""``.
    """

    time: float
    quantity: str
    value: Any
    limit: str

    def __init__(self, time: float, quantity: str, value: Any, limit: str = "") -> None:
        hint = f"; {limit}" if limit else ""
        GauchePinError.__init__(
            self, f"simulation diverged at t = {time:.6g} s: {quantity} are not finite "
            f"({value!r}){hint}", time=time, quantity=quantity, value=value, limit=limit)


class SubspaceError(GauchePinError, ArithmeticError):
    """A canonical basis of a subspace could not be completed (NaN data, or
    a basis not orthonormal enough for its projector).

    Attributes:
        dimension: the subspace's dimension.
        found: how many basis vectors were found.
        tol: the tolerance used.
    """

    dimension: int
    found: int
    tol: float

    def __init__(self, dimension: int, found: int, tol: float) -> None:
        GauchePinError.__init__(self, f"canonical basis: found {found} of {dimension} vectors "
                                f"(tol = {tol:.3g})", dimension=dimension, found=found, tol=tol)


class ConvergenceError(GauchePinError, RuntimeError):
    """An iterative method did not converge."""


class ForwardKinematicsError(ConvergenceError):
    """Forward kinematics found no pose matching the leg lengths.

    Attributes:
        result: The last result reached (``converged`` is False), or None when
            the lengths were rejected before any iteration.
        reason: Short machine-readable reason (``"diverged"``,
            ``"max_iterations"``, ``"out_of_stroke"``, ``"infeasible"``).
    """

    result: PoseResult | None
    reason: str

    def __init__(self, message: str, result: PoseResult | None, reason: str) -> None:
        GauchePinError.__init__(self, message, result=result, reason=reason)


class InfeasibleLegLengthsError(ForwardKinematicsError, ValueError):
    """The leg lengths cannot be assembled, or are outside the strokes."""


class StrokeLimitFKError(InfeasibleLegLengthsError, StrokeLimitError):
    """Forward kinematics was given a leg length outside the stroke.

    Both an :class:`InfeasibleLegLengthsError` (so a
    :class:`ForwardKinematicsError`, with ``result`` None and ``reason``
    ``"out_of_stroke"``) and a :class:`StrokeLimitError` (``leg``, ``value``,
    ``limits``).
    """

    def __init__(self, leg: int, value: float, limits: tuple[float, float]) -> None:
        GauchePinError.__init__(
            self, f"forward kinematics: leg {leg} length {value:.6g} m is outside its stroke "
            f"[{limits[0]:.6g}, {limits[1]:.6g}] m", leg=leg, value=value, limits=limits,
            result=None, reason="out_of_stroke")


# -- robots and their links ------------------------------------------------------------


class LinkError(GauchePinError, ConnectionError):
    """The link to a robot is lost, refused or broken.

    Attributes:
        robot: which robot (``"tcp://127.0.0.1:8765"``, ``"emulator"``, ...).
        reason: short machine-readable reason (``"closed"``, ``"refused"``,
            ``"busy"``, ``"token"``, ``"protocol"``, ``"timeout"``, ...).
    """

    robot: str
    reason: str

    def __init__(self, message: str, robot: str = "", reason: str = "lost") -> None:
        where = f"{robot}: " if robot else ""
        GauchePinError.__init__(self, where + message, robot=robot, reason=reason)


class LinkTimeoutError(LinkError, TimeoutError):
    """A robot did not answer in time.

    Attributes:
        timeout: how long was waited [s].
    """

    timeout: float

    def __init__(self, message: str, robot: str = "", timeout: float = 0.0) -> None:
        where = f"{robot}: " if robot else ""
        GauchePinError.__init__(self, f"{where}{message} (no answer within {timeout:g} s)",
                                robot=robot, reason="timeout", timeout=timeout)


class RobotClosedError(LinkError):
    """A robot was used after :meth:`~gauche_pin.hardware.Robot.close`."""

    def __init__(self, robot: str = "") -> None:
        where = f"{robot}: " if robot else ""
        GauchePinError.__init__(self, f"{where}the robot is closed", robot=robot,
                                reason="closed")


class ProtocolError(GauchePinError, ValueError):
    """A malformed or unexpected message on the robot link's wire.

    Attributes:
        code: short machine-readable code (``"truncated"``, ``"magic"``,
            ``"unknown_type"``, ``"range"``, ``"token"``, ...).
        detail: what was wrong, with the value and the limit.
    """

    code: str
    detail: str

    def __init__(self, code: str, detail: str) -> None:
        GauchePinError.__init__(self, f"protocol error ({code}): {detail}", code=code,
                                detail=detail)


class TruthUnavailableError(GauchePinError, AttributeError):
    """A robot was asked for a ground truth it does not offer (a remote robot
    whose server withholds it).

    An AttributeError: the robot lacks the truth as it would lack an
    attribute, and ``isinstance(robot, SupportsTruth)``, which probes the
    protocol's members with ``hasattr`` (Python 3.11), answers instead of
    raising.

    Attributes:
        robot: which robot.
        what: what was asked (``"truth"``, ``"true_force_calibration"``).
    """

    robot: str
    what: str

    def __init__(self, robot: str = "", what: str = "truth") -> None:
        where = f"{robot}: " if robot else ""
        GauchePinError.__init__(self, f"{where}the robot offers no ground truth ({what})",
                                robot=robot, what=what, name=what)


class ViewerClosedError(GauchePinError, RuntimeError):
    """A closed :class:`~gauche_pin.viz.Viewer` was asked to draw."""


class WorkerError(GauchePinError, RuntimeError):
    """A process of a batch's pool died or was misused (see
    :func:`gauche_pin.tasks.batch.run_seeds`); the message says what to do."""
