"""The report's Cartesian force-feedback controller as a QP (RR-1003 §2.2, Fig. 2.1).

One cycle of :meth:`HybridForceController.update`, term by term with
Fig. 2.1:

1. **ρ → X**: forward kinematics of the measured leg lengths, warm-started
   from the previous cycle ("module de cinématique directe");
2. **f → F**: F = J⁻ᵗ·f, the wrench of the measured leg forces
   ("inverse transposée de la matrice jacobienne"); a leg whose reading is
   saturated, or a glitch with glitch rejection, keeps its last good force
   (§2.4.1, :class:`~gauche_pin.control.estimation.GlitchFilter`);
3. **F → F_c**: minus the weight of the moving mass (calibrated M, G,
   §2.4.2) and "corrected by an estimate of the friction force" with μ̂
   ("module de correction de force"); F_c is the force the robot exerts on
   its environment (for planar tasks, its projection on the task plane);
4. **V_n = c_p (F_d − ‖F_c‖) F_c/‖F_c‖**, saturated so that ‖V_n‖ ≤ V_d
   ("module de saturation");
5. **T_t**: the tangent direction orthogonal to F_c ("module orthogonal ⊥"):
   for planar tasks ±(n × F_c) chosen by the rotation sense, for spatial
   tasks the projection of the insertion axis;
6. **V_t = √(V_d² − V_n²)·T_t**;
7. **ρ̇ = J⁻¹·(V_n + V_t)**, here the solution of the leg-speed QP of
   :mod:`gauche_pin.control.leg_qp`, which tracks that twist (plus holds on
   the orientation, and on the height for planar tasks) under the jacks'
   speed limit, the predicted leg forces within the sensor and actuator
   limits, the strokes and the workspace.

The selection between force-controlled and motion-controlled directions is
thus re-chosen at every force measurement, as the report describes ("un
contrôleur hybride dont la matrice de sélection est ajustée automatiquement
à chaque mesure de forces").

Modes: a **search** moves with an initial velocity, guarded by a distance,
until ‖F_c‖ exceeds the contact threshold; in **contact** the law above
runs; when ‖F_c‖ falls under the lost threshold the controller is **lost**
and asks a hook (:attr:`HybridForceController.on_lost_contact`) for a
recovery velocity -- the tasks implement the report's strategies there
(Figs 2.13-2.14). A failed estimate or QP gives a safe stop (zero speeds)
with a status, never an exception.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from .._checks import is_number, split_pose
from .._config import param
from ..errors import ConfigurationError
from ..geometry import Geometry
from ..hardware.interface import Reading
from .command import Command, Mode, Status
from .cycle import ZERO3, CycleParams, QPController, nominal_moving_mass

__all__ = ["ContactState", "HybridForceController", "HybridForceParams", "nominal_moving_mass"]


@dataclasses.dataclass(frozen=True)
class HybridForceParams(CycleParams):
    """Parameters of :class:`HybridForceController` (the keys of its TOML table).

    Attributes:
        force_setpoint: F_d [N] (§2.5: 4.5-5 N).
        force_gain: c_p [m/(s·N)], the proportional force gain.
        speed: V_d [m/s] (§2.5: 0.03-0.04 cm/s).
        task: ``"planar"`` (contour following, the force in the plane
            normal to ``plane_normal``) or ``"spatial"`` (assembly).
        plane_normal: normal of the task plane, world axes.
        rotation_sense: +1 or −1, the sense of travel of planar tasks: the
            tangent is sense·(plane_normal × F_c).
        insertion_axis: spatial tasks move along this axis projected
            orthogonally to F_c (world axes).
        contact_threshold: ‖F_c‖ [N] above which contact is made.
        lost_threshold: ‖F_c‖ [N] under which contact is lost.
        confirm_cycles: consecutive fresh readings a threshold must be
            crossed on before the mode changes (one glitched reading cannot
            make or break a contact, nor one reading seen twice); meanwhile
            the current mode's law goes on.
        search_velocity: initial search velocity of C, world axes [m/s];
            zeros start in contact mode.
        search_distance: guard distance of the search [m].
        friction_estimate: μ̂, the dry-friction estimate (§2.2, §2.7).
        orientation_gain: gain holding the orientation of the first cycle [1/s].
        height_gain: gain holding planar tasks in their plane [1/s].

    And those of :class:`~gauche_pin.control.cycle.CycleParams` (moving
    mass, glitch rejection, solver, FK tolerance, limits).
    """

    force_setpoint: float = param(5.0, unit="N", gt=0.0)
    force_gain: float = param(1e-3, unit="m/(s·N)", gt=0.0)
    speed: float = param(4e-4, unit="m/s", gt=0.0)
    task: Literal["planar", "spatial"] = "planar"
    plane_normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    rotation_sense: Literal[1, -1] = 1
    insertion_axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    contact_threshold: float = param(1.0, unit="N", gt=0.0)
    lost_threshold: float = param(0.5, unit="N", ge=0.0)
    confirm_cycles: int = param(2, ge=1, le=100)
    search_velocity: tuple[float, float, float] = param((0.0, 0.0, 0.0), unit="m/s")
    search_distance: float = param(0.02, unit="m", gt=0.0)
    friction_estimate: float = param(0.0, ge=0.0)
    orientation_gain: float = param(2.0, unit="1/s", ge=0.0)
    height_gain: float = param(2.0, unit="1/s", ge=0.0)

    def check(self) -> None:
        if self.lost_threshold > self.contact_threshold:
            raise ConfigurationError(f"must not exceed contact_threshold = "
                                     f"{self.contact_threshold!r} N, got {self.lost_threshold!r}",
                                     key="lost_threshold")
        for key in ("plane_normal", "insertion_axis"):
            if float(np.linalg.norm(getattr(self, key))) <= 1e-9:
                raise ConfigurationError(f"must be a non-zero 3-vector, got "
                                         f"{getattr(self, key)!r}", key=key)
        if self.task == "planar":
            n = np.asarray(self.plane_normal, dtype=float)
            along = float(np.dot(self.search_velocity, n) / np.linalg.norm(n))
            if abs(along) > 1e-12:
                raise ConfigurationError(
                    f"must lie in the task plane (orthogonal to plane_normal) for planar tasks, "
                    f"got {self.search_velocity!r}", key="search_velocity")
        limits = self.limits
        if limits.max_leg_speed is not None:  # once resolved against the hardware
            vmax = limits.max_leg_speed
            if self.speed > vmax:
                raise ConfigurationError(f"must not exceed the leg speed limit {vmax:g} m/s, "
                                         f"got {self.speed!r}", key="speed")
            if float(np.linalg.norm(self.search_velocity)) > vmax:
                raise ConfigurationError(f"must not exceed the leg speed limit {vmax:g} m/s, "
                                         f"got {self.search_velocity!r}", key="search_velocity")
        if limits.is_resolved and self.force_setpoint >= limits.force_limit:
            raise ConfigurationError(f"must be below the force limit {limits.force_limit:g} N, "
                                     f"got {self.force_setpoint!r}", key="force_setpoint")


@dataclasses.dataclass(frozen=True)
class ContactState:
    """What the controller's hooks are told.

    Attributes:
        t: time of the reading [s].
        pose: the estimated platform pose.
        mode: the current mode (``contact`` or ``lost``).
        since: when that mode began [s].
        origin: (3,) position of C when it began [m] (for ``lost``: where the
            contact was lost).
        normal: (3,) the last contact-force direction (robot on environment,
            unit, world axes).
        tangent: (3,) the last tangent of travel (unit; zeros if none).
        force: (3,) the current F_c [N].
        travel: (3,) the direction C actually moved along in contact over its
            last complete :data:`TRAVEL_WINDOW` of motion (unit, world axes;
            zeros before C has moved that far in contact). Unlike ``tangent``, one
            cycle's force direction cannot turn it: a glitch, or the dynamic
            forces of a contact breaking at a corner, make the last tangent
            point anywhere, never the path.
    """

    t: float
    pose: pin.SE3
    mode: Mode
    since: float
    origin: np.ndarray
    normal: np.ndarray
    tangent: np.ndarray
    force: np.ndarray
    travel: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))


TRAVEL_WINDOW = 3e-3
"""The motion in contact [m] over which :attr:`ContactState.travel` is
measured, block by block (the last complete block counts): above the pose
jitter (tens of µm) and above the wander of a law at a corner behind a deep
order stack (3 s of backlog at 0.4 mm/s is 1.2 mm; measured on the fitted
``hardware_1989``, where a 1 mm window sent the search the wrong way), and
below a contour's straight parts (tens of mm)."""


