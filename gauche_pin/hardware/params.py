"""Emulator parameters: every fault of the real main gauche as data.

:class:`EmulatorParams` is a frozen dataclass; :func:`preset` gives the
presets and :meth:`EmulatorParams.from_toml` reads a TOML file (a preset
plus overrides). Each field cites the report section it comes from.

Faults (RR-1003):

===============================  ============================================
field(s)                         fault, report section
===============================  ============================================
``link_period``                  force samples every 72 ms (serial) or 16 ms
                                 (shared memory): §2.3 prints "72 Hz" and
                                 "16 Hz", read as periods (SPEC §1)
``link_latency``                 transit time of samples and orders, §2.3
``quantize_velocity``,           velocity orders sent as integers of the
``velocity_unit``                DAC (``legs.velocity_bits``) or of a coarser
                                 controller unit, §2.3
``queue_service_period``,        orders pile up in a queue and execute late
``queue_capacity``               ("empilage des ordres"), §2.3; a full queue
                                 loses new orders (``CommandStatus.dropped``,
                                 ``Robot.lost_orders``)
``leg_delays``                   a pure delay on a jack (leg 6), §4.5
``position_gain``                the controller's proportional joint position
                                 servo (position orders), §4.5
``quantize_forces``              force readings are ADC counts
                                 (``legs.force_bits`` over ±``sensor_range``)
``force_gain_spread``,           per-sensor a_i, b_i of f_i = a_i·mes_i + b_i,
``force_offset_spread``          unknown until calibrated, §2.4.2
``force_nonlinearity``           gauge linearity 0.01 %, §2.3
``force_noise``                  reading noise of the gauges and their ADC
                                 (an assumption: the report quotes only the
                                 larger errors of §2.4.1)
``force_noise_moving``           extra reading noise of a leg while its jack
                                 is driven: the motors and their switching
                                 drives ("variateurs de vitesse à
                                 découpage", §2.3); magnitude inferred,
                                 bounded by §2.4.1's thresholds
``glitch_rate``,                 ~5 % of readings wrong by 20-30 counts, on
``glitch_counts``                all sensors, §2.4.1
``saturation_rate``              occasional ADC saturation, §2.4.1
``quantize_lengths``             length readings are potentiometer counts
                                 (``legs.length_bits`` over the stroke), §2.3
``damper_damping``               the elastic dampers' damping, §4.2
===============================  ============================================

The legs' hardware itself -- the jacks' 2 cm/s and 150 daN (the servo
stalls at 97 %, the overload clutch slips at 100 %: ``Reading.stalled``,
``Reading.slipped``), the sensors' range and ADC resolutions, the damper
stiffness -- is not a fault: it is the platform's
:class:`~gauche_pin.spec.LegSpec`, ``geometry.legs``, which the emulator
reads.

**The presets' permanent backlog.** In ``shared_memory`` the queue serves one
order per 20 ms while the link carries one per 16 ms (``serial_link``: 80 ms
against 72 ms). A controller that sends an order every link period therefore
keeps the queue full: after a few periods every order waits behind the four
queued ones (about 4 × 20 = 80 ms late in ``shared_memory``, 320 ms in
``serial_link``) and about one order in five (one in ten) is lost. This is
the report's "empilage des ordres" at its worst (§2.3); send orders less
often than ``queue_service_period``, or only when they change, to avoid it.

**Times** (``link_period``, ``link_latency``, ``queue_service_period``,
``leg_delays``) are counted in physics steps: each must be a whole multiple of
``physics_dt`` (within 1e-9 s), else :class:`ConfigurationError`. Pure delays
are at most 10 s (the bound declared on ``leg_delays``; the delay line holds
one speed per physics step).

**Names.** ``name`` is the preset the parameters come from, with
``"+overrides"`` appended when fields were changed (``preset("serial_link",
link_period=0.05).name == "serial_link+overrides"``); it is not a parameter
of :func:`preset` or of a TOML file. Parameters named exactly like a preset
must equal it.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

from .._config import Params, build, load_toml, param, validate
from ..errors import ConfigurationError
from ..spec import LegSpec

__all__ = ["DEFAULT_PRESET", "PRESETS", "EmulatorParams", "check_against_legs", "preset"]

_NOISE_MAX = 4.0  # [counts]: the reading noise's largest total std, §2.4.1's 20 counts / 5


@dataclasses.dataclass(frozen=True)
class EmulatorParams(Params):
    """Parameters of the hardware emulator (SI units; see the module table).

    Attributes:
        name: the preset these parameters derive from, ``"+overrides"``
            appended when fields were changed. Not given, it is ``"ideal"``
            (whose values are the defaults), or ``"ideal+overrides"`` when
            any field differs from its default.
        link_period: period of sensor samples over the link [s].
        link_latency: transit time over the link, both directions [s].
        quantize_velocity: send velocity orders as integers of the velocity
            DAC (``legs.velocity_unit``, 9.8 µm/s on the main gauche); False
            sends exact speeds.
        velocity_unit: with ``quantize_velocity``, the speed of one integer
            unit of a velocity order [m/s]; None: the DAC's
            (``legs.velocity_unit``). §2.3: the joint speeds "sont transmises
            sous format entier au contrôleur. La discrétisation nuit alors à
            la réalisation des vitesses cartésiennes": the report does not
            print the unit. The DAC's 9.8 µm/s barely distorts the force
            loop's speeds; a controller that takes its orders in, say,
            potentiometer counts per second (61 µm/s) distorts them as the
            report says. A value is **inferred** (``hardware_1989``). Orders
            are rounded to whole units, then clipped to the jacks' speed.
        queue_service_period: the robot controller takes one order from its
            queue every this period [s]; 0 executes orders on arrival.
        queue_capacity: orders the queue holds; further orders are dropped
            (reported by ``CommandStatus.dropped`` and ``Robot.lost_orders``).
        leg_delays: (6,) pure delay of each jack [s] (§4.5: leg 6), each in
            [0, 10] s and a whole number of physics steps.
        position_gain: proportional gain of the controller's joint position
            servo [1/s] (used by position orders, §4.5).
        quantize_forces: round forces to ADC counts (False: exact values).
        force_gain_spread: relative spread (uniform ±) of the true gains a_i.
        force_offset_spread: spread (uniform ±) of the true offsets b_i [N].
        force_nonlinearity: gauge non-linearity, fraction of full scale.
        force_noise: standard deviation of the force reading noise [counts].
        force_noise_moving: extra standard deviation of a leg's force
            reading noise while its jack is driven [counts], at the jacks'
            full speed; a leg driven at speed v has a noise of standard
            deviation √(force_noise² + (force_noise_moving·s)²) with
            s = min(1, |v|/legs.max_speed), and a leg at rest keeps
            ``force_noise``. The speed is the one the jack's servo drives
            (``TruthState.jack_speeds``: 0 for a stalled jack; a clutch slip
            turns no motor). Why it exists: §2.3 drives the jacks through
            "variateurs de vitesse à découpage" (switching, PWM, speed
            drives), whose switching and the motors' brushes couple into
            the strain-gauge signal of "2mV/V" while they run. Why scaled by
            the speed: the drive's duty cycle, so the current it chops, and
            the motor's commutation rate grow with the speed it is set to;
            linear is the simplest law that is 0 at rest and needs no
            threshold parameter. The magnitude is **inferred**: the report
            measures no noise while moving. Its bound is §2.4.1's: a reading
            is "erronée" when it is off by more than "20 unité capteur"
            ("environ 3N"), about 5 % of readings are, and at "30 unité"
            "le % d'erreur tombe à zéro"; those ~5 % are the glitches
            (``glitch_rate``), so the Gaussian noise must add none of them.
            With its total standard deviation √(force_noise² +
            force_noise_moving²) at most 4 counts, 20 counts are 5σ:
            P(|n| > 20) ≈ 5.7e-7 per value, about 0.02 false errors over the
            table's 5000 readings of 6 sensors, and 30 counts are 7.5σ
            (≈ 6e-14). So 0 ≤ force_noise_moving ≤ 4 counts (declared) and,
            when it is not 0, √(force_noise² + force_noise_moving²) ≤ 4
            (checked, naming this key). 0 (every preset) draws no extra
            random number, so the presets' runs are unchanged.
        glitch_rate: probability that a reading has one wrong force value.
        glitch_counts: (min, max) size of a glitch [counts], random sign; at
            most half the force ADC's range (checked with the legs).
        saturation_rate: probability that a reading has one saturated value.
        quantize_lengths: round lengths to ADC counts (False: exact values).
        physics_dt: physics step [s]; the link and queue times must be whole
            multiples of it, and the emulator refuses a step beyond 90 % of
            the physics' stability limit (≈ 3.9 ms for the main gauche with
            the default damping; see ``PlatformDynamics.stability_limit``).
        damper_damping: viscous damping of each elastic damper [N·s/m].
    """

    name: str = ""
    link_period: float = param(0.010, unit="s", gt=0.0)
    link_latency: float = param(0.0, unit="s", ge=0.0)
    quantize_velocity: bool = False
    velocity_unit: float | None = param(None, unit="m/s", gt=0.0, le=2e-3)
    queue_service_period: float = param(0.0, unit="s", ge=0.0)
    queue_capacity: int = param(16, ge=1)
    leg_delays: tuple[float, float, float, float, float, float] = param(
        (0.0,) * 6, unit="s", ge=0.0, le=10.0)
    position_gain: float = param(2.0, unit="1/s", gt=0.0)
    quantize_forces: bool = False
    force_gain_spread: float = param(0.0, ge=0.0, lt=0.5)
    force_offset_spread: float = param(0.0, unit="N", ge=0.0)
    force_nonlinearity: float = param(0.0, ge=0.0, lt=0.01)
    force_noise: float = param(0.0, unit="counts", ge=0.0)
    force_noise_moving: float = param(0.0, unit="counts", ge=0.0, le=_NOISE_MAX)
    glitch_rate: float = param(0.0, ge=0.0, le=1.0)
    glitch_counts: tuple[int, int] = param((21, 30), unit="counts", gt=0)
    saturation_rate: float = param(0.0, ge=0.0, le=1.0)
    quantize_lengths: bool = False
    physics_dt: float = param(1e-3, unit="s", gt=0.0, le=0.01)
    damper_damping: float = param(100.0, unit="N·s/m", ge=0.0)

    def __post_init__(self) -> None:
        validate(self)  # types and bounds first: the name compares the values
        if self.name == "":  # not given: the ideal preset's defaults, overridden or not
            overridden = any(getattr(self, f.name) != f.default
                             for f in dataclasses.fields(self) if f.name != "name")
            object.__setattr__(self, "name", "ideal" + _OVERRIDDEN if overridden else "ideal")
        self.check()

    def check(self) -> None:
        """Cross-field checks: times in whole physics steps, a glitch range,
        and a preset's name only on its own values."""
        _check(self)

    @property
    def order_latency(self) -> float:
        """The longest time from a reading to the execution of the order that
        answers it [s]: the link both ways, then a full queue
        (2·link_latency + queue_capacity·queue_service_period)."""
        return 2.0 * self.link_latency + self.queue_capacity * self.queue_service_period

    def with_overrides(self, source: str | None = None, **overrides: Any) -> EmulatorParams:
        """A copy with some fields replaced (validated, typed errors)."""
        return _build(self, overrides, source)

    @classmethod
    def from_toml(cls, path: str | Path) -> EmulatorParams:
        """Read parameters from a TOML file.

        The file holds field names as keys, at the top level or in an
        ``[emulator]`` table, and optionally ``preset = "serial_link"`` to
        start from a preset (default ``"ideal"``).

        Raises:
            MissingFileError: no such file.
            ConfigurationError: invalid TOML, an unknown key, a wrong type or
                an out-of-range value; the message names the file and the key.
        """
        p = Path(path)
        data = load_toml(p, "emulator parameter file")
        if "emulator" in data:
            extra = sorted(set(data) - {"emulator"})
            if extra:
                raise ConfigurationError("unknown key beside [emulator]", str(p), extra[0])
            data = data["emulator"]
            if not isinstance(data, dict):
                raise ConfigurationError("must be a table", str(p), "emulator")
        return from_mapping(data, str(p))


