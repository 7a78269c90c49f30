"""Shared fixtures: the two main gauche geometries and seeded random poses."""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
import pytest

import gauche_pin as gp
from gauche_pin.hardware import ForceCalibration, Reading, Robot


@pytest.fixture(scope="session")
def geometry() -> gp.Geometry:
    return gp.main_gauche()


@pytest.fixture(scope="session")
def printed() -> gp.Geometry:
    return gp.main_gauche(as_printed=True)


def random_coordinates(n: int, seed: int, geometry: gp.Geometry,
                       xy: float = 0.08, dz: float = 0.03, angle_deg: float = 15.0) -> np.ndarray:
    """(n, 6) seeded coordinates over the report's workspace: x, y ∈ ±8 cm,
    z within ±3 cm of nominal, each Euler angle within ±15°."""
    rng = np.random.default_rng(seed)
    z0 = geometry.nominal_pose.translation[2]
    c = np.empty((n, 6))
    c[:, :2] = rng.uniform(-xy, xy, (n, 2))
    c[:, 2] = z0 + rng.uniform(-dz, dz, n)
    c[:, 3:] = np.radians(rng.uniform(-angle_deg, angle_deg, (n, 3)))
    return c


def random_poses(n: int, seed: int, geometry: gp.Geometry, **kw: float) -> list[pin.SE3]:
    return [gp.pose_from_coordinates(c) for c in random_coordinates(n, seed, geometry, **kw)]


def pose_error(a: pin.SE3, b: pin.SE3) -> tuple[float, float]:
    """(position error [m], rotation error [rad]) between two poses."""
    dp = float(np.linalg.norm(a.translation - b.translation))
    dr = float(np.linalg.norm(pin.log3(a.rotation.T @ b.rotation)))
    return dp, dr


class InterfaceOnly(Robot):
    """A robot that offers nothing but the Robot interface (no truth, no
    emulator method): it forwards the abstract members to an emulator, as a
    driver forwards them to hardware."""

    def __init__(self, robot: Robot) -> None:
        self._robot = robot

    @property
    def geometry(self) -> gp.Geometry:
        return self._robot.geometry

    @property
    def time(self) -> float:
        return self._robot.time

    @property
    def link_period(self) -> float:
        return self._robot.link_period

    def read(self) -> Reading:
        self._check_open()
        return self._robot.read()

    def command_velocity(self, rho_dot: Any) -> Any:
        self._check_open()
        return self._robot.command_velocity(rho_dot)

    def command_position(self, rho: Any) -> Any:
        self._check_open()
        return self._robot.command_position(rho)

    def advance(self, duration: float) -> None:
        self._check_open()
        self._robot.advance(duration)

    @property
    def force_calibration(self) -> ForceCalibration:
        return self._robot.force_calibration

    def set_force_calibration(self, calibration: ForceCalibration) -> None:
        self._robot.set_force_calibration(calibration)
