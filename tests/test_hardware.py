"""Hardware emulator: sensors, orders, link, limits, presets (RR-1003 §2.3-2.4, §4.5)."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

import gauche_pin as gp
from gauche_pin.hardware import (
    Emulator,
    EmulatorParams,
    ForceCalibration,
    Robot,
    TruthState,
    preset,
)
from gauche_pin.hardware.sensors import ForceSensors, LengthSensors
from gauche_pin.simulation import Contact

QUIET = dict(glitch_rate=0.0, saturation_rate=0.0, force_noise=0.0)
LEGS = gp.MAIN_GAUCHE_LEGS


def test_presets_and_the_robot_interface() -> None:
    for name, period in (("ideal", 0.010), ("shared_memory", 0.016), ("serial_link", 0.072)):
        emu = Emulator.from_preset(name)
        assert isinstance(emu, Robot)
        assert emu.preset == name and emu.link_period == pytest.approx(period)
        r = emu.read()
        assert r.t == 0.0 and r.leg_force_counts.dtype.kind == "i"
        assert r.leg_length_counts.dtype.kind == "i"
        latency = emu.params.link_latency
        r2 = emu.step()
        # The sample taken at one period is readable one latency later.
        assert emu.time == pytest.approx(period, abs=1e-12)
        assert r2.t == (pytest.approx(period, abs=1e-12) if latency == 0.0 else 0.0)
        if latency > 0.0:
            emu.advance(latency - emu.params.physics_dt)
            assert emu.read().t == 0.0
            emu.advance(emu.params.physics_dt)
            assert emu.read().t == pytest.approx(period, abs=1e-12)


# -- ADC arithmetic -------------------------------------------------------------


def test_force_adc_counts_and_quantisation_step() -> None:
    p = preset("shared_memory", force_gain_spread=0.0, force_offset_spread=0.0,
               force_nonlinearity=0.0, **QUIET)
    count = LEGS.force_count
    assert count == pytest.approx(600.0 / 4096)  # "about 0.15 N"
    assert LEGS.force_count_range == (-2048, 2047)
    sensors = ForceSensors(p, LEGS, np.random.default_rng(0))
    forces = np.linspace(-250.0, 250.0, 6)
    converted, counts, saturated = sensors.read(forces)
    np.testing.assert_array_equal(counts, np.rint(forces / count).astype(int))
    np.testing.assert_allclose(converted, counts * count)
    assert np.abs(converted - forces).max() <= count / 2 + 1e-12
    assert not saturated.any()
    # Adjacent counts are one quantum apart; round trip counts -> N -> counts.
    c = np.arange(-3, 3)
    np.testing.assert_allclose(np.diff(sensors.convert(c.astype(float))), count)
    np.testing.assert_array_equal(sensors.read(sensors.convert(c.astype(float)))[1], c)
    # Beyond ±300 N the ADC saturates.
    _, counts, saturated = sensors.read(np.array([400.0, -400.0, 0, 0, 0, 0]))
    assert counts[:2].tolist() == [2047, -2048] and saturated[:2].all()


def test_force_gains_offsets_and_nonlinearity() -> None:
    p = preset("shared_memory", **QUIET)
    sensors = ForceSensors(p, LEGS, np.random.default_rng(1))
    a, b = sensors.true_gains, sensors.true_offsets
    assert np.all(np.abs(a / LEGS.force_count - 1) <= p.force_gain_spread)
    assert np.all(np.abs(b) <= p.force_offset_spread)
    f = np.array([-200.0, -100.0, -10.0, 10.0, 100.0, 200.0])
    mes, counts = sensors.counts(f)
    # f_i = a_i·mes_i + b_i up to the 0.01 % non-linearity of full scale.
    assert np.abs(a * mes + b - f).max() <= 1e-4 * 300.0 + 1e-12
    assert np.abs(a * mes + b - f).max() > 1e-3  # the non-linearity is there
    # Until calibrated, the robot converts with the nominal gain and no offset.
    converted, _, _ = sensors.read(f)
    np.testing.assert_allclose(converted, counts * LEGS.force_count)
    sensors.calibration = sensors.true_calibration
    assert np.abs(sensors.read(f)[0] - f).max() <= a.max() / 2 + 0.03 + 1e-12


def test_length_adc() -> None:
    g = gp.main_gauche()
    p = preset("serial_link")
    sensors = LengthSensors(p, g.legs)
    step = g.legs.length_count
    assert step == pytest.approx(0.25 / 4095)
    rho = np.array([0.35, 0.40, 0.45, 0.50, 0.55, 0.60])
    lengths, counts = sensors.read(rho)
    assert counts.tolist()[0] == 0 and counts.tolist()[-1] == 4095
    assert np.abs(lengths - rho).max() <= step / 2 + 1e-15
    np.testing.assert_allclose(np.diff(sensors.read(0.45 + np.arange(6) * step)[0]), step)


# -- glitches (§2.4.1) -----------------------------------------------------------


def _glitch_stats(seed: int, n: int = 10_000) -> tuple[float, np.ndarray, np.ndarray]:
    p = preset("shared_memory")  # with its own reading noise (0.3 counts)
    assert p.force_noise > 0.0
    sensors = ForceSensors(p, LEGS, np.random.default_rng(seed))
    f = np.array([-60.0, -40.0, -20.0, 20.0, 40.0, 60.0])
    fs = LEGS.sensor_range
    x = f / fs
    f_gauge = f + p.force_nonlinearity * fs * 1.5 * np.sqrt(3) * (x**3 - x)
    exact = np.rint((f_gauge - sensors.true_offsets) / sensors.true_gains)
    errors = np.zeros((n, 6))
    saturated = np.zeros((n, 6), dtype=bool)
    for k in range(n):
        _, counts, sat = sensors.read(f)
        errors[k] = counts - exact
        saturated[k] = sat
    wrong = np.abs(errors) > 20
    return float(wrong.any(axis=1).mean()), errors, saturated


def test_glitch_statistics() -> None:
    rate, errors, saturated = _glitch_stats(seed=3)
    # §2.4.1: "about 5 %". A reading is wrong by more than 20 counts when it
    # has a glitch or a saturated value (both far off at these ±60 N), so with
    # probability 1 − (1 − glitch_rate)(1 − saturation_rate); over 10 000
    # readings a binomial share is within 4σ = 4√(p(1 − p)/n) of it.
    p = preset("shared_memory")
    expected = 1.0 - (1.0 - p.glitch_rate) * (1.0 - p.saturation_rate)
    assert rate == pytest.approx(expected, abs=4 * math.sqrt(expected * (1 - expected) / 10_000))
    # Spread over all six: each sensor's share of the glitches is binomial
    # with p = 1/6, within 4σ of a sixth.
    glitches = np.abs(errors) > 20
    total = int(glitches.sum())
    sigma = math.sqrt(total * (1 / 6) * (5 / 6))
    assert np.all(np.abs(glitches.sum(axis=0) - total / 6) <= 4 * sigma), glitches.sum(axis=0)
    # Nothing is off by more than 30 counts except a saturated reading, and a
    # glitch is off by its configured 21-30 counts whatever the noise.
    assert np.all(np.abs(errors[~saturated]) <= 30)
    size = np.abs(errors[~saturated])
    assert np.all((size <= 3) | ((size >= 21) & (size <= 30)))
    assert size.max() == 30 and size[size > 3].min() == 21
    assert 0 < np.count_nonzero((size > 0) & (size <= 3))  # the noise is there
    assert saturated.any()
    # Deterministic for a given seed, different for another.
    assert _glitch_stats(seed=3)[0] == rate
    assert not np.array_equal(_glitch_stats(seed=4)[1], errors)


# -- statics against the foundation ----------------------------------------------


def test_payload_at_rest_reads_the_weights_leg_forces() -> None:
    emu = Emulator.from_preset("shared_memory", seed=5, force_gain_spread=0.0,
                               force_offset_spread=0.0, **QUIET)
    g = emu.geometry
    pose = gp.pose_from_coordinates([0.02, -0.03, 0.51, 0.1, -0.05, 0.0])
    emu.set_payload(2.5, [0.01, 0.02, 0.03])
    emu.restart(pose)
    emu.advance(0.5)
    m = gp.model.MassProperties()
    masses = [(m.platform_mass, np.array(m.platform_com)), (2.5, np.array([0.01, 0.02, 0.03]))]
    masses += [(m.tip_mass, b) for b in g.platform_points]
    weight = sum(mass for mass, _ in masses) * np.array([0, 0, -9.81])
    moment = sum(np.cross(pose.rotation @ c, mass * np.array([0, 0, -9.81])) for mass, c in masses)
    expected = gp.leg_forces_from_wrench(g, pose, np.concatenate([weight, moment]))
    reading = emu.read()
    count = g.legs.force_count
    assert np.abs(reading.leg_forces - expected).max() <= count / 2 + 0.03 + 1e-9
    truth = emu.truth()
    np.testing.assert_allclose(truth.damper_deflections, truth.leg_forces / g.damper_stiffness,
                               atol=1e-12)
    np.testing.assert_allclose(truth.leg_forces, expected, atol=1e-9)


# -- limits ------------------------------------------------------------------------


class _Ceiling(Contact):
    """A stiff horizontal ceiling over the platform centre (test fixture)."""

    def __init__(self, height: float, k: float = 2e5) -> None:
        super().__init__()
        self.height, self.k = height, k

    def _wrench(self, H, twist, dt):  # type: ignore[no-untyped-def]
        pen = H[2, 3] - self.height
        fz = self.k * pen + 200.0 * twist[2] if pen > 0 else 0.0
        return np.array([0, 0, -max(fz, 0.0), 0, 0, 0])


def test_limits_hold_whatever_is_commanded() -> None:
    emu = Emulator.from_preset("shared_memory", seed=6)
    # A ceiling 1 mm over the platform: driving up pushes the jacks to their limit.
    emu.add_contact(_Ceiling(emu.geometry.nominal_pose.translation[2] + 0.001))
    states: list[TruthState] = []
    emu.subscribe(states.append, every=emu.params.physics_dt)  # every physics step
    rng = np.random.default_rng(7)
    flagged = False
    readings = []
    for _ in range(150):
        status = emu.command_velocity(rng.normal(0, 0.01, 6) + 0.025)
        flagged |= status.any_saturated
        assert np.all(np.abs(status.sent) <= 0.02)
        emu.advance(0.016)
        readings.append(emu.read())
    assert flagged
    assert len(states) == 150 * 16
    speeds = np.array([state.jack_speeds for state in states])
    forces = np.array([state.leg_forces for state in states])
    assert np.abs(speeds).max() <= 0.02 + 1e-12
    assert np.abs(forces).max() <= 1500.0 + 1e-9
    assert np.abs(forces).max() > 1400.0  # the limit was really reached
    # The servos stalled at their current limit, and the readings said so.
    assert any(state.stalled.any() for state in states)
    assert any(reading.stalled.any() for reading in readings)
    status = emu.command_position([0.30, 0.48, 0.48, 0.48, 0.48, 0.70])
    assert status.saturated.tolist() == [True, False, False, False, False, True]
    np.testing.assert_allclose(status.sent[[0, 5]], emu.geometry.stroke)


def test_clutch_slips_are_reported_with_their_real_rate() -> None:
    """Driving up into a stiff ceiling: the overload clutches slip at 150 daN.
    The truth reports the jacks' real rates (beyond 2 cm/s while slipping)
    beside the servos' speeds, and each reading flags every leg that slipped
    since the previous one."""
    emu = Emulator.from_preset("ideal", seed=6)
    emu.add_contact(_Ceiling(emu.geometry.nominal_pose.translation[2] + 0.001))
    states: list[TruthState] = []
    emu.subscribe(states.append, every=emu.params.physics_dt)
    readings = [emu.read()]
    emu.command_velocity(np.full(6, 0.02))
    for _ in range(150):
        emu.advance(emu.link_period)
        readings.append(emu.read())
    dt = emu.params.physics_dt
    jacks = np.array([state.jack_lengths for state in states])
    rates = np.array([state.jack_rates for state in states])
    np.testing.assert_allclose(np.diff(jacks, axis=0), dt * rates[1:], rtol=0, atol=1e-15)
    slipped = np.array([state.force_limited for state in states])
    assert slipped.any()
    assert np.abs(rates[slipped]).max() > 0.02  # the clutch is not bound by the servo
    assert np.abs([state.jack_speeds for state in states]).max() <= 0.02 + 1e-12
    assert np.abs([state.leg_forces for state in states]).max() <= 1500.0 + 1e-9
    times = np.array([state.t for state in states])
    for before, reading in itertools.pairwise(readings):
        window = (times > before.t + 1e-9) & (times <= reading.t + 1e-9)
        np.testing.assert_array_equal(reading.slipped, slipped[window].any(axis=0))
        stalled = np.array([state.stalled for state in states])[window]
        np.testing.assert_array_equal(reading.stalled, stalled.any(axis=0))
    assert any(reading.slipped.any() for reading in readings)


# -- timing faults ---------------------------------------------------------------------


def test_pure_delay_on_leg_6() -> None:
    emu = Emulator.from_preset("ideal", leg_delays=(0, 0, 0, 0, 0, 0.2))
    emu.command_velocity(np.full(6, 0.01))
    speeds = []
    for _ in range(400):
        emu.advance(0.001)
        speeds.append(emu.truth().jack_speeds)
    speeds = np.array(speeds)
    start = np.argmax(speeds > 0.005, axis=0) * 0.001
    assert start[:5] == pytest.approx(0.0, abs=0.0015)
    assert start[5] == pytest.approx(0.2, abs=0.0015)


def test_stacked_orders_execute_late_and_in_order() -> None:
    emu = Emulator.from_preset("ideal", queue_service_period=0.05, queue_capacity=8)
    orders = [0.001, 0.002, 0.003, 0.004]
    seen = []
    for k in range(250):
        if k < len(orders):  # a burst: four orders within 4 ms
            emu.command_velocity(np.full(6, orders[k]))
        emu.advance(0.001)
        seen.append(emu.truth().jack_speeds[0])
    changes = [(k, v) for k, v in enumerate(seen) if k == 0 or v != seen[k - 1]]
    values = [round(v, 6) for _, v in changes]
    assert values == orders
    times = [k for k, _ in changes]
    assert np.diff(times) == pytest.approx([50, 50, 50], abs=1)
    assert emu.truth().queue_length == 0


def test_lost_orders_are_known_when_sent() -> None:
    """The shared-memory preset's permanent backlog: one order per 16 ms link
    period against one served per 20 ms fills the 4-deep queue; from then on
    one order in five is lost, each one flagged by its CommandStatus, and the
    others execute about 4 × 20 ms late."""
    emu = Emulator.from_preset("shared_memory")
    res = emu.geometry.legs.velocity_unit
    statuses = []
    for k in range(1, 101):  # order k asks k DAC units, so that it can be told apart
        statuses.append(emu.command_velocity(np.full(6, k * res)))
        emu.advance(emu.link_period)
    emu.advance(0.2)
    dropped = [s.dropped for s in statuses]
    assert emu.lost_orders == sum(dropped) == emu.orders.dropped
    assert sum(dropped[:5]) == 0 and sum(dropped[50:]) == 10  # 1 in 5, once full
    served = [(step, round(float(o.value[0]) / res)) for step, o in emu.orders.served]
    assert [units for _, units in served] == [k for k, lost in enumerate(dropped, 1)
                                             if not lost]
    late = [step * 0.001 - statuses[units - 1].t for step, units in served]
    assert late[-1] == pytest.approx(4 * 0.020, abs=0.005)  # [s]
    # The Robot interface reports it; a robot without a queue keeps the default.
    assert Robot.lost_orders.fget(emu) == 0  # type: ignore[attr-defined]


@pytest.mark.parametrize("seed", range(5))
def test_send_time_fate_matches_the_queue(seed: int) -> None:
    """Random bursts of orders: exactly the orders not flagged dropped are
    executed, in order, and the queue never overflows."""
    rng = np.random.default_rng(seed)
    emu = Emulator.from_preset("ideal", link_latency=0.003, queue_service_period=0.005,
                               queue_capacity=3)
    statuses = []
    for _ in range(400):
        for _ in range(int(rng.choice([0, 0, 0, 1, 1, 2, 4]))):
            statuses.append(emu.command_velocity(np.full(6, 1e-5 * (len(statuses) + 1))))
        emu.advance(0.001 * int(rng.integers(1, 4)))
        assert emu.truth().queue_length <= 3
    emu.advance(3.0)
    kept = [k for k, status in enumerate(statuses, 1) if not status.dropped]
    served = [round(float(o.value[0]) / 1e-5) for _, o in emu.orders.served]
    assert served == kept[-len(served):] and len(served) == min(len(kept), len(served))
    assert emu.lost_orders == len(statuses) - len(kept) > 0


def test_velocity_orders_are_integers() -> None:
    emu = Emulator.from_preset("serial_link")
    assert emu.params.quantize_velocity
    res = emu.geometry.legs.velocity_unit
    assert res == pytest.approx(0.02 / 2047)
    status = emu.command_velocity([1e-5, 2.6e-5, -4e-5, 0.0, 0.0199, 0.3])
    units = status.sent / res
    np.testing.assert_allclose(units, np.rint(units), atol=1e-9)
    assert status.saturated.tolist() == [False] * 5 + [True]


def test_link_latency_and_period() -> None:
    emu = Emulator.from_preset("serial_link")
    assert emu.read().t == 0.0
    emu.advance(0.072 + 0.035)
    assert emu.read().t == 0.0  # the 72 ms sample is still crossing the link
    emu.advance(0.001)
    assert emu.read().t == pytest.approx(0.072)


def test_subscribers_see_the_truth() -> None:
    emu = Emulator.from_preset("ideal")
    seen: list[float] = []
    stop = emu.subscribe(lambda s: seen.append(s.t), every=0.05)
    emu.advance(0.2)
    stop()
    emu.advance(0.1)
    assert seen == pytest.approx([0.05, 0.10, 0.15, 0.20])


# -- parameters and bad input ----------------------------------------------------------


def test_parameters_from_toml(tmp_path: Path) -> None:
    f = tmp_path / "emu.toml"
    f.write_text('[emulator]\npreset = "serial_link"\nlink_period = 0.05\n'
                 "leg_delays = [0, 0, 0, 0, 0, 0.1]\n")
    p = EmulatorParams.from_toml(f)
    assert p.link_period == 0.05 and p.leg_delays[5] == 0.1
    assert p.name == "serial_link+overrides"  # not the preset itself any more
    assert p.glitch_rate == preset("serial_link").glitch_rate
    f.write_text('preset = "serial_link"\n')
    assert EmulatorParams.from_toml(f) == preset("serial_link")
    assert Emulator.from_toml(f).preset == "serial_link"
    for text, key in (("wobble = 1\n", "wobble"), ('link_period = "fast"\n', "link_period"),
                      ("link_period = -1.0\n", "link_period"), ('preset = "usb"\n', "preset"),
                      ("leg_delays = [0, 0]\n", "leg_delays"), ("queue_capacity = 1.5\n",
                                                               "queue_capacity"),
                      ('name = "serial_link"\n', "name"),
                      ('preset = "ideal"\nname = "ideal"\n', "name"),
                      ("link_period = 0.0105\n", "link_period")):
        f.write_text(text)
        with pytest.raises(gp.ConfigurationError) as info:
            EmulatorParams.from_toml(f)
        assert info.value.key == key and str(f) in str(info.value)
    f.write_bytes(b"link_period = 0.01 # \xff\n")
    with pytest.raises(gp.ConfigurationError, match="UTF-8") as info:
        EmulatorParams.from_toml(f)
    assert info.value.source == str(f) and "xff" in str(info.value)
    with pytest.raises(gp.MissingFileError):
        EmulatorParams.from_toml(tmp_path / "none.toml")


def test_preset_names_say_when_parameters_were_overridden() -> None:
    for name in ("ideal", "shared_memory", "serial_link"):
        assert Emulator.from_preset(name).preset == name
        emu = Emulator.from_preset(name, seed=3, force_noise=0.0)
        assert emu.preset == f"{name}+overrides"
        assert emu.params.with_overrides(glitch_rate=0.0).name == f"{name}+overrides"
        assert preset(name).with_overrides().name == name
    # A preset's name on other values is refused, whichever way it comes.
    with pytest.raises(gp.ConfigurationError, match="differ from it in link_period") as info:
        EmulatorParams(name="serial_link")
    assert info.value.key == "name"
    with pytest.raises(gp.ConfigurationError) as info:
        preset("ideal").with_overrides(name="serial_link")
    assert info.value.key == "name" and "'serial_link'" in str(info.value)
    assert EmulatorParams(name="my bench").name == "my bench"
    # Built directly, parameters derive from the ideal preset's defaults.
    assert EmulatorParams() == preset("ideal")
    assert EmulatorParams(link_period=0.02).name == "ideal+overrides"


def test_bad_input_raises_typed_errors() -> None:
    with pytest.raises(gp.ConfigurationError, match="unknown preset"):
        Emulator.from_preset("usb")
    # The jacks' speed is the legs' hardware, not an emulator fault.
    with pytest.raises(gp.ConfigurationError, match="unknown key") as info:
        Emulator.from_preset("ideal", max_leg_speed=0.05)
    assert info.value.key == "max_leg_speed"
    with pytest.raises(gp.ConfigurationError, match="damper_damping"):
        Emulator.from_preset("ideal", damper_damping=-5.0)
    with pytest.raises(gp.GeometryError, match="damper_stiffness"):
        Emulator.from_preset("ideal", geometry=gp.main_gauche().with_legs(damper_stiffness=-8e4))
    emu = Emulator.from_preset("ideal")
    with pytest.raises(gp.NonFiniteError):
        emu.command_velocity([0, 0, np.nan, 0, 0, 0])
    with pytest.raises(gp.NonFiniteError):
        emu.command_position([0.48, 0.48, np.inf, 0.48, 0.48, 0.48])
    with pytest.raises(gp.InputShapeError):
        emu.command_velocity([0, 0, 0])
    with pytest.raises(gp.ConfigurationError):
        emu.advance(-1.0)
    with pytest.raises(gp.ConfigurationError, match="gains must be > 0"):
        emu.set_force_calibration(ForceCalibration(np.zeros(6), np.zeros(6)))
    with pytest.raises(gp.ConfigurationError, match="ForceCalibration"):
        emu.set_force_calibration((np.ones(6), np.zeros(6)))  # type: ignore[arg-type]


def _emulator_case(**kw: object) -> object:
    return lambda: Emulator(EmulatorParams(**kw))  # type: ignore[arg-type]


_ideal = Emulator.from_preset("ideal")

BAD_INPUT = {
    # case: (what to call, key, texts the message must hold: the value and the limit)
    "geometry='x'": (lambda: Emulator.from_preset("ideal", geometry="x"), "geometry",
                     ["'x'", "Geometry"]),
    "seed=-1": (lambda: Emulator(preset("ideal"), seed=-1), "seed", ["-1", "≥ 0"]),
    "seed=1.5": (lambda: Emulator(preset("ideal"), seed=1.5), "seed", ["1.5", "integer"]),
    "restart(seed=-2)": (lambda: _ideal.restart(seed=-2), "seed", ["-2", "≥ 0"]),
    "remove_contact(unknown)": (lambda: _ideal.remove_contact(object()), "contact",
                                ["object", "contacts"]),
    "advance('1')": (lambda: _ideal.advance("1"), "duration", ["'1'", "number"]),
    "advance(True)": (lambda: _ideal.advance(True), "duration", ["True", "number"]),
    "subscribe(3)": (lambda: _ideal.subscribe(3), "callback", ["3", "callable"]),
    "subscribe(every=-1)": (lambda: _ideal.subscribe(print, every=-1.0), "every",
                            ["-1.0", "≥ 0 s"]),
    "subscribe(every=0)": (lambda: _ideal.subscribe(print, every=0.0), "every",
                           ["0.0", "multiple ≥ 1"]),
    "subscribe(every=1.5 ms)": (lambda: _ideal.subscribe(print, every=0.0015), "every",
                                ["0.0015", "0.001"]),
    "subscribe(every='1')": (lambda: _ideal.subscribe(print, every="1"), "every", ["'1'"]),
    "legs max_speed='0.01'": (lambda: gp.LegSpec(max_speed="0.01"), "max_speed",
                              ["'0.01'", "number"]),
    "legs max_speed=-1": (lambda: gp.LegSpec(max_speed=-1.0), "max_speed",
                          ["-1.0", "> 0 m/s"]),
    "legs force_bits=30": (lambda: gp.LegSpec(force_bits=30), "force_bits", ["30", "[4, 24]"]),
    "legs stroke too short": (lambda: gp.LegSpec(stroke=(0.47, 0.5)), "stroke",
                              ["0.47", "damper travel 0.0375"]),
    "glitch_counts=5": (lambda: EmulatorParams(glitch_counts=5), "glitch_counts",
                        ["5", "2 integers"]),
    "glitch_counts=(21,)": (lambda: EmulatorParams(glitch_counts=(21,)), "glitch_counts",
                            ["(21,)", "2 integers"]),
    "glitch_counts=(25, 21)": (lambda: EmulatorParams(glitch_counts=(25, 21)), "glitch_counts",
                               ["(25, 21)", "min ≤ max"]),
    "glitch_counts=(21, 5000)": (lambda: Emulator(EmulatorParams(glitch_counts=(21, 5000))),
                                 "glitch_counts", ["5000", "2048"]),
    "preset glitch_counts=5": (lambda: preset("ideal", glitch_counts=5), "glitch_counts",
                               ["5", "2 integers"]),
    "leg_delays=5": (lambda: EmulatorParams(leg_delays=5), "leg_delays", ["5", "6 numbers"]),
    "preset leg_delays=5": (lambda: preset("ideal", leg_delays=5), "leg_delays", ["5", "6"]),
    "leg_delays=(True,)*6": (lambda: EmulatorParams(leg_delays=(True,) * 6), "leg_delays[0]",
                             ["True", "number"]),
    "leg_delays 1e4 s": (lambda: EmulatorParams(leg_delays=(0,) * 5 + (1e4,)), "leg_delays",
                         ["10000", "[0, 10] s"]),
    "leg_delays 0.5 ms": (lambda: EmulatorParams(leg_delays=(0,) * 5 + (0.0005,)),
                          "leg_delays", ["0.0005", "multiples of physics_dt"]),
    "queue_capacity=True": (lambda: EmulatorParams(queue_capacity=True), "queue_capacity",
                            ["True", "integer"]),
    "link_period=10.5 ms": (lambda: EmulatorParams(link_period=0.0105), "link_period",
                            ["0.0105", "multiple of physics_dt = 0.001"]),
    "link_latency=0.5 ms": (lambda: preset("shared_memory", link_latency=0.0005),
                            "link_latency", ["0.0005", "multiple"]),
    "queue_service_period=2.5 ms": (lambda: EmulatorParams(queue_service_period=0.0025),
                                    "queue_service_period", ["0.0025", "multiple"]),
    "name=3": (lambda: EmulatorParams(name=3), "name", ["3", "string"]),
    "physics_dt=6 ms": (_emulator_case(physics_dt=0.006, link_period=0.012), "physics_dt",
                        ["0.006", "stability limit", "0.003911"]),
    "physics_dt=4 ms": (_emulator_case(physics_dt=0.004, link_period=0.012), "physics_dt",
                        ["0.004", "< 0.003911"]),
    "damper_damping=1500": (_emulator_case(damper_damping=1500.0), "physics_dt",
                            ["0.001", "c = 1500"]),
}


@pytest.mark.parametrize("case", list(BAD_INPUT))
def test_bad_input_names_the_value_and_the_limit(case: str) -> None:
    call, key, texts = BAD_INPUT[case]
    with pytest.raises(gp.ConfigurationError) as info:
        call()  # type: ignore[operator]
    assert isinstance(info.value, gp.GauchePinError) and isinstance(info.value, ValueError)
    assert info.value.key == key
    for text in texts:
        assert text in str(info.value), (text, str(info.value))


def test_accepted_parameters_are_normalised() -> None:
    p = EmulatorParams(leg_delays=[0, 0, 0, 0, 0, 0.2], glitch_counts=[20, 25])
    assert p.leg_delays == (0, 0, 0, 0, 0, 0.2) and p.glitch_counts == (20, 25)
    hash(p)
    assert EmulatorParams(leg_delays=(0,) * 5 + (10.0,)).leg_delays[5] == 10.0  # the bound
    emu = Emulator(EmulatorParams(physics_dt=0.002, link_period=0.01))
    emu.advance(0.1)
    assert emu.time == pytest.approx(0.1)


def test_readings_are_read_only() -> None:
    emu = Emulator.from_preset("shared_memory")
    emu.step()
    r = emu.read()
    for name in ("leg_lengths", "leg_forces", "leg_length_counts", "leg_force_counts",
                 "force_saturated", "stalled", "slipped"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(r, name)[0] = 0
    assert emu.read() is r


def test_reset_restarts_the_random_generator() -> None:
    def run(emu: Emulator) -> list[list[int]]:
        counts = []
        for k in range(40):
            emu.command_velocity(np.full(6, 1e-3 * (k % 3)))
            counts.append(emu.step().leg_force_counts.tolist())
        return counts

    emu = Emulator.from_preset("serial_link", seed=9)
    first = run(emu)
    gains = emu.true_force_calibration.gains
    emu.restart()
    assert run(emu) == first
    assert run(Emulator.from_preset("serial_link", seed=9)) == first
    emu.restart(seed=10)
    assert emu.seed == 10
    other = run(emu)
    assert other != first
    assert other == run(Emulator.from_preset("serial_link", seed=10))
    assert not np.array_equal(emu.true_force_calibration.gains, gains)


# -- contacts seen through the sensors ---------------------------------------------


def _pressed_block(preset_name: str, mu: float, **overrides: object) -> tuple[Emulator, object]:
    """The emulator with a 60 × 40 mm block on the platform pressed against
    the fixed tool on its y = −20 mm face, settled."""
    from gauche_pin.simulation import Outline, PlanarObjectContact

    emu = Emulator.from_preset(preset_name, seed=8, **overrides)
    v = np.array([(-30.0, -20.0), (30.0, -20.0), (30.0, 20.0), (-30.0, 20.0)]) * 1e-3
    block = Outline(v, 0.0, 0.03, mu, mu)
    z0 = emu.geometry.nominal_pose.translation[2]
    contact = PlanarObjectContact(block, [0.0, -0.022 + 1.5e-3, z0 + 0.015])
    emu.add_contact(contact)
    emu.advance(0.5)
    return emu, contact


def _measured_external_force(emu: Emulator) -> np.ndarray:
    """Cartesian force on the platform from the converted readings, minus the
    weight of the moving mass (what a calibrated controller computes)."""
    g = emu.geometry
    r = emu.read()
    pose = gp.forward_kinematics(g, r.leg_lengths).pose
    W = gp.wrench_from_leg_forces(g, pose, r.leg_forces)
    m = emu.dynamics.moving_mass
    return W[:3] - m * np.array([0, 0, -9.81])  # the legs balance weight + contact


def test_pushing_a_frictionless_face_reads_the_contact_force() -> None:
    emu, contact = _pressed_block("shared_memory", 0.0, force_gain_spread=0.0,
                                  force_offset_spread=0.0, **QUIET)
    info = contact.info
    assert info.active and info.normal_force > 2.0
    F = _measured_external_force(emu)
    # The quantisation bound: half a count plus the non-linearity on each leg.
    Jinv = gp.inverse_jacobian(emu.geometry, emu.truth().pose)
    per_leg = emu.geometry.legs.force_count / 2 + 1e-4 * 300.0
    bound = np.abs(Jinv[:, :3]).sum(axis=0) * per_leg + 0.02  # + the FK pose from 61 µm counts
    assert np.all(np.abs(F - info.force) <= bound), (F, info.force, bound)
    # Without friction the force is along the face normal: +y of the
    # platform frame (the platform tilts a little under the load).
    normal = emu.truth().pose.rotation @ [0.0, 1.0, 0.0]
    np.testing.assert_allclose(info.normal, normal, atol=1e-5)  # [rad]
    np.testing.assert_allclose(info.force, info.normal_force * info.normal, atol=1e-12)
    assert np.all(np.abs(F - info.normal_force * normal) <= bound)


def test_sliding_along_a_face_leans_the_force_by_atan_mu() -> None:
    mu = 0.3
    emu, contact = _pressed_block("ideal", mu)
    g = emu.geometry
    # Stiction: a 5 µm push along the face stays inside the cone.
    before = emu.truth().pose.translation.copy()
    emu.command_velocity(gp.inverse_jacobian(g, emu.truth().pose) @ [5e-5, 0, 0, 0, 0, 0])
    emu.advance(0.1)
    emu.command_velocity(np.zeros(6))
    emu.advance(0.3)
    info = contact.info
    assert not info.sliding
    assert info.tangential_force < mu * info.normal_force
    assert abs(emu.truth().pose.translation[0] - before[0]) < 1e-5
    # Sliding at the report's contour speed: the force leans by atan(μ).
    for _ in range(40):
        pose = emu.truth().pose
        emu.command_velocity(gp.inverse_jacobian(g, pose) @ [4e-4, 0, 0, 0, 0, 0])
        emu.advance(0.05)
    info = contact.info
    assert info.sliding
    F = _measured_external_force(emu)  # ideal preset: exact readings
    # The true force leans from the face normal by exactly atan μ while
    # sliding; the readings see it plus the inertia force δ of the platform
    # and legs (a static reading's only error here), which turns it by at
    # most asin(‖δ‖/‖F‖).
    true = info.force

    def lean(force: np.ndarray) -> float:
        return float(np.arccos(force @ info.normal / np.linalg.norm(force)))

    assert lean(true) == pytest.approx(np.arctan(mu), abs=1e-9)
    delta = float(np.linalg.norm(F - true))
    assert delta <= 0.02  # [N], 0.4 % of the force: quasi-static (measured 7 mN)
    assert lean(F) == pytest.approx(np.arctan(mu), abs=math.asin(delta / np.linalg.norm(true)))
    assert np.sign(F[0]) == -1.0  # friction on the platform opposes its +x motion


def test_advance_carries_the_remainder_of_a_duration() -> None:
    """No requested time vanishes: the physics makes whole 1 ms steps and the
    rest of a duration is carried into the next advance."""
    emu = Emulator.from_preset("ideal")
    for _ in range(3):
        emu.advance(0.0004)
    assert emu.time == pytest.approx(0.001)  # 1.2 ms asked: one step, 0.2 ms carried
    emu.advance(0.0123)
    assert emu.time == pytest.approx(0.013)  # 13.5 ms asked in all: 13 steps
    emu.advance(0.0005)
    assert emu.time == pytest.approx(0.014)
    total = 0.0
    rng = np.random.default_rng(3)
    for d in rng.uniform(0.0, 0.01, 400):
        emu.advance(float(d))
        total += float(d)
        assert 0.0 <= (0.014 + total) - emu.time < emu.params.physics_dt + 1e-12
    emu.restart()
    emu.advance(0.0004)
    assert emu.time == 0.0  # the restart forgot what was carried
    emu.advance(0.0006)
    assert emu.time == pytest.approx(0.001)