def from_mapping(data: dict[str, Any], source: str | None = None, prefix: str = ""
                 ) -> EmulatorParams:
    """Parameters from a mapping: an optional ``preset`` key plus overrides
    (errors name ``prefix`` + the key, e.g. ``"emulator.link_period"``)."""
    data = dict(data)
    base_name = data.pop("preset", "ideal")
    if not isinstance(base_name, str) or base_name not in PRESETS:
        raise ConfigurationError(
            f"unknown preset {base_name!r}; known: {', '.join(PRESETS)}", source,
            prefix + "preset")
    return _build(PRESETS[base_name], data, source, prefix)


def _build(base: EmulatorParams, overrides: dict[str, Any], source: str | None,
           prefix: str = "") -> EmulatorParams:
    """``base`` with ``overrides``; the result is named after ``base`` with
    ``"+overrides"`` (e.g. ``"serial_link+overrides"``) when any is given."""
    if "name" in overrides:
        raise ConfigurationError(
            f"the name is not a parameter: it is the preset's, marked {_OVERRIDDEN!r} when "
            f"parameters are overridden (got {overrides['name']!r}); choose the preset with "
            f"'preset'", source, prefix + "name")
    values = dict(overrides)
    if values and not base.name.endswith(_OVERRIDDEN):
        values["name"] = base.name + _OVERRIDDEN
    return build(base, values, source, prefix)


