"""The hardware emulator: the main gauche as it really behaved (RR-1003 §2.3-2.4).

:class:`Emulator` implements :class:`~gauche_pin.hardware.interface.Robot`
on top of the closed-loop physics (:mod:`gauche_pin.simulation.dynamics`),
the sensor models (:mod:`~gauche_pin.hardware.sensors`) and the order
pipeline (:mod:`~gauche_pin.hardware.actuators`). Every fault is a field of
:class:`~gauche_pin.hardware.params.EmulatorParams` (the table in
:mod:`gauche_pin.hardware.params` cites the report for each); randomness comes
from one seeded ``numpy.random.Generator``, so a run is reproducible.

Each physics step (1 ms by default):

1. orders that crossed the link enter the controller's queue; the queue
   serves one order per service period (an order that would find it full is
   lost, and :class:`CommandStatus` says so when it is sent);
2. the jack speeds follow the active order (velocity, or the position
   servo), through the per-leg pure delays, saturated at 2 cm/s;
3. the contacts return their wrenches on the platform;
4. the closed-loop dynamics advance; a jack's servo stalls at 97 % of
   150 daN, its overload clutch slips at 150 daN (flagged per leg in the next
   :class:`Reading`: ``stalled``, ``slipped``);
5. at every link period the sensors are sampled (a leg's force noise grows
   with the speed its servo drove over the step, ``force_noise_moving``);
   the sample becomes readable ``link_latency`` later, and subscribers get
   the true state.

A numerical blow-up of the physics raises
:class:`~gauche_pin.errors.SimulationDivergedError` (the parameters are
checked against the physics' stability limit when the emulator is built, so
this points at a contact or an external wrench); :meth:`Emulator.restart`
recovers.

The emulator runs headless. Its environment is a
:class:`~gauche_pin.simulation.scene.Scene` given when it is built (or
contacts added one by one); visualisation subscribes with
:meth:`Emulator.subscribe`; tests and logs read the ground truth with
:meth:`Emulator.truth` (the optional
:class:`~gauche_pin.hardware.truth.SupportsTruth` protocol, never part of
the :class:`Robot` interface). :meth:`Emulator.restart` teleports the
platform and restarts the random generator, which no real robot can do;
:meth:`Robot.reset` is a move, as on hardware.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
from collections.abc import Callable, Iterable, Iterator
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from .._checks import as_seed
from ..errors import ConfigurationError
from ..families import main_gauche
from ..geometry import Geometry
from ..simulation.contact import Contact
from ..simulation.dynamics import DynamicsParams, PlatformDynamics
from ..simulation.scene import Scene
from .actuators import OrderPipeline
from .clock import StepClock, seconds
from .interface import CommandStatus, ForceCalibration, Reading, Robot
from .params import EmulatorParams, check_against_legs, preset
from .sensors import ForceSensors, LengthSensors
from .truth import TruthState

__all__ = ["Emulator", "TruthState"]


class Emulator(Robot):
    """The main gauche in simulation, with the real robot's faults.

    Args:
        params: the emulator parameters (see :func:`preset`).
        geometry: the platform (default :func:`~gauche_pin.main_gauche`);
            its legs' hardware (``geometry.legs``) sets the jacks' limits,
            the sensors' ranges and the ADCs.
        seed: seed of the random generator (glitches, noise, sensor gains),
            an integer ≥ 0.
        scene: the environment (:class:`~gauche_pin.simulation.scene.Scene`),
            turned into contacts; None: free space.
        contacts: further environment elements touching the platform.
        calibration: the force calibration table the workstation has
            loaded: ``"nominal"`` (uncalibrated, the default), ``"exact"``
            (the sensors' true coefficients, as a perfect §2.4.2
            calibration would leave them), or a
            :class:`~gauche_pin.hardware.interface.ForceCalibration`.

    Raises:
        ConfigurationError: a wrong type or value, or a physics step beyond
            the stability limit of the physics for this platform (key
            ``physics_dt``).
    """

    _reading: Reading  # the newest sample that crossed the link,
    _reading_used: np.ndarray  # its force counts as converted,
    _reading_table: ForceCalibration  # and the table it was converted with

    def __init__(self, params: EmulatorParams, geometry: Geometry | None = None, seed: int = 0,
                 scene: Scene | None = None, contacts: Iterable[Contact] = (),
                 calibration: ForceCalibration | Literal["nominal", "exact"] = "nominal"
                 ) -> None:
        if not isinstance(params, EmulatorParams):
            raise ConfigurationError(f"params must be EmulatorParams, got {type(params).__name__}")
        if geometry is not None and not isinstance(geometry, Geometry):
            raise ConfigurationError(f"geometry must be a Geometry or None, got {geometry!r}",
                                     key="geometry")
        if scene is not None and not isinstance(scene, Scene):
            raise ConfigurationError(f"scene must be a Scene or None, got {scene!r}",
                                     key="scene")
        self.params = params
        self._geometry = main_gauche() if geometry is None else geometry
        check_against_legs(params, self._geometry.legs)
        self.seed = as_seed(seed)
        self.rng = np.random.default_rng(self.seed)
        with _physics_dt_errors():
            self.dynamics = PlatformDynamics(
                self._geometry,
                DynamicsParams(dt=params.physics_dt, damper_damping=params.damper_damping))
        self.forces = ForceSensors(params, self._geometry.legs, self.rng)
        self.lengths = LengthSensors(params, self._geometry.legs)
        self.orders = OrderPipeline(params, self._geometry)
        self.scene = scene
        self._contacts: list[Contact] = []
        for contact in (() if scene is None else scene.contacts(self._geometry)):
            self.add_contact(contact)
        for contact in contacts:
            self.add_contact(contact)
        if isinstance(calibration, ForceCalibration):
            self.forces.calibration = calibration
        elif calibration == "exact":
            self.forces.calibration = self.forces.true_calibration
        elif calibration != "nominal":
            raise ConfigurationError(f"calibration must be 'nominal', 'exact' or a "
                                     f"ForceCalibration, got {calibration!r}", key="calibration")
        self._subscribers: list[tuple[Callable[[TruthState], None], int]] = []
        self._clock = StepClock(params.physics_dt)
        self._period_steps = max(1, round(params.link_period / params.physics_dt))
        self._latency_steps = round(params.link_latency / params.physics_dt)
        self.restart()

    # -- construction helpers ---------------------------------------------

    @classmethod
    def from_preset(cls, name: str, geometry: Geometry | None = None, seed: int = 0,
                    scene: Scene | None = None,
                    calibration: ForceCalibration | Literal["nominal", "exact"] = "nominal",
                    **overrides: Any) -> Emulator:
        """An emulator from a preset (``"ideal"``, ``"serial_link"``,
        ``"shared_memory"``) with optional parameter overrides."""
        return cls(preset(name, **overrides), geometry, seed, scene, calibration=calibration)

    @classmethod
    def from_toml(cls, path: Any, geometry: Geometry | None = None, seed: int = 0,
                  scene: Scene | None = None) -> Emulator:
        """An emulator from a parameter file (see :meth:`EmulatorParams.from_toml`)."""
        return cls(EmulatorParams.from_toml(path), geometry, seed, scene)

    # -- Robot interface ----------------------------------------------------

    @property
    def geometry(self) -> Geometry:
        return self._geometry

    @property
    def time(self) -> float:
        return self._step * self.params.physics_dt

    @property
    def link_period(self) -> float:
        return self._period_steps * self.params.physics_dt

    @property
    def preset(self) -> str:
        """The parameters' preset name, ``"+overrides"`` appended when changed
        (emulator metadata, not part of the :class:`Robot` interface)."""
        return self.params.name

    @property
    def lost_orders(self) -> int:
        return self.orders.dropped

    @property
    def order_latency(self) -> float:
        return self.params.order_latency

    def describe(self) -> dict[str, Any]:
        out = {"robot": "emulator", "preset": self.params.name, "seed": self.seed}
        if self.scene is not None:
            out["scene"] = self.scene.describe()
        return out

    def read(self) -> Reading:
        """The newest sample that crossed the link, its force counts converted
        with the calibration table loaded now (the workstation converts what
        it reads, §2.4.2)."""
        if self._closed:
            self._check_open()
        table = self.forces.calibration
        if table is not self._reading_table:
            forces = table.convert(self._reading_used)
            forces.flags.writeable = False
            self._reading = dataclasses.replace(self._reading, leg_forces=forces)
            self._reading_table = table
        return self._reading

    def command_velocity(self, rho_dot: Any) -> CommandStatus:
        if self._closed:
            self._check_open()
        return self.orders.velocity(rho_dot, self._step)

    def command_position(self, rho: Any) -> CommandStatus:
        if self._closed:
            self._check_open()
        return self.orders.position(rho, self._step)

    @property
    def force_calibration(self) -> ForceCalibration:
        return self.forces.calibration

    def set_force_calibration(self, calibration: ForceCalibration) -> None:
        """Convert force counts with ``calibration`` from now on (f =
        gains·mes + offsets, §2.4.2): every sample read from now, the newest
        one included."""
        if not isinstance(calibration, ForceCalibration):
            raise ConfigurationError(f"calibration must be a ForceCalibration, got "
                                     f"{calibration!r}", key="calibration")
        self.forces.calibration = calibration

    def advance(self, duration: float) -> None:
        """Let ``duration`` [s] pass: the whole physics steps it holds, the
        remainder carried into the next call (three ``advance(0.0004)`` on
        the 1 ms step make one step; see :class:`~.clock.StepClock`).

        Raises:
            ConfigurationError: not a number, or negative.
            NonFiniteError: NaN or infinite.
            SimulationDivergedError: the physics blew up (see the module
                docstring).
        """
        self._check_open()
        for _ in range(self._clock.steps(seconds(duration))):
            self._physics_step()

    def restart(self, pose: Any = None, seed: int | None = None) -> None:
        """Teleport the platform to rest at ``pose`` (default nominal), forget
        every order, and restart the random generator from the seed (or from
        ``seed``, which then replaces it): a run after a restart repeats a run
        of a fresh emulator with the same seed, payload, contacts and loaded
        force calibration. (An emulator-only method: :meth:`Robot.reset` is
        the move a real robot can do.)"""
        self._check_open()
        if seed is not None:
            seed = as_seed(seed)
        with _physics_dt_errors():
            self.dynamics.reset(pose)
        if seed is not None:
            self.seed = seed
        self.rng = np.random.default_rng(self.seed)
        self.forces.reseed(self.rng)
        self.orders.reset()
        for contact in self._contacts:
            contact.reset()
        self._step = 0
        self._clock.reset()
        self._stalled_seen = np.zeros(6, dtype=bool)
        self._slipped_seen = np.zeros(6, dtype=bool)
        # (step readable at, the sample, its counts as converted, the table)
        self._pending: collections.deque[tuple[int, Reading, np.ndarray, ForceCalibration]] = \
            collections.deque()
        self._reading, self._reading_used, self._reading_table = self._sample()

    # -- emulator-only API --------------------------------------------------

    def without_scene(self) -> Robot:
        """This robot as it stood before its scene was installed: a fresh
        emulator of the same parameters, geometry and seed, hence the same
        sensors, in free space (itself when it has no scene). Where a task
        calibrates first (``calibration = "calibrate"``)."""
        if self.scene is None:
            return self
        return Emulator(self.params, self.geometry, seed=self.seed)

    def set_payload(self, mass: float, com: Any) -> None:
        """Put a payload of ``mass`` [kg] with its centre of mass at ``com``
        (platform frame) [m] on the platform. The platform stays where it is
        and responds dynamically; call :meth:`restart` for a settled start."""
        self.dynamics.set_payload(mass, com)

    @property
    def has_truth(self) -> bool:
        """An emulator knows its ground truth (:class:`SupportsTruth`)."""
        return True

    @property
    def true_force_calibration(self) -> ForceCalibration:
        """The sensors' true (a_i, b_i): ground truth for calibration tests."""
        return self.forces.true_calibration

    def add_contact(self, contact: Contact) -> None:
        """Add an environment element touching the platform."""
        if not isinstance(contact, Contact):
            raise ConfigurationError(f"not a Contact: {contact!r}", key="contact")
        self._contacts.append(contact)

    def remove_contact(self, contact: Contact) -> None:
        """Remove a contact added before."""
        for k, known in enumerate(self._contacts):
            if known is contact:
                del self._contacts[k]
                return
        raise ConfigurationError(f"not one of this emulator's {len(self._contacts)} contacts: "
                                 f"{contact!r}", key="contact")

    @property
    def contacts(self) -> tuple[Contact, ...]:
        """The environment elements, in order."""
        return tuple(self._contacts)

    def subscribe(self, callback: Callable[[TruthState], None], every: float | None = None
                  ) -> Callable[[], None]:
        """Call ``callback(truth)`` every ``every`` seconds of simulated time
        (default: every link period), a whole multiple of ``physics_dt``.
        Returns a function that unsubscribes.

        Raises:
            ConfigurationError: ``callback`` is not callable, or ``every`` is
                not a positive multiple of the physics step.
        """
        if not callable(callback):
            raise ConfigurationError(f"callback must be callable, got {callback!r}",
                                     key="callback")
        dt = self.params.physics_dt
        period = self.link_period if every is None else seconds(every, "every")
        steps = round(period / dt)
        if steps < 1 or abs(period - steps * dt) > 1e-9:
            raise ConfigurationError(
                f"every must be a whole multiple ≥ 1 of physics_dt = {dt!r} s (within 1e-9 s), "
                f"got {period!r}", key="every")
        entry = (callback, steps)
        self._subscribers.append(entry)

        def unsubscribe() -> None:
            if entry in self._subscribers:
                self._subscribers.remove(entry)

        return unsubscribe

    def truth(self) -> TruthState:
        """The true state now (not available from a real robot)."""
        dyn = self.dynamics
        return TruthState(
            t=self.time,
            pose=pin.SE3(dyn.T),
            twist=dyn.twist_world,
            leg_lengths=dyn.rho.copy(),
            leg_forces=dyn.leg_forces,
            damper_deflections=dyn.delta.copy(),
            jack_lengths=dyn.j.copy(),
            jack_speeds=np.array(dyn.drive_speeds, dtype=float),
            contacts=tuple(c.info for c in self._contacts),
            force_limited=dyn.force_limited.copy(),
            stroke_limited=dyn.stroke_limited.copy(),
            queue_length=self.orders.queue_length,
            stalled=dyn.stalled.copy(),
            jack_rates=np.array(dyn.u, dtype=float),
        )

    # -- internals ----------------------------------------------------------

    def _sample(self) -> tuple[Reading, np.ndarray, ForceCalibration]:
        """A sample now: the Reading (forces converted with the current
        table), the counts it converted (unrounded without
        ``quantize_forces``) and that table."""
        dyn = self.dynamics
        lengths, length_counts = self.lengths.read(dyn.rho)
        # The jacks' motors add noise while their servos drive them (force_noise_moving).
        used, force_counts, saturated = self.forces.sample(dyn.leg_forces, dyn.drive_speeds)
        table = self.forces.calibration
        forces = table.convert(used)
        stalled, slipped = self._stalled_seen, self._slipped_seen
        if stalled.any() or slipped.any():
            self._stalled_seen = np.zeros(6, dtype=bool)
            self._slipped_seen = np.zeros(6, dtype=bool)
        else:
            stalled = slipped = _NO_LEG  # shared, read-only
        arrays = (lengths, forces, length_counts, force_counts, saturated, stalled, slipped)
        for array in arrays:
            array.flags.writeable = False
        return Reading(self.time, *arrays), used, table

    def _physics_step(self) -> None:
        dyn = self.dynamics
        step = self._step
        speeds = self.orders.jack_speeds(step, dyn.rho)
        wrench = None
        if self._contacts:
            # The physics state is valid by construction: skip the checks.
            H = dyn.T.homogeneous
            twist = dyn.twist_world.tolist()
            dt = dyn.params.dt
            contacts = self._contacts
            wrench = contacts[0]._wrench(H, twist, dt)
            for contact in contacts[1:]:
                wrench = wrench + contact._wrench(H, twist, dt)
        dyn.step(speeds, wrench)
        if dyn.limited:  # latched for the next sample
            self._stalled_seen |= dyn.stalled
            self._slipped_seen |= dyn.force_limited
        self._step = step = step + 1
        if step % self._period_steps == 0:
            self._pending.append((step + self._latency_steps, *self._sample()))
        pending = self._pending
        while pending and pending[0][0] <= step:
            _, self._reading, self._reading_used, self._reading_table = pending.popleft()
        if self._subscribers:
            truth = None
            for callback, every in self._subscribers:
                if step % every == 0:
                    truth = self.truth() if truth is None else truth
                    callback(truth)


_NO_LEG = np.zeros(6, dtype=bool)
_NO_LEG.flags.writeable = False


@contextlib.contextmanager
def _physics_dt_errors() -> Iterator[None]:
    """The physics' step-size error, named after the emulator's parameter."""
    try:
        yield
    except ConfigurationError as exc:
        if exc.key != "dt":
            raise
        raise ConfigurationError(exc.message, key="physics_dt") from exc
