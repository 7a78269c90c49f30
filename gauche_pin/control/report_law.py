"""The report's own law, literally: ρ̇ = J⁻¹·(V_n + V_t), no QP (RR-1003 Fig. 2.1).

:class:`ReportLawController` is the baseline every claim of the QP
controller (:class:`~gauche_pin.control.HybridForceController`) is measured
against. It runs the same cycle, term by term with Fig. 2.1: the pose by
forward kinematics of the lengths, F = J⁻ᵗ·f, the weight and the friction
corrections ("module de correction de force"), the proportional force
regulator on the normal V_n = c_p(F_d − ‖F_c‖)·F_c/‖F_c‖ saturated at V_d,
the motion along the tangent V_t = √(V_d² − V_n²)·T_t, the search, the
lost-contact recovery hook (the tasks' Figs 2.13-2.14) and the line-fit hook.
Its last step is the report's, not a QP: the leg speeds are the inverse
Jacobian times the Cartesian command,

    ρ̇ = J⁻¹·t*,   t* = (V_n + V_t, ω_hold)

where ω_hold (and, for planar tasks, the height hold) are the same holds as
the QP controller's, with ``orientation_gain`` and ``height_gain``; the
report's figure has neither, and ``controllers/report_law.toml`` sets both
to zero: the literal law.

**Where the QP and the law differ.** When no limit binds, the QP's solution
is exactly J⁻¹·t* (see :mod:`gauche_pin.control.leg_qp`), so both give the
same leg speeds (a test holds them to 1e-12). When a limit would be crossed
the QP bends the motion as little as its metric allows; the law has no such
step, and the one safety net it gets here is the jacks' own: the whole
order is **scaled down uniformly** (its direction kept) into the box of the
jacks' 2 cm/s, the strokes and the predicted leg forces
(:meth:`~gauche_pin.control.leg_qp.LegSpeedQP.box`), so that the hardware's
limits are never exceeded whatever the law asks. The scale is reported in
:attr:`Diagnostics.qp_status` (``"report_law"``, or ``"report_law scaled
0.73"``), and a box that excludes zero speed (a leg pushed beyond a limit it
cannot retreat from) is a safe stop.

Glitch rejection stays a parameter (the report's law has no filter:
``glitch_rejection = false`` in the shipped file); a saturated count is
never a force, with or without it (§2.4.1).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pinocchio as pin

from ..geometry import Geometry
from ..hardware.interface import Reading
from .command import Command, Diagnostics, Status
from .cycle import ZERO3
from .hybrid import HybridForceController, HybridForceParams

__all__ = ["ReportLawController", "ReportLawParams", "uniform_scale"]


@dataclasses.dataclass(frozen=True)
class ReportLawParams(HybridForceParams):
    """Parameters of :class:`ReportLawController`: the keys of
    :class:`HybridForceParams` (F_d, c_p, V_d, thresholds, μ̂, the holds'
    gains, the search, glitch rejection, the limits of the safety scaling).
    The ``solver`` key is not used: there is no QP."""


def uniform_scale(x: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """The largest s in [0, 1] with lower ≤ s·x ≤ upper, for a box that holds
    zero (lower ≤ 0 ≤ upper); NaN when the box does not hold zero.

    Args:
        x: (n,) the order.
        lower, upper: (n,) the box.
    """
    if np.any(lower > 0.0) or np.any(upper < 0.0):
        return math.nan
    s = 1.0
    for xi, lo, hi in zip(x.tolist(), lower.tolist(), upper.tolist(), strict=True):
        if xi > hi:
            s = min(s, hi / xi)
        elif xi < lo:
            s = min(s, lo / xi)
    return s if s > 0.0 else 0.0  # never -0.0 (0 / a negative order)


class ReportLawController(HybridForceController):
    """The report's hybrid force/position law with ρ̇ = J⁻¹·(V_n + V_t) (Fig. 2.1).

    Args:
        geometry: the platform (default the main gauche).
        params: :class:`ReportLawParams` (the period and latency are the
            robot's link's: build it with :meth:`for_robot`, or give them).

    The hooks (:attr:`on_lost_contact`, :attr:`contact_direction`), the
    modes and the statuses are those of :class:`HybridForceController`;
    only the last step differs (see the module docstring).
    """

    kind = "report_law"
    Params = ReportLawParams
    params: ReportLawParams

    def __init__(self, geometry: Geometry | None = None,
                 params: ReportLawParams | None = None) -> None:
        super().__init__(geometry, ReportLawParams() if params is None else params)

    def command(self, reading: Reading, pose: pin.SE3, forces: np.ndarray, twist: np.ndarray,
                wrench: np.ndarray, force: np.ndarray, glitches: np.ndarray, t0: float,
                v_normal: np.ndarray = ZERO3, v_tangent: np.ndarray = ZERO3) -> Command:
        """ρ̇ = J⁻¹·``twist``, scaled down uniformly into the jacks' box."""
        rho_dot = self.pose_estimator.jinv @ twist
        lower, upper = self.qp.box(reading.leg_lengths, forces, self.pending())
        s = uniform_scale(rho_dot, lower, upper)
        if math.isnan(s):
            return self.stop(Status.SAFE_STOP, reading, pose, t0,
                             "a leg is beyond a limit it cannot retreat from", glitches, wrench,
                             force)
        status = "report_law"
        if s < 1.0:
            rho_dot *= s
            status = f"report_law scaled {s:.3g}"
        # The box exactly (a scale's rounding never beyond).
        np.clip(rho_dot, lower, upper, out=rho_dot)
        if self.params.limits.pending_orders:
            self._sent(rho_dot)
        diag = Diagnostics(reading.t, pose, wrench, force, v_normal, v_tangent, twist, self.mode,
                           status, 0.0, time.perf_counter() - t0, glitches,
                           saturated=reading.force_saturated)
        return Command(rho_dot, Status.OK, diag)