_TIME_TOLERANCE = 1e-9  # [s]: how far a period may be from a whole number of physics steps


def _check(p: EmulatorParams) -> None:
    """The cross-field checks (the fields' own bounds are declared on them);
    ConfigurationError names the key, the value and the limit."""
    lo, hi = p.glitch_counts
    if not lo <= hi:
        raise ConfigurationError(f"must be (min, max) with min ≤ max, got {p.glitch_counts!r}",
                                 key="glitch_counts")
    if p.force_noise_moving:
        total = math.hypot(p.force_noise, p.force_noise_moving)
        if total > _NOISE_MAX:
            raise ConfigurationError(
                f"the total reading noise of a jack at full speed, √(force_noise² + "
                f"force_noise_moving²) = {total:.6g} counts, must be ≤ {_NOISE_MAX:g} counts "
                f"(§2.4.1: no Gaussian reading off by the 20 counts of an error); got "
                f"force_noise_moving = {p.force_noise_moving!r} with force_noise = "
                f"{p.force_noise!r}", key="force_noise_moving")
    # Times are counted in physics steps: they must be whole numbers of them.
    dt = p.physics_dt
    if p.link_period < dt:
        raise ConfigurationError(f"must be ≥ physics_dt = {dt!r} s, got {p.link_period!r}",
                                 key="link_period")
    for key in ("link_period", "link_latency", "queue_service_period"):
        value = getattr(p, key)
        if abs(value - round(value / dt) * dt) > _TIME_TOLERANCE:
            raise ConfigurationError(f"must be a whole multiple of physics_dt = {dt!r} s "
                                     f"(within {_TIME_TOLERANCE:g} s), got {value!r}", key=key)
    bad = [d for d in p.leg_delays if abs(d - round(d / dt) * dt) > _TIME_TOLERANCE]
    if bad:
        raise ConfigurationError(f"must be whole multiples of physics_dt = {dt!r} s (within "
                                 f"{_TIME_TOLERANCE:g} s), got {bad[0]!r}", key="leg_delays")
    if p.name == "":
        raise ConfigurationError("must be a non-empty string, got ''", key="name")
    preset_values = _PRESET_VALUES.get(p.name)
    if preset_values is not None and preset_values != p:
        changed = [f.name for f in dataclasses.fields(p)
                   if getattr(p, f.name) != getattr(preset_values, f.name)]
        raise ConfigurationError(
            f"{p.name!r} names a preset, but these parameters differ from it in "
            f"{', '.join(changed)}; build them with preset({p.name!r}, ...) (named "
            f"{p.name + _OVERRIDDEN!r})", key="name")


