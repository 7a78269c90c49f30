"""The legs' hardware: one home for every limit of the jacks, sensors and dampers.

A :class:`LegSpec` describes the six identical legs of a platform (RR-1003
§2.3, §4.2): the SKF electric jack's stroke, speed and force limits, the
strain gauge's range and ADC, the potentiometer's ADC, the velocity DAC and
the elastic damper in series. It lives on the
:class:`~gauche_pin.geometry.Geometry` (``geometry.legs``), and every layer
reads its limits from there: the analysis defaults (stiffness, speed and
load limits), the leg-speed QP's rows, the emulator's sensors and order
pipeline, the physics' jack limits, the URDF's joint limits and the viewer's
force colours. Nothing else writes 2 cm/s, 300 N, 1500 N or 800 N/cm.

========================  =========================================  =========
field                     main gauche                                source
========================  =========================================  =========
``stroke``                0.35-0.60 m (an assumption: the report     families
                          does not state it)
``max_speed``             2 cm/s, SKF jacks                          §2.3
``max_force``             150 daN, SKF jacks (their overload clutch  §2.3
                          slips there)
``stall_fraction``        the servo's current limit stalls a jack at  assumption
                          97 % of ``max_force``
``sensor_range``          30 daN strain gauges, a bipolar ADC of     §2.3
                          ±this range
``force_bits``            12-bit force ADC, ≈ 0.15 N a count         §2.3
``length_bits``           12-bit potentiometer ADC over the stroke   §2.3
``velocity_bits``         12-bit DAC (±10 V) of the velocity orders  §2.3
``damper_stiffness``      k = 800 N/cm                               §4.2
========================  =========================================  =========
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ._config import Params, param
from .errors import ConfigurationError, NonFiniteError

__all__ = ["MAIN_GAUCHE_LEGS", "LegSpec"]


@dataclasses.dataclass(frozen=True)
class LegSpec(Params):
    """The hardware of each of the six legs (SI units; see the module table).

    Attributes:
        stroke: (min, max) leg length A_iB_i over the jack's stroke [m],
            damper included.
        max_speed: the jack's speed limit [m/s].
        max_force: the jack's force limit [N]: its overload clutch slips
            at it.
        stall_fraction: the fraction of ``max_force`` at which the servo's
            current limit stalls the jack (pushing further into the load).
        sensor_range: full scale of the force sensor [N]; its ADC spans
            ±this range.
        force_bits: resolution of the force ADC [bits].
        length_bits: resolution of the potentiometer ADC over the stroke
            [bits].
        velocity_bits: resolution of the velocity DAC over ±max_speed
            [bits] (velocity orders are integers, §2.3).
        damper_stiffness: stiffness k of the elastic damper in series [N/m].
    """

    stroke: tuple[float, float] = param((0.35, 0.60), unit="m", gt=0.0)
    max_speed: float = param(0.02, unit="m/s", gt=0.0)
    max_force: float = param(1500.0, unit="N", gt=0.0)
    stall_fraction: float = param(0.97, gt=0.0, le=1.0)
    sensor_range: float = param(300.0, unit="N", gt=0.0)
    force_bits: int = param(12, ge=4, le=24)
    length_bits: int = param(12, ge=4, le=24)
    velocity_bits: int = param(12, ge=2, le=32)
    damper_stiffness: float = param(8.0e4, unit="N/m", gt=0.0)

    def check(self) -> None:
        lo, hi = self.stroke
        if not lo < hi:
            raise ConfigurationError(f"must satisfy min < max, got {self.stroke!r} m",
                                     key="stroke")
        travel = 2.0 * self.max_damper_deflection
        if hi - lo <= travel:
            raise ConfigurationError(
                f"the stroke [{lo:.6g}, {hi:.6g}] m is shorter than the damper travel "
                f"{travel:.6g} m (±max_force / damper_stiffness)", key="stroke")

    # -- derived quantities ----------------------------------------------------------

    @property
    def max_damper_deflection(self) -> float:
        """The damper's deflection at the jack's force limit, max_force/k [m]."""
        return self.max_force / self.damper_stiffness

    @property
    def force_count(self) -> float:
        """Force of one ADC count [N]: 2·range/2^bits (0.146 N on the main gauche,
        the report's "about 0.15 N")."""
        return 2.0 * self.sensor_range / 2 ** self.force_bits

    @property
    def force_count_range(self) -> tuple[int, int]:
        """The lowest and highest force counts (a bipolar ADC)."""
        half = 2 ** (self.force_bits - 1)
        return -half, half - 1

    @property
    def length_count(self) -> float:
        """Leg length of one potentiometer count [m]: stroke/(2^bits − 1)
        (61 µm on the main gauche)."""
        return (self.stroke[1] - self.stroke[0]) / (2 ** self.length_bits - 1)

    @property
    def length_count_max(self) -> int:
        """The highest potentiometer count (the stroke's end; 0 is its start)."""
        return 2 ** self.length_bits - 1

    @property
    def velocity_unit(self) -> float:
        """Speed of one integer unit of a velocity order [m/s]:
        max_speed/(2^(bits−1) − 1) (9.8 µm/s on the main gauche)."""
        return self.max_speed / self.velocity_count_max

    @property
    def velocity_count_max(self) -> int:
        """The largest velocity order, in units (±)."""
        return 2 ** (self.velocity_bits - 1) - 1

    # -- conversions, shared by the emulator and the robot link ----------------------

    def length_counts(self, rho: Any) -> np.ndarray:
        """Potentiometer counts (int64) of leg lengths ``rho`` [m]:
        rint((ρ − ρ_min)/length_count), clipped to [0, length_count_max].

        The one conversion of lengths to counts: the emulator's potentiometers
        (:class:`~gauche_pin.hardware.sensors.LengthSensors`) and the position
        orders, which the robot controller servoes on its own counts (the
        emulator's order pipeline with ``quantize_lengths``, and the wire
        protocol, where position orders are counts).

        Raises:
            NonFiniteError: a NaN or infinite length.
        """
        r = np.asarray(rho, dtype=float)
        if not np.isfinite(r).all():
            raise NonFiniteError("rho", rho)
        x = (r - self.stroke[0]) / self.length_count
        return np.clip(np.rint(x), 0, self.length_count_max).astype(np.int64)

    def lengths_from_counts(self, counts: Any) -> np.ndarray:
        """Leg lengths [m] of potentiometer counts: ρ_min + counts·length_count."""
        return self.stroke[0] + np.asarray(counts) * self.length_count

    def velocity_units(self, rho_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(integer units, saturated mask) of leg speeds [m/s] for the velocity
        DAC: clipped to ±max_speed, then rounded to the nearest unit.

        Raises:
            NonFiniteError: a NaN or infinite speed.
        """
        if not np.isfinite(rho_dot).all():
            raise NonFiniteError("rho_dot", rho_dot)
        vmax = self.max_speed
        saturated = np.abs(rho_dot) > vmax
        limit = self.velocity_count_max
        units = np.clip(np.rint(np.clip(rho_dot, -vmax, vmax) / self.velocity_unit),
                        -limit, limit).astype(np.int64)
        return units, saturated

    def velocity_from_units(self, units: Any) -> np.ndarray:
        """Leg speeds [m/s] of velocity DAC units."""
        return np.asarray(units) * self.velocity_unit

    def replace(self, **changes: Any) -> LegSpec:
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)


MAIN_GAUCHE_LEGS = LegSpec()
"""The main gauche's legs (RR-1003 §2.3, §4.2; the stroke is an assumption)."""