def push_along_last_normal(state: ContactState, speed: float) -> np.ndarray:
    """Default recovery: move towards where the contact was, along the last
    force direction, at the task speed [m/s]."""
    return speed * state.normal


class HybridForceController(QPController):
    """The hybrid force/position controller of RR-1003 §2.2 as a QP.

    Args:
        geometry: the platform (default the main gauche).
        params: :class:`HybridForceParams`; or build with
            :meth:`from_params` / :meth:`from_toml`.

    Attributes:
        on_lost_contact: hook ``f(ContactState) -> (3,) velocity [m/s] or
            None`` called each cycle while contact is lost; None stops with
            status ``lost_contact``. Default: back along the last normal at
            V_d.
        contact_direction: optional hook ``f(ContactState) -> (3,) unit
            vector or None`` called each contact cycle: a direction to use
            instead of F_c/‖F_c‖ for the force-controlled direction (the line
            fit of §2.5 uses it); None keeps the measured one.
    """

    kind = "hybrid_force"
    Params = HybridForceParams
    params: HybridForceParams

    def __init__(self, geometry: Geometry | None = None,
                 params: HybridForceParams | None = None) -> None:
        super().__init__(geometry, HybridForceParams() if params is None else params)
        p = self.params
        n = np.asarray(p.plane_normal, dtype=float)
        self.plane_normal = n / np.linalg.norm(n)
        a = np.asarray(p.insertion_axis, dtype=float)
        self.insertion_axis = a / np.linalg.norm(a)
        self._planar = p.task == "planar"
        self._sense_normal = tuple((p.rotation_sense * self.plane_normal).tolist())
        self._normal_tuple = tuple(self.plane_normal.tolist())
        self._axis_tuple = tuple(self.insertion_axis.tolist())
        self.on_lost_contact: Callable[[ContactState], np.ndarray | None] | None = (
            lambda state: push_along_last_normal(state, self.params.speed))
        self.contact_direction: Callable[[ContactState], np.ndarray | None] | None = None
        self.reset()

    # -- state ------------------------------------------------------------------

    def reset(self, pose: Any = None) -> None:
        """Start again (from ``pose``, default nominal): search mode if a
        search velocity is set, else contact."""
        super().reset(pose)
        search = np.asarray(self.params.search_velocity, dtype=float)
        self.mode = Mode.SEARCH if np.linalg.norm(search) > 0.0 else Mode.CONTACT
        self.search_velocity = search
        self.search_distance = self.params.search_distance
        self.search_origin: np.ndarray | None = None
        self.reference: pin.SE3 | None = None
        self._normal = (0.0, 0.0, 0.0)
        self._tangent: tuple[float, float, float] | None = None
        self._streak = 0
        self._streak_t = math.nan  # the sample time last counted
        self.since = 0.0
        self.origin = np.zeros(3)
        self._anchor: tuple[float, float, float] | None = None  # the travel window's start
        self._travel = np.zeros(3)

    def set_reference(self, pose: Any) -> None:
        """Hold this pose's orientation (and, for planar tasks, its height
        along the plane normal) from now on; by default the first estimated
        pose is held."""
        p, R = split_pose(pose)
        T = pin.SE3(R, p)
        self.reference = T
        self._held = (T.translation.copy(), T.rotation.T.copy())

    def start_search(self, velocity: Any, distance: float | None = None) -> None:
        """Switch to search mode from the current position (for tasks).

        Args:
            velocity: (3,) search velocity of C, world axes [m/s], within the
                leg speed limit (and in the task plane for planar tasks).
            distance: guard distance [m] (default ``params.search_distance``).

        Raises:
            ConfigurationError: a bad velocity or distance.
        """
        v = np.asarray(velocity, dtype=float)
        limit = self.params.limits.speed_limit
        if v.shape != (3,) or not np.all(np.isfinite(v)) or float(np.linalg.norm(v)) > limit:
            raise ConfigurationError(f"search velocity must be a finite 3-vector within the "
                                     f"leg speed limit {limit} m/s, got {velocity!r}",
                                     key="velocity")
        if self._planar and abs(float(v @ self.plane_normal)) > 1e-12:
            raise ConfigurationError(f"search velocity must lie in the task plane, got "
                                     f"{velocity!r}", key="velocity")
        if distance is not None and not is_number(distance, 0.0, strict=True):
            raise ConfigurationError(f"search distance must be a number > 0 m, got "
                                     f"{distance!r}", key="distance")
        self._enter(Mode.SEARCH)
        self.search_velocity = v
        self.search_origin = None
        if distance is not None:
            self.search_distance = float(distance)

    # -- the cycle --------------------------------------------------------------

    def law(self, reading: Reading, pose: pin.SE3, forces: np.ndarray, wrench: np.ndarray,
            glitches: np.ndarray, t0: float) -> Command:
        """Steps 3-7 of Fig. 2.1 (see the module docstring)."""
        p = self.params
        H = pose.homogeneous
        if self.reference is None:
            self.reference = pin.SE3(pose)
            self._held = (H[:3, 3].copy(), H[:3, :3].T.copy())
        position = H[:3, 3]
        # Scalar arithmetic: a handful of 3-vector operations costs less in
        # plain floats than in numpy calls, and this runs every cycle.
        fx, fy, fz = wrench[:3].tolist()
        if self._planar:
            nx, ny, nz = self._normal_tuple
            along = fx * nx + fy * ny + fz * nz
            fx, fy, fz = fx - along * nx, fy - along * ny, fz - along * nz
        mu = p.friction_estimate
        if self.mode == Mode.CONTACT and self._tangent is not None and mu > 0.0:
            # "module de correction de force": while sliding F = N + μ‖N‖·t̂,
            # so ‖N‖ = ‖F‖/√(1 + μ²) (see remove_friction).
            share = mu * math.sqrt(fx * fx + fy * fy + fz * fz) / math.sqrt(1.0 + mu * mu)
            tx, ty, tz = self._tangent
            fx, fy, fz = fx - share * tx, fy - share * ty, fz - share * tz
        magnitude = math.sqrt(fx * fx + fy * fy + fz * fz)
        F = np.array((fx, fy, fz))
        v_n = v_t = ZERO3
        v: np.ndarray | None = None
        for _ in range(2):  # at most one mode change per cycle
            if self.mode == Mode.SEARCH:
                if self._confirmed(magnitude >= p.contact_threshold, reading.t):
                    self._enter(Mode.CONTACT, reading.t, position)
                    continue
                if self.search_origin is None:
                    self.search_origin = position.copy()
                if np.linalg.norm(position - self.search_origin) >= self.search_distance:
                    return self.stop(Status.SEARCH_EXHAUSTED, reading, pose, t0,
                                     "search exhausted", glitches, wrench, F)
                v = self.search_velocity
            elif self.mode == Mode.CONTACT:
                weak = magnitude < p.lost_threshold
                if self._confirmed(weak, reading.t):
                    self._enter(Mode.LOST, reading.t, position)
                    continue
                direction = None
                if weak:  # not confirmed yet: keep pressing along the last normal
                    direction = self._normal
                elif self.contact_direction is not None:
                    direction = self._hook_direction(reading, pose, F)
                v_n, v_t = self._law(F, magnitude, direction)
                v = v_n + v_t
                self._track_travel(position)
            else:  # LOST
                if self._confirmed(magnitude >= p.contact_threshold, reading.t):
                    self._enter(Mode.CONTACT, reading.t, position)
                    continue
                hook = self.on_lost_contact
                v = None if hook is None else hook(self._state(reading, pose, F))
                if v is None:
                    return self.stop(Status.LOST_CONTACT, reading, pose, t0, "lost contact",
                                     glitches, wrench, F)
                v = _velocity(v, p.limits.speed_limit)
                if v is None:
                    return self.stop(Status.QP_FAILED, reading, pose, t0,
                                     "the lost-contact hook returned a bad velocity", glitches,
                                     wrench, F)
            break
        twist = self._twist(H, ZERO3 if v is None else v)
        # Step 7, ρ̇ = J⁻¹·(V_n + V_t): the leg-speed QP.
        return self.command(reading, pose, forces, twist, wrench, F, glitches, t0, v_n, v_t)

    def _confirmed(self, crossed: bool, t: float) -> bool:
        """Count the consecutive fresh readings (sampled at ``t`` [s]) on which
        a mode-change condition holds: a reading seen again (the link had no
        newer one) counts once."""
        if not crossed:
            self._streak = 0
        elif t != self._streak_t:
            self._streak += 1
            self._streak_t = t
        return self._streak >= self.params.confirm_cycles

    def _track_travel(self, position: np.ndarray) -> None:
        """Measure the direction of travel in contact over TRAVEL_WINDOW
        (scalar arithmetic: it runs every contact cycle, where the same on
        NumPy 3-vectors took 5.8 µs against 0.8 µs, timeit, this 2-core
        machine under load)."""
        x, y, z = position.tolist()
        if self._anchor is None:
            self._anchor = (x, y, z)
            return
        ax, ay, az = self._anchor
        dx, dy, dz = x - ax, y - ay, z - az
        if self._planar:
            nx, ny, nz = self._normal_tuple
            d = dx * nx + dy * ny + dz * nz
            dx, dy, dz = dx - d * nx, dy - d * ny, dz - d * nz
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        if length >= TRAVEL_WINDOW:
            self._travel = np.array((dx / length, dy / length, dz / length))
            self._anchor = (x, y, z)

    def _enter(self, mode: Mode, t: float | None = None, position: np.ndarray | None = None
               ) -> None:
        if mode != self.mode:
            self._anchor = None  # a new stretch of contact measures its own travel
        self.mode = mode
        self._streak = 0
        if t is not None and position is not None:
            self.since = t
            self.origin = position.copy()

    def _state(self, reading: Reading, pose: pin.SE3, F: np.ndarray) -> ContactState:
        return ContactState(reading.t, pose, self.mode, self.since, self.origin.copy(),
                            self.normal, np.array(self._tangent or (0.0, 0.0, 0.0)), F.copy(),
                            self._travel.copy())

    def _hook_direction(self, reading: Reading, pose: pin.SE3, F: np.ndarray
                        ) -> tuple[float, float, float] | None:
        """The contact-direction hook's answer as a unit vector in the task
        plane, or None (a bad answer also gives None: the measured direction)."""
        hook = self.contact_direction
        d = None if hook is None else hook(self._state(reading, pose, F))
        if d is None:
            return None
        a = _velocity(d, math.inf)
        if a is None:
            return None
        if self._planar:
            a = a - float(a @ self.plane_normal) * self.plane_normal
        norm = float(np.linalg.norm(a))
        if norm < 1e-9:
            return None
        x, y, z = (a / norm).tolist()
        return (x, y, z)

    def _law(self, F: np.ndarray, magnitude: float,
             normal: tuple[float, float, float] | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
        """V_n and V_t of Fig. 2.1 for the force F_c of magnitude ‖F_c‖, along
        its own direction or along ``normal`` (a unit vector)."""
        p = self.params
        if normal is None:
            fx, fy, fz = F.tolist()
            n = (fx / magnitude, fy / magnitude, fz / magnitude)
        else:
            n = normal
        self._normal = n
        # V_n = c_p (F_d − ‖F_c‖) F_c/‖F_c‖, then the "module de saturation": ‖V_n‖ ≤ V_d.
        vn = p.force_gain * (p.force_setpoint - magnitude)
        vn = max(-p.speed, min(p.speed, vn))
        # "module orthogonal ⊥": the tangent T_t, orthogonal to F_c.
        if self._planar:
            (ax, ay, az), (bx, by, bz) = self._sense_normal, n
            t = (ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx)
        else:
            ax, ay, az = self._axis_tuple
            along = ax * n[0] + ay * n[1] + az * n[2]
            t = (ax - along * n[0], ay - along * n[1], az - along * n[2])
        norm = math.sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
        # V_t = √(V_d² − V_n²) T_t.
        vt = math.sqrt(max(p.speed * p.speed - vn * vn, 0.0))
        if norm > 1e-9:
            t = (t[0] / norm, t[1] / norm, t[2] / norm)
            self._tangent = t
            v_t = np.array((vt * t[0], vt * t[1], vt * t[2]))
        else:  # F_c along the insertion axis: no tangent to follow
            self._tangent = None
            v_t = np.zeros(3)
        return np.array((vn * n[0], vn * n[1], vn * n[2])), v_t

    @property
    def normal(self) -> np.ndarray:
        """Unit direction of the last contact force F_c (world axes)."""
        return np.array(self._normal)

    @property
    def tangent(self) -> np.ndarray | None:
        """Unit tangent of the last contact cycle (world axes), None if none."""
        return None if self._tangent is None else np.array(self._tangent)

    def _twist(self, H: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Desired twist at the pose matrix H: v plus the orientation hold (and
        the height hold of planar tasks), world axes at C [m/s, rad/s]."""
        p = self.params
        held_p, held_Rt = self._held
        twist = np.empty(6)
        lin = twist[:3]
        lin[:] = v
        if self._planar:
            n = self.plane_normal
            nx, ny, nz = self._normal_tuple
            x, y, z = (H[:3, 3] - held_p).tolist()
            lin -= (float(lin @ n) + p.height_gain * (x * nx + y * ny + z * nz)) * n
        twist[3:] = pin.log3(H[:3, :3] @ held_Rt)
        twist[3:] *= -p.orientation_gain
        return twist


def _velocity(v: Any, limit: float) -> np.ndarray | None:
    """A hook's velocity as a finite (3,) array within ``limit``, or None."""
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        return None
    if a.shape != (3,) or not np.all(np.isfinite(a)) or float(np.linalg.norm(a)) > limit:
        return None
    return a
