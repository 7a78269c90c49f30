"""State estimation of a force controller (RR-1003 §2.2, Fig. 2.1).

From one :class:`~gauche_pin.hardware.Reading`:

1. the pose X by forward kinematics of the measured lengths, warm-started
   from the previous cycle (:class:`PoseEstimator`);
2. the wrench F = J⁻ᵗ f of the measured leg forces;
3. minus the weight of the moving mass M at its centre of gravity G, whose
   values come from the calibration (§2.4.2) (:func:`weight_wrench`);
4. the force "corrected by an estimate of the friction force" (§2.2): the
   measured force leans by atan μ from the normal, against the motion, so
   the normal direction is recovered by removing the friction share along
   the last tangential motion (:func:`remove_friction`).

Saturated force counts are never used as forces, and optionally glitches
are rejected by comparing successive readings, the report's remedy for its
5 % of bad force readings (§2.4.1, :class:`GlitchFilter`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from .._checks import split_pose
from ..errors import GauchePinError
from ..geometry import Geometry
from ..kinematics import forward_kinematics
from ..kinematics._kernels import jinv_at
from ..kinematics.forward import warm_pose

__all__ = ["GRAVITY", "GlitchFilter", "PoseEstimator", "remove_friction", "weight_wrench"]

GRAVITY = 9.81  # [m/s²]

_I6 = np.eye(6)
_dgesv = lapack.dgesv
_NONE_REJECTED = np.zeros(6, dtype=bool)
_NONE_REJECTED.flags.writeable = False
_NO_FLAGS = _NONE_REJECTED.tobytes()


class PoseEstimator:
    """Forward kinematics of the measured lengths, warm-started.

    Each update starts from the last estimate moved by one Newton step made
    of the last cycle's own quantities, ΔX = J·(ρ − ρ_last) (J = J⁻¹⁻¹ at the
    last pose, whose lengths were ρ_last), which is already within the
    threshold at contour-following speeds; the Newton iterations of the
    kinematic-matrix method then only check it. When that fast path fails (a
    jump of the lengths, a glitch) the whole strategy of
    :func:`~gauche_pin.kinematics.forward_kinematics` is tried from the last
    estimate before the update gives up.

    Attributes:
        pose: the last estimate.
        jinv: (6, 6) inverse Jacobian at ``pose`` (world axes at C), computed
            with it from the same leg vectors.
        jacobian: (6, 6) its inverse J, leg speeds ↦ twist (v_C, ω).
        failures: updates that found no pose.

    Args:
        geometry: the platform.
        tol: FK threshold on the leg lengths [m]; the potentiometers resolve
            about 61 µm, so 1e-9 m is far below the measurement noise.
    """

    def __init__(self, geometry: Geometry, tol: float = 1e-9) -> None:
        self.geometry = geometry
        self.tol = tol
        self._stroke = geometry.stroke
        self.jinv = np.empty((6, 6))
        self.jacobian = np.empty((6, 6))
        self.failures = 0
        self.reset()

    def reset(self, pose: Any = None) -> None:
        """Restart from ``pose`` (an SE3 or (x, y, z, ψ, θ, φ); default nominal)."""
        if pose is None:
            self.pose = self.geometry.nominal_pose
        else:
            p, R = split_pose(pose)
            self.pose = pin.SE3(R, p)
        self._set_jacobians(jinv_at(self.geometry, self.pose.homogeneous)[0])
        self._lengths: np.ndarray | None = None
        self._values: list[float] = []

    def _set_jacobians(self, jinv: np.ndarray) -> bool:
        if jinv is not self.jinv:
            self.jinv[:] = jinv
        _, _, J, info = _dgesv(self.jinv, _I6)
        if info != 0:
            return False
        self.jacobian[:] = J
        return True

    def update(self, leg_lengths: np.ndarray) -> pin.SE3 | None:
        """The pose for these lengths [m], or None when FK fails or the pose
        is singular (the previous estimate is kept as the next guess)."""
        last = self.pose
        rho = leg_lengths
        lo, hi = self._stroke
        pose = None
        if type(rho) is np.ndarray and rho.dtype == np.float64 and rho.shape == (6,):
            values = rho.tolist()
            if lo <= min(values) and max(values) <= hi:  # NaN fails too
                if values == self._values:
                    # The quantised lengths often repeat (87 % of the cycles on
                    # the shared-memory link): the same lengths, the same pose.
                    return last
                guess = last
                if self._lengths is not None:
                    step = self.jacobian @ (rho - self._lengths)
                    H = last.homogeneous
                    guess = pin.SE3(pin.exp3(step[3:]) @ H[:3, :3], H[:3, 3] + step[:3])
                pose = warm_pose(self.geometry, rho, guess, self.tol, self.jinv)
        if pose is None:
            try:
                pose = forward_kinematics(self.geometry, rho, last, tol=self.tol).pose
            except GauchePinError:
                self.failures += 1
                return None
            self.jinv[:] = jinv_at(self.geometry, pose.homogeneous)[0]
        if not self._set_jacobians(self.jinv):
            self.failures += 1
            return None
        self.pose = pose
        self._lengths = np.array(rho, dtype=float)
        self._values = self._lengths.tolist()
        return pose


class GlitchFilter:
    """Hold force readings that are not measurements: saturated counts and
    glitches (§2.4.1).

    **Saturation.** A count at an ADC limit (``Reading.force_saturated``)
    says only that the force is beyond the sensor's range, or that the
    reading failed: the report's sensors read ±30 daN (§2.3) and the
    emulator's ``saturation_rate`` draws such a value on one sensor of a
    reading. It is never used as a force: that leg keeps its last good force
    for this reading, and the reading counts neither as the start nor as the
    confirmation of a change. A leg saturated on ``persist`` successive fresh
    readings (a load beyond the range, not a bad reading: the convention of
    the robot's own move guard), or saturated with no good value yet, is
    :attr:`unknown`: its force is not known and the controller stops
    (:attr:`~gauche_pin.control.command.Status.FORCE_SATURATED`). This holds
    whatever ``threshold``.

    **Glitches** (with a ``threshold``). The report finds that about 5 % of
    readings are off by 20-30 counts and advises "two successive readings
    checked for consistency". Each reading is checked against the last
    accepted one: a leg whose count jumps by more than ``threshold`` counts
    keeps its last accepted force for this reading, unless the jump persists
    over ``persist`` successive unsaturated readings (a real change of force,
    e.g. a first contact), which is then accepted.

    A reading seen again (the same sample time ``t`` and forces: the link had
    no newer one) gives the same answer and counts once; the same sample
    converted with a new calibration table is a new reading.

    Args:
        threshold: largest consistent change between two readings [counts];
            None holds the saturated readings only (no consistency check).
        persist: readings after which a change is believed, and after which a
            saturation is a load.

    Attributes:
        unknown: (6,) legs whose force was unknown on the last reading.
        held: (6,) legs held on the last reading (saturated or rejected).
        saturated_count: (6,) saturated readings held so far, per leg.
        rejected_count: (6,) glitches rejected so far, per leg (saturated
            readings not included).
    """

    def __init__(self, threshold: int | None = 20, persist: int = 2) -> None:
        self.threshold = threshold
        self.persist = persist
        self.reset()

    def reset(self) -> None:
        """Forget the readings and the counts."""
        self.counts: np.ndarray | None = None
        self.forces: np.ndarray | None = None
        self.pending = np.zeros(6, dtype=int)
        self._saturated_run = np.zeros(6, dtype=int)
        self._valid = np.zeros(6, dtype=bool)
        self._quiet = True  # nothing pending, no saturation running
        self.unknown = _NONE_REJECTED
        self.held = _NONE_REJECTED
        self.saturated_count = np.zeros(6, dtype=int)
        self.rejected_count = np.zeros(6, dtype=int)
        self._t = math.nan
        self._raw = b""
        self._out: tuple[np.ndarray, np.ndarray] = (np.zeros(6), _NONE_REJECTED)

    @property
    def unknown_any(self) -> bool:
        """Whether a leg's force was unknown on the last reading."""
        return self.unknown is not _NONE_REJECTED

    def filter(self, forces: np.ndarray, counts: np.ndarray, saturated: np.ndarray,
               t: float = math.nan) -> tuple[np.ndarray, np.ndarray]:
        """(forces to use [N], legs held this reading: saturated or rejected).

        Args:
            forces: (6,) the reading's leg forces [N].
            counts: (6,) their ADC counts.
            saturated: (6,) bool, the counts at an ADC limit.
            t: the reading's sample time [s] (NaN: every call is a new reading).
        """
        raw = forces.tobytes()
        if t == self._t and raw == self._raw:  # the same reading again (NaN ≠ NaN)
            return self._out
        self._t, self._raw = t, raw
        # The usual reading: nothing saturated (a bytes comparison costs a
        # tenth of ndarray.any() on six flags) and, with a threshold, every
        # count within it of the last accepted one.
        if self._quiet and self.counts is not None and saturated.tobytes() == _NO_FLAGS:
            threshold = self.threshold
            if threshold is None:
                accept = True
            else:
                d = (counts - self.counts).tolist()
                accept = max(d) <= threshold and min(d) >= -threshold
            if accept:
                self.counts, self.forces = counts.copy(), forces.copy()
                self._out = out = (forces, _NONE_REJECTED)
                self.unknown = self.held = _NONE_REJECTED
                return out
        self._out = out = self._slow(forces, counts, saturated)
        return out

    def _slow(self, forces: np.ndarray, counts: np.ndarray, saturated: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        sat = np.asarray(saturated, dtype=bool)
        if self.counts is None or self.forces is None:  # the first reading
            self.counts = np.array(counts, dtype=np.int64)
            self.forces = np.where(sat, math.nan, forces)
            self._valid = ~sat
        valid = self._valid
        if self.threshold is None:
            jump = np.zeros(6, dtype=bool)
        else:
            jump = (np.abs(counts - self.counts) > self.threshold) & valid & ~sat
        self.pending = np.where(jump, self.pending + 1, 0)
        rejected = jump & (self.pending < self.persist)
        accept = ~sat & ~rejected
        out = np.where(accept, forces, self.forces)
        self.counts = np.where(accept, counts, self.counts)
        self.forces = out.copy()
        self.pending = np.where(accept, 0, self.pending)
        self._saturated_run = np.where(sat, self._saturated_run + 1, 0)
        unknown = sat & (~valid | (self._saturated_run >= self.persist))
        self._valid = valid | accept
        self.saturated_count += sat
        self.rejected_count += rejected
        held = sat | rejected
        self._quiet = not (self.pending.any() or self._saturated_run.any())
        self.unknown = unknown if unknown.any() else _NONE_REJECTED
        self.held = held if held.any() else _NONE_REJECTED
        return out, self.held


def weight_wrench(pose: pin.SE3, mass: float, com: np.ndarray) -> np.ndarray:
    """Weight of ``mass`` [kg] at ``com`` (platform frame) [m] as a wrench at
    C in world axes, (F [N], M [N·m])."""
    (r00, r01, r02, _), (r10, r11, r12, _), _, _ = pose.homogeneous.tolist()
    cx, cy, cz = (float(c) for c in com)
    mg = -mass * GRAVITY
    # (R·c) × (0, 0, m·g)
    return np.array((0.0, 0.0, mg, (r10 * cx + r11 * cy + r12 * cz) * mg,
                     -(r00 * cx + r01 * cy + r02 * cz) * mg, 0.0))


def remove_friction(force: np.ndarray, tangent: np.ndarray | None, mu: float) -> np.ndarray:
    """The normal part of a measured contact force, given the direction of
    the last tangential motion and a friction estimate μ (§2.2).

    While sliding, the force F the robot exerts on the environment is
    N + μ‖N‖·t̂ (t̂ the unit direction of motion), so ‖N‖ = ‖F‖/√(1 + μ²)
    and N = F − μ‖N‖·t̂.
    """
    if tangent is None or mu <= 0.0:
        return force
    magnitude = math.sqrt(float(force @ force))
    return force - (mu * magnitude / math.sqrt(1.0 + mu * mu)) * tangent