def check_against_legs(p: EmulatorParams, legs: LegSpec) -> None:
    """The checks that need the legs' hardware: a glitch within half the force
    ADC's range.

    Raises:
        ConfigurationError: naming ``glitch_counts``.
    """
    half = 2 ** (legs.force_bits - 1)
    if p.glitch_counts[1] > half:
        raise ConfigurationError(f"must be at most half the {legs.force_bits}-bit force ADC's "
                                 f"range, {half} counts, got {p.glitch_counts!r}",
                                 key="glitch_counts")


_PRESET_VALUES: dict[str, EmulatorParams] = {}
"""The presets by name, once built: parameters named like a preset must be it."""

_OVERRIDDEN = "+overrides"


_FAULTY: dict[str, Any] = dict(
    quantize_velocity=True,
    quantize_forces=True,
    force_gain_spread=0.03,
    force_offset_spread=4.0,
    force_nonlinearity=1e-4,
    force_noise=0.3,
    glitch_rate=0.05,
    saturation_rate=0.003,
    quantize_lengths=True,
)

HARDWARE_1989: dict[str, Any] = {
    "queue_bus": 50,
    "queue_serial": 150,
    "force_noise_moving": 1.0,
    "damper_damping": 500.0,
}
"""The emulator's values fitted to the 1989 hardware (knob names of
:data:`gauche_pin.studies.hardware_1989.KNOBS`): the orders the controller
stacks behind the bus-to-bus link and behind the serial link (one served per
``queue_service_period``, so a backlog of ``queue_bus`` × 20 ms and
``queue_serial`` × 80 ms), the gauges' extra noise while the jacks run
[counts], and the elastic dampers' damping [N·s/m]. The fit recorded in
``docs/hardware_1989/`` set the stacks in four stages. On 50 mm episodes
(``stage2_50mm/``) it moved them 100 → 150 and 50 → 62 orders in stage 1, then
62 → 100 with the law's fitted μ̂ in stage 2 (3 s and 8 s of backlog). On
whole contours those 3 s held the law's force loop in a relay oscillation
between about 2.5 and 9.5 N, and it lost the wood past its first corner. Stage
3 (``stage3/fit.json``) fits whole contours and starts the bus at 50 orders
(1 s of backlog): the loop still swings, by about ±1 N, and goes round. The
bus's trials at 25 and 75 were worse (misfit 9.5 and 4.9 against 3.9), and so
was the serial link's at 75. Stage 4 deepened the serial stack 100 → 150
orders (12 s of backlog): with the law's μ̂ of 0.8 on the coil, it takes the
coil's serial contact force from 6.2 to 7.1 N (the report's 7.74 N), the
serial/bus contrast of §2.5.1.1 (``docs/hardware_1989/fit.json``). It also
damped the elastic dampers 100 → 500 N·s/m: with the legs within 8.5° of
vertical, 100 N·s/m leaves the platform's lateral modes at about 2.4 % of
critical (6 Hz), and released at a corner from its 5 N preload (about 1 mm on
the 51 N/cm lateral stiffness, §4.2) the platform rang for seconds, the
ringing read as forces of 1-5 N and traced as contour (with the law's
8-reading mode change, the wood kept 47-54 % in 2.5-7.5 N on two seeds; 78 %
with 500 N·s/m). 500 N·s/m is 12 % of critical laterally (and overdamps the
stiff vertical mode, 370 rad/s): the report gives no damping, and
"amortisseur" is its word. The noise is its starting value. The depths and the
damping are **inferred**: §2.3 says only that the velocity orders pile up and
are "en général pas exécutée[s] immédiatement". The scene's fitted values are
:data:`gauche_pin.simulation.tooling.HARDWARE_1989_FIT`."""

