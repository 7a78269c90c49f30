"""Sensor models: strain-gauge force ADCs and potentiometer length ADCs.

**Force sensors (RR-1003 §2.3, §2.4).** Each leg carries a single-axis
strain gauge on a bipolar ADC spanning ±``legs.sensor_range`` (12 bits over
±30 daN on the main gauche: one count is 2·300 N / 4096 ≈ 0.146 N, "about
0.15 N"; see :class:`~gauche_pin.spec.LegSpec`). The chain from the true leg
force f (tension positive) to the count mes is::

    f_s = f + NL·FS·h(f/FS)          gauge non-linearity, h(x) = (3√3/2)(x³ − x)
    mes = round((f_s − b_i) / a_i + noise)

with per-sensor true coefficients a_i = a·(1 + ε_i), b_i (§2.4.2's
f_i = a_i·mes_i + b_i), unknown to controllers until calibrated. |h| ≤ 1 on
[−1, 1], so the non-linearity is at most NL of full scale. The noise is
Gaussian and independent per leg and reading, of standard deviation
``force_noise`` on a leg at rest and √(force_noise² + (force_noise_moving·s)²)
on a leg whose jack is driven at speed v, s = min(1, |v|/legs.max_speed): the
jacks' motors and switching drives (§2.3) add noise while they run (the
emulator passes the speeds its servos drove over the last physics step).
With ``force_noise_moving`` 0, or every jack at rest, the noise is drawn
exactly as without it. Then, per reading (§2.4.1):

* with probability ``glitch_rate`` one sensor, chosen uniformly, is off by
  ``glitch_counts`` (uniform integers, random sign): about 5 % of readings
  wrong by 20-30 counts, spread over the six sensors. The glitch replaces
  that reading: its count is the noise-free count, rounded, plus the glitch,
  so its error is exactly the drawn 21-30 counts (never 20 nor 31 because
  of the noise);
* with probability ``saturation_rate`` one sensor reads an ADC limit.

Counts are clipped to the ADC range (saturation). The robot converts counts
with its *current* calibration table, a
:class:`~gauche_pin.hardware.interface.ForceCalibration` (nominal until a
calibration is loaded).

**Length sensors (§2.3).** Linear potentiometers over the stroke, on an ADC
of ``legs.length_bits``: one count is ``legs.length_count``,
(ρ_max − ρ_min)/4095 ≈ 61 µm for the main gauche; counts are
``legs.length_counts(ρ)``, rint((ρ − ρ_min)/length_count) clipped to the
ADC's range.
"""

from __future__ import annotations

import numpy as np

from ..spec import LegSpec
from .interface import ForceCalibration
from .params import EmulatorParams

__all__ = ["ForceSensors", "LengthSensors"]

_H_SCALE = 1.5 * np.sqrt(3.0)  # max |x³ − x| on [−1, 1] is 2/(3√3)


