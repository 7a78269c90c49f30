"""Force-sensor noise while the jacks run (``force_noise_moving``, RR-1003
§2.3's switching drives, bounded by §2.4.1's error thresholds).

The statistics below compare sample variances with their exact values. For
n independent values of variance σ² and kurtosis κ, the sample variance s²
has a relative standard error √((κ − 1)/n + 2/(n(n − 1))); a Gaussian has
κ = 3, i.e. (n − 1)s²/σ² is χ²(n − 1) and the relative standard error is
√(2/(n − 1)). A Gaussian plus an independent rounding error (uniform,
κ = 1.8) has κ < 3, so √(2/(n − 1)) is an upper bound there too. We allow
5 standard errors (a two-sided false alarm of 5.7e-7 per check; the runs are
seeded, so a pass is reproducible anyway), and 5 standard errors σ/√n for a
mean.

Rounding: counts are rint(x + n) with n ~ N(0, σ²). For σ ≥ 1 the rounding
error rint(x + n) − (x + n) is uniform on [−½, ½] and uncorrelated with n up
to terms in exp(−2π²σ²) < 3e-9 (Sheppard's correction), whatever x, so the
residual rint(x + n) − x has mean 0 and variance σ² + 1/12.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import gauche_pin as gp
from gauche_pin.hardware import Emulator, EmulatorParams, preset
from gauche_pin.hardware.params import from_mapping
from gauche_pin.hardware.sensors import ForceSensors

LEGS = gp.MAIN_GAUCHE_LEGS
VMAX = LEGS.max_speed  # 2 cm/s, §2.3
QUIET = dict(glitch_rate=0.0, saturation_rate=0.0)
SHEPPARD = 1.0 / 12.0  # [counts²] the variance rounding adds (module docstring)


def _within_chi2(sample_var: float, expected: float, n: int) -> bool:
    """s² within 5 relative standard errors √(2/(n − 1)) of σ²."""
    return abs(sample_var / expected - 1.0) <= 5.0 * math.sqrt(2.0 / (n - 1))


def _check_residuals(residuals: np.ndarray, sigma2: np.ndarray) -> None:
    """Each column: mean 0 within 5σ/√n, variance σ² within the χ² bound."""
    n = residuals.shape[0]
    var = residuals.var(axis=0, ddof=1)
    mean = residuals.mean(axis=0)
    for leg in range(residuals.shape[1]):
        assert abs(mean[leg]) <= 5.0 * math.sqrt(sigma2[leg] / n), (leg, mean[leg])
        assert _within_chi2(float(var[leg]), float(sigma2[leg]), n), (leg, var[leg], sigma2[leg])


# -- the sensor model alone ------------------------------------------------------


def test_sensor_noise_grows_with_each_jacks_speed() -> None:
    fn, fm = 1.0, 3.0  # [counts]
    p = preset("ideal", quantize_forces=True, force_noise=fn, force_noise_moving=fm,
               force_gain_spread=0.02, force_offset_spread=3.0, **QUIET)
    sensors = ForceSensors(p, LEGS, np.random.default_rng(11))
    f = np.array([-80.0, -30.0, 0.0, 25.0, 60.0, 120.0])  # [N]
    speeds = np.array([0.0, 0.25, 0.5, 1.0, -0.5, 2.5]) * VMAX  # the last beyond the limit
    exact = (f - sensors.true_offsets) / sensors.true_gains  # noise-free counts
    n = 20_000
    raw = np.empty((n, 6))
    counts = np.empty((n, 6))
    for k in range(n):
        raw[k], counts[k] = sensors.counts(f, speeds)
    # σ² = force_noise² + (force_noise_moving·min(1, |v|/v_max))², by hand:
    # scales 0, 1/4, 1/2, 1, 1/2 and 1 (clipped).
    sigma2 = fn**2 + fm**2 * np.array([0.0, 1 / 16, 1 / 4, 1.0, 1 / 4, 1.0])
    _check_residuals(raw - exact, sigma2)  # Gaussian, χ²
    _check_residuals(counts - exact, sigma2 + SHEPPARD)  # the integer counts
    # The legs are independent: correlations within 5/√n of 0.
    corr = np.corrcoef((raw - exact).T)
    assert np.abs(corr[np.triu_indices(6, 1)]).max() <= 5.0 / math.sqrt(n)


def test_sensor_at_rest_or_without_speeds_keeps_force_noise() -> None:
    p = preset("ideal", force_noise=1.5, force_noise_moving=3.5, **QUIET)
    f = np.linspace(-50.0, 50.0, 6)
    n = 20_000
    for speeds in (None, np.zeros(6)):
        sensors = ForceSensors(p, LEGS, np.random.default_rng(5))
        exact = (f - sensors.true_offsets) / sensors.true_gains
        raw = np.array([sensors.counts(f, speeds)[0] for _ in range(n)])
        _check_residuals(raw - exact, np.full(6, 1.5**2))


def test_sensor_parameter_zero_draws_the_old_noise_exactly() -> None:
    # The noise without force_noise_moving, rebuilt from a twin generator:
    # reseed draws the gains and then the offsets (6 uniforms each), then each
    # reading draws normal(0, force_noise, 6) and nothing else.
    for p in (preset("shared_memory", **QUIET), preset("shared_memory", force_noise_moving=0.0,
                                                      **QUIET)):
        sensors = ForceSensors(p, LEGS, np.random.default_rng(21))
        twin = np.random.default_rng(21)
        gains = LEGS.force_count * (1.0 + twin.uniform(-1.0, 1.0, 6) * p.force_gain_spread)
        offsets = twin.uniform(-1.0, 1.0, 6) * p.force_offset_spread
        f = np.array([-40.0, -20.0, 5.0, 10.0, 30.0, 45.0])
        x = f / LEGS.sensor_range
        f_gauge = f + p.force_nonlinearity * LEGS.sensor_range * 1.5 * math.sqrt(3) * (x**3 - x)
        speeds = np.array([0.02, -0.01, 0.005, 0.0, 0.015, -0.02])
        for _ in range(200):
            expected = (f_gauge - offsets) / gains + twin.normal(0.0, p.force_noise, 6)
            raw, counts = sensors.counts(f, speeds)
            np.testing.assert_array_equal(raw, expected)
            np.testing.assert_array_equal(counts, np.rint(expected).astype(np.int64))


# -- the emulator passes the jacks' speeds ---------------------------------------


def _run_emulator(steps: int, orders: np.ndarray, **overrides: Any
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, Emulator]:
    """(counts, noise-free counts, jack speeds) of ``steps`` readings of the
    ideal emulator sampling every physics step, the jacks ordered to
    ``orders`` [m/s] and back every 0.5 s (|speed| constant, the legs stay
    near the nominal pose)."""
    emu = Emulator.from_preset("ideal", seed=4, link_period=0.001, quantize_forces=True,
                               **overrides)
    truths: list[tuple[np.ndarray, np.ndarray, bool]] = []
    emu.subscribe(lambda t: truths.append((t.leg_forces, t.jack_speeds, bool(t.stalled.any()))))
    counts = np.empty((steps, 6))
    for k in range(steps):
        if k % 500 == 0:
            emu.command_velocity(orders if (k // 500) % 2 == 0 else -orders)
        counts[k] = emu.step().leg_force_counts
    forces = np.array([t[0] for t in truths])
    assert len(truths) == steps and not any(t[2] for t in truths)
    exact = (forces - emu.forces.true_offsets) / emu.forces.true_gains
    return counts, exact, np.array([t[1] for t in truths]), emu


def test_emulator_noise_of_still_and_moving_legs() -> None:
    fn, fm = 1.0, 3.0  # [counts]
    orders = np.array([0.5, -0.5, 1.0, 0.0, 0.0, 0.0]) * VMAX  # legs 4-6 held still
    n = 6000
    counts, exact, speeds, _ = _run_emulator(n, orders, force_noise=fn, force_noise_moving=fm,
                                             force_gain_spread=0.03, force_offset_spread=4.0)
    # The jacks ran at the ordered speeds at every reading (ideal: no delay).
    np.testing.assert_allclose(np.abs(speeds), np.broadcast_to(np.abs(orders), speeds.shape),
                               rtol=0.0, atol=1e-15)
    sigma2 = fn**2 + fm**2 * np.array([0.25, 0.25, 1.0, 0.0, 0.0, 0.0]) + SHEPPARD
    _check_residuals(counts - exact, sigma2)


# -- the presets are unchanged ---------------------------------------------------


def _readings(params: EmulatorParams, orders: np.ndarray | None) -> tuple[list[Any], Any]:
    """1.5 s of readings, the jacks ordered to ``orders`` and back every 0.3 s
    (None: no order), and the random generator's final state."""
    emu = Emulator(params, seed=7)
    out = []
    every = round(0.3 / emu.link_period)
    for k in range(5 * every):
        if orders is not None and k % every == 0:
            emu.command_velocity(orders if (k // every) % 2 == 0 else -orders)
        r = emu.step()
        out.append((r.t, r.leg_force_counts.tobytes(), r.leg_forces.tobytes(),
                    r.leg_lengths.tobytes()))
    return out, emu.rng.bit_generator.state


@pytest.mark.parametrize("name", ["ideal", "shared_memory", "serial_link"])
def test_parameter_zero_is_bit_identical_to_its_absence(name: str) -> None:
    orders = np.array([0.3, -0.2, 0.5, 0.1, -0.4, 0.2]) * VMAX
    absent = preset(name)
    assert absent.force_noise_moving == 0.0  # every preset's default
    run, state = _readings(absent, orders)
    # Bit for bit, with the same random generator's state at the end: no draw.
    assert _readings(preset(name, force_noise_moving=0.0), orders) == (run, state)
    if name != "ideal":
        # Nonzero and every jack still: still the same readings ...
        assert _readings(preset(name, force_noise_moving=2.0), None) == _readings(absent, None)
        # ... and different ones once the jacks run (the comparison is not vacuous).
        assert _readings(preset(name, force_noise_moving=2.0), orders)[0] != run


# -- bounds (§2.4.1) ---------------------------------------------------------------


@pytest.mark.parametrize("value", [-0.1, -1e-12, math.nan, math.inf, 4.000001, 5.0, "loud"])
def test_bad_values_name_the_key(value: Any, tmp_path: Path) -> None:
    with pytest.raises(gp.ConfigurationError) as info:
        EmulatorParams(force_noise_moving=value)
    assert info.value.key == "force_noise_moving"
    with pytest.raises(gp.ConfigurationError) as info:
        preset("serial_link", force_noise_moving=value)
    assert info.value.key == "force_noise_moving"
    if isinstance(value, float) and math.isfinite(value):
        path = tmp_path / "emulator.toml"
        path.write_text(f"preset = 'shared_memory'\nforce_noise_moving = {value!r}\n")
        with pytest.raises(gp.ConfigurationError) as info:
            EmulatorParams.from_toml(path)
        assert info.value.key == "force_noise_moving" and str(path) in str(info.value)


def test_the_total_noise_stays_within_the_reports_thresholds() -> None:
    # 4 counts is a fifth of §2.4.1's 20-count error threshold.
    assert preset("ideal", force_noise_moving=4.0).force_noise_moving == 4.0
    assert preset("shared_memory", force_noise_moving=math.sqrt(16.0 - 0.09) - 1e-12)
    for base, fn, fm in (("shared_memory", 0.3, 4.0), ("ideal", 3.0, 3.0), ("ideal", 5.0, 0.1)):
        with pytest.raises(gp.ConfigurationError) as info:
            preset(base, force_noise=fn, force_noise_moving=fm)
        assert info.value.key == "force_noise_moving"
        assert f"{math.hypot(fn, fm):.6g} counts" in str(info.value)
    with pytest.raises(gp.ConfigurationError) as info:
        from_mapping({"force_noise": 3.0, "force_noise_moving": 3.0}, "task.toml", "emulator.")
    assert info.value.key == "emulator.force_noise_moving"
    # A loud gauge at rest stays allowed without the moving noise (as before).
    assert preset("ideal", force_noise=5.0).force_noise_moving == 0.0
    # At 4 counts, 20 counts are 5σ: the Gaussian tail 2·Φ(−5) per value is
    # under one false error over the table's 5000 readings of 6 sensors, and
    # 30 counts (7.5σ, where "le % d'erreur tombe à zéro") are far beyond.
    assert 5000 * 6 * math.erfc(5.0 / math.sqrt(2.0)) < 0.02
    assert math.erfc(7.5 / math.sqrt(2.0)) < 1e-13
