"""Input validation shared by the public functions (internal)."""

from __future__ import annotations

import math
import typing
from typing import Any

import numpy as np
import pinocchio as pin

from .errors import (
    ConfigurationError,
    InputShapeError,
    InputTypeError,
    InvalidPoseError,
    NonFiniteError,
    NotARotationError,
)

ROTATION_TOLERANCE = 1e-8
"""Largest accepted max|RᵀR − I| for a matrix given as a rotation."""

_EYE3 = np.eye(3)


def as_array(value: Any, name: str, shape: tuple[int | None, ...]) -> np.ndarray:
    """Return ``value`` as a finite float array of the given shape.

    ``None`` in ``shape`` accepts any size along that axis.

    Raises:
        InputShapeError: wrong number of dimensions or wrong size.
        InputTypeError: the right shape, but not numbers (text, ...).
        NonFiniteError: NaN or inf anywhere.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        got = np.shape(value) if _has_shape(value) else ()
        if len(got) == len(shape) and all(s is None or s == n
                                          for s, n in zip(shape, got, strict=True)):
            raise InputTypeError(name, value, f"numbers, shape {_shape_text(shape)}") from exc
        raise InputShapeError(name, got, _shape_text(shape)) from exc
    if arr.ndim != len(shape) or any(
        s is not None and s != n for s, n in zip(shape, arr.shape, strict=True)
    ):
        raise InputShapeError(name, arr.shape, _shape_text(shape))
    if not np.isfinite(arr).all():
        raise NonFiniteError(name, value)
    return arr


def frozen_array(value: Any, name: str, shape: tuple[int | None, ...]) -> np.ndarray:
    """A validated (see :func:`as_array`), read-only float copy of ``value``."""
    arr = np.array(as_array(value, name, shape), dtype=float)
    arr.setflags(write=False)
    return arr


def as_scalar(value: Any, name: str) -> float:
    """Return ``value`` as a finite float."""
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        shape = np.shape(value) if _has_shape(value) else ()
        raise InputShapeError(name, shape, "a scalar") from exc
    if not np.isfinite(x):
        raise NonFiniteError(name, value)
    return x


def as_positive(value: Any, name: str, unit: str = "", *, allow_zero: bool = False) -> float:
    """Return ``value`` as a finite float > 0 (≥ 0 with ``allow_zero``) [``unit``].

    Raises:
        NonFiniteError, InputShapeError: not a finite scalar.
        ConfigurationError: out of range (the message names the value, its
            unit and the limit).
    """
    x = as_scalar(value, name)
    if x < 0.0 or (x == 0.0 and not allow_zero):
        shown = f"{x:g} {unit}" if unit else f"{x:g}"
        raise ConfigurationError(f"{name} = {shown} must be {'≥' if allow_zero else '>'} 0",
                                 key=name)
    return x


@typing.overload
def readonly(value: None, dtype: Any = float) -> None: ...


@typing.overload
def readonly(value: Any, dtype: Any = float) -> np.ndarray: ...


def readonly(value: Any, dtype: Any = float) -> np.ndarray | None:
    """A read-only copy of ``value`` as an array, or None for None (no
    validation: for values already checked, or computed)."""
    if value is None:
        return None
    out = np.array(value, dtype=dtype)
    out.setflags(write=False)
    return out


def check_rotation(R: np.ndarray, tolerance: float = ROTATION_TOLERANCE) -> None:
    """Raise :class:`NotARotationError` unless ``R`` (3×3, finite) is in SO(3)."""
    err = float(np.abs(R.T @ R - _EYE3).max())
    if err > tolerance:
        raise NotARotationError(R.copy(), err, float(np.linalg.det(R)), tolerance)
    det = R[0, 0] * (R[1, 1] * R[2, 2] - R[1, 2] * R[2, 1]) - R[0, 1] * (
        R[1, 0] * R[2, 2] - R[1, 2] * R[2, 0]
    ) + R[0, 2] * (R[1, 0] * R[2, 1] - R[1, 1] * R[2, 0])
    if det < 0.0:
        raise NotARotationError(R.copy(), err, float(det), tolerance)


def as_rotation(value: Any, name: str = "rotation") -> np.ndarray:
    """Return ``value`` as a validated 3×3 rotation matrix."""
    R = as_array(value, name, (3, 3))
    check_rotation(R)
    return R


def split_pose(pose: Any, name: str = "pose") -> tuple[np.ndarray, np.ndarray]:
    """Return (position (3,), rotation (3, 3)) of a validated pose.

    Accepts a :class:`pinocchio.SE3` or a 4×4 homogeneous matrix. The
    rotation must be in SO(3) within :data:`ROTATION_TOLERANCE`.
    """
    if isinstance(pose, pin.SE3):
        H = pose.homogeneous
    else:
        H = as_array(pose, name, (4, 4))
        if np.abs(H[3] - (0.0, 0.0, 0.0, 1.0)).max() > 0.0:
            raise InvalidPoseError(f"{name}: last row of a homogeneous matrix must be "
                                   f"[0, 0, 0, 1], got {H[3].tolist()}")
    if not np.isfinite(H).all():
        raise NonFiniteError(name, H)
    R = H[:3, :3]
    check_rotation(R)
    return H[:3, 3], R


def as_se3(pose: Any, name: str = "pose") -> pin.SE3:
    """Return a validated copy of ``pose`` as a :class:`pinocchio.SE3`."""
    p, R = split_pose(pose, name)
    return pin.SE3(np.array(R), np.array(p))


def _has_shape(value: Any) -> bool:
    try:
        np.shape(value)
    except Exception:
        return False
    return True


def _shape_text(shape: tuple[int | None, ...]) -> str:
    parts = ["N" if s is None else str(s) for s in shape]
    if len(parts) == 1:
        return f"({parts[0]},)"
    return "(" + ", ".join(parts) + ")"


def is_number(value: Any, low: float = -math.inf, strict: bool = False) -> bool:
    """Whether ``value`` is a finite real (not a bool) ≥ ``low`` (> when ``strict``)."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        return False
    return value > low if strict else value >= low


def is_vector(value: Any, n: int = 3) -> bool:
    """Whether ``value`` is a sequence of ``n`` finite reals."""
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return v.shape == (n,) and bool(np.all(np.isfinite(v)))


def as_seconds(value: Any, key: str = "duration") -> float:
    """A duration [s] as a float ≥ 0: a real number (not a string, a bool or
    an array).

    Raises:
        ConfigurationError: not a number, or negative.
        NonFiniteError: NaN or infinite.
    """
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ConfigurationError(f"{key} must be a number of seconds, got {value!r}", key=key)
    d = as_scalar(value, key)
    if d < 0.0:
        raise ConfigurationError(f"{key} must be ≥ 0 s, got {d!r}", key=key)
    return d


def as_seed(seed: Any, key: str = "seed") -> int:
    """A random generator's seed: an integer ≥ 0 (not a bool).

    Raises:
        ConfigurationError: anything else, naming the value.
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ConfigurationError(f"{key} must be an integer ≥ 0, got {seed!r}", key=key)
    return int(seed)