class ForceSensors:
    """The six strain-gauge force channels (see the module docstring).

    Attributes:
        true_gains: (6,) the sensors' true a_i [N/count].
        true_offsets: (6,) the sensors' true b_i [N].
        calibration: the table the robot converts with.
    """

    def __init__(self, params: EmulatorParams, legs: LegSpec, rng: np.random.Generator) -> None:
        self.params = params
        self.legs = legs
        self.nominal_gain = legs.force_count
        self.calibration = ForceCalibration.nominal(legs)
        self.lo, self.hi = legs.force_count_range
        self.reseed(rng)

    def reseed(self, rng: np.random.Generator) -> None:
        """Draw the sensors' true gains and offsets from ``rng`` and take
        their noise and glitches from it from now on (the calibration table
        the robot converts with is kept)."""
        p = self.params
        self.rng = rng
        self.true_gains = self.nominal_gain * (
            1.0 + rng.uniform(-1.0, 1.0, 6) * p.force_gain_spread)
        self.true_offsets = rng.uniform(-1.0, 1.0, 6) * p.force_offset_spread
        for a in (self.true_gains, self.true_offsets):
            a.flags.writeable = False

    @property
    def true_calibration(self) -> ForceCalibration:
        """The sensors' true (a_i, b_i), as a table."""
        return ForceCalibration(self.true_gains, self.true_offsets)

    def counts(self, forces: np.ndarray, speeds: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
        """(mes as float counts before rounding, integer counts) of one reading
        of the true leg forces ``forces`` [N], the jacks driven at ``speeds``
        [m/s] (None: at rest).

        Noise, glitches and saturation are drawn here, from the emulator's
        generator.
        """
        p = self.params
        fs = self.legs.sensor_range
        f = forces
        if p.force_nonlinearity:
            x = f / fs
            f = f + p.force_nonlinearity * fs * _H_SCALE * (x * x * x - x)
        mes = (f - self.true_offsets) / self.true_gains
        rng = self.rng
        moving = self._moving_noise(speeds) if p.force_noise_moving else None
        if moving is not None:  # some jack runs: one draw, per-leg deviations
            sigma = np.sqrt(p.force_noise * p.force_noise + moving * moving)  # [counts]
            out = mes + sigma * rng.standard_normal(6)
        elif p.force_noise:
            out = mes + rng.normal(0.0, p.force_noise, 6)
        else:
            out = mes.copy()
        counts = np.rint(out)
        if p.glitch_rate and rng.random() < p.glitch_rate:
            i = int(rng.integers(6))
            lo, hi = p.glitch_counts
            glitch = float(rng.choice((-1.0, 1.0)) * int(rng.integers(lo, hi + 1)))
            out[i] = mes[i] + glitch
            counts[i] = np.rint(mes[i]) + glitch
        if p.saturation_rate and rng.random() < p.saturation_rate:
            i = int(rng.integers(6))
            out[i] = counts[i] = self.hi if rng.random() < 0.5 else self.lo
        np.clip(out, self.lo, self.hi, out=out)
        np.clip(counts, self.lo, self.hi, out=counts)
        return out, counts.astype(np.int64)

    def _moving_noise(self, speeds: np.ndarray | None) -> np.ndarray | None:
        """(6,) the extra noise deviations force_noise_moving·min(1, |v|/v_max)
        [counts] of jacks driven at ``speeds`` [m/s], or None when none runs."""
        if speeds is None:
            return None
        p = self.params
        extra = np.abs(speeds) * (p.force_noise_moving / self.legs.max_speed)
        if not extra.any():
            return None
        return np.minimum(extra, p.force_noise_moving, out=extra)

    def convert(self, mes: np.ndarray) -> np.ndarray:
        """Forces [N] the robot reports for counts ``mes`` (its calibration)."""
        return self.calibration.convert(mes)

    def sample(self, forces: np.ndarray, speeds: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(the counts to convert, integer counts, saturated mask) of one
        reading of ``forces`` [N], the jacks driven at ``speeds`` [m/s]
        (None: at rest). With ``quantize_forces`` off, the counts to convert
        are the unrounded ones (so the ideal preset reports the exact
        forces)."""
        mes, counts = self.counts(forces, speeds)
        used = counts.astype(float) if self.params.quantize_forces else mes
        saturated = (counts <= self.lo) | (counts >= self.hi)
        return used, counts, saturated

    def read(self, forces: np.ndarray, speeds: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(converted forces [N], integer counts, saturated mask) of one
        reading, converted with the current calibration (see :meth:`sample`)."""
        used, counts, saturated = self.sample(forces, speeds)
        return self.convert(used), counts, saturated


class LengthSensors:
    """The six potentiometer channels over the leg stroke.

    Counts are ``legs.length_counts`` of the true lengths, converted back with
    ``legs.lengths_from_counts``: the same two conversions as the robot link's
    (:mod:`~gauche_pin.hardware.remote`), so that lengths read over the wire
    equal the emulator's own, bit for bit.
    """

    def __init__(self, params: EmulatorParams, legs: LegSpec) -> None:
        self.params = params
        self.legs = legs
        self.lo, self.hi = legs.stroke

    def read(self, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(converted lengths [m], integer counts): with ``quantize_lengths``
        the lengths of the counts, else the true lengths clipped to the
        stroke."""
        counts = self.legs.length_counts(lengths)
        if self.params.quantize_lengths:
            return self.legs.lengths_from_counts(counts), counts
        return np.clip(lengths, self.lo, self.hi), counts