_SHARED_MEMORY: dict[str, Any] = dict(link_period=0.016, link_latency=0.004,
                                      queue_service_period=0.020)
_SERIAL_LINK: dict[str, Any] = dict(link_period=0.072, link_latency=0.036,
                                    queue_service_period=0.080)

PRESETS: dict[str, EmulatorParams] = {
    "ideal": EmulatorParams(),
    "shared_memory": EmulatorParams(name="shared_memory", queue_capacity=4, **_SHARED_MEMORY,
                                    **_FAULTY),
    "serial_link": EmulatorParams(name="serial_link", queue_capacity=4, **_SERIAL_LINK,
                                  **_FAULTY),
    "hardware_1989": EmulatorParams(
        name="hardware_1989", queue_capacity=HARDWARE_1989["queue_bus"],
        force_noise_moving=HARDWARE_1989["force_noise_moving"],
        damper_damping=HARDWARE_1989["damper_damping"], **_SHARED_MEMORY, **_FAULTY),
    "hardware_1989_serial": EmulatorParams(
        name="hardware_1989_serial", queue_capacity=HARDWARE_1989["queue_serial"],
        force_noise_moving=HARDWARE_1989["force_noise_moving"],
        damper_damping=HARDWARE_1989["damper_damping"], **_SERIAL_LINK, **_FAULTY),
}
"""The presets. ``ideal``: no fault (exact values, 10 ms link).
``shared_memory`` and ``serial_link``: every fault of §2.3-2.4 with the
link periods 16 ms and 72 ms; orders are served from the queue (4 deep)
every 20 ms and 80 ms, slower than the link carries them, so that an order
per link period stacks into a permanent backlog and orders are lost (see
the module docstring). These three are idealised: their contour scenes have
a 2 mm tip and perfect surfaces (:data:`~gauche_pin.simulation.tooling.IDEALISED`).
``hardware_1989`` (bus-to-bus) and ``hardware_1989_serial``: the same links
with the values fitted so that the report's law reproduces the report's
§2.5 statistics (:data:`HARDWARE_1989`, and the scene's
:data:`~gauche_pin.simulation.tooling.HARDWARE_1989_FIT`; the fit is
:mod:`gauche_pin.studies.hardware_1989`)."""
_PRESET_VALUES.update(PRESETS)


DEFAULT_PRESET = "shared_memory"
"""The preset a task or ``gauche-pin serve`` uses unless told: the link the
report found best (§2.3)."""


def preset(name: str, **overrides: Any) -> EmulatorParams:
    """A preset by name, with optional field overrides.

    Raises:
        ConfigurationError: unknown preset or bad override.
    """
    if not isinstance(name, str) or name not in PRESETS:
        raise ConfigurationError(f"unknown preset {name!r}; known: {', '.join(PRESETS)}",
                                 key="preset")
    return _build(PRESETS[name], overrides, None)
