"""Statistics of a contour-following run (RR-1003 §2.5.1, Figs 2.17-2.26).

Pure functions of a :class:`~gauche_pin.tasks.log.RunLog`: the force's
mean and standard deviation over all points and over the contact points
only, the share of the traced contour's *length* followed with the force in
a band (§2.5.1.1: "comptabiliser les segments du contour où la force est
sensiblement correcte"), the mean contact force's excess over the
set-point, and the contour filtered along its arc length (Fig. 2.18).

Conventions:

* **Contact** is ``force ≥ contact_threshold`` [N] (the report's "points
  where contact was not lost"); a NaN force is never contact.
* **Length attribution.** The traced contour is the polyline of ``(u, v)``
  over all samples. Each segment between successive samples gives half its
  length to each end sample, so sample i carries the length
  ``w_i = (ℓ_{i−1,i} + ℓ_{i,i+1}) / 2`` [m] and the share in a band is
  ``Σ w_i [lo ≤ F_i ≤ hi] / Σ w_i``. Dense samples (the search at corners)
  then weigh by the contour they cover, not by their number (§2.5.1.1:
  "sur les enregistrements de force brute on va mettre plus en évidence les
  points problématiques"). A sample with a NaN force is in no band.
* **Standard deviations** are population ones (ddof = 0), in N. The report
  prints them in "N²"; :meth:`ContourStats.as_dict` adds the variances
  [N²] to compare in case the report meant those.
* **Contact losses** are the transitions from a contact sample to a
  non-contact one.
* **Held readings.** A sample whose force estimate used a held leg force
  (the log's ``held`` column non-zero: a saturated count or a rejected
  glitch, which the controller replaces by that leg's last good force,
  :class:`~gauche_pin.control.estimation.GlitchFilter`) is not a
  measurement: it is left out of every force statistic (the means, the
  standard deviations, the contact count, the losses, which are counted
  along the measured samples, and both sides of the band shares, whose
  denominator is then the length the measured samples carry), and counted
  in ``n_held`` (``n_saturated`` of them with a saturated count). Its
  ``(u, v)`` still counts in the contour length: the pose comes from the
  lengths. A log without the ``held`` column (an older run) has every
  sample measured.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..._checks import as_array, as_positive, as_scalar
from ...errors import ConfigurationError, InputShapeError, NonFiniteError
from ..log import RunLog

__all__ = [
    "BandShare",
    "ContourStats",
    "contact_mask",
    "contour_stats",
    "filtered_contour",
    "length_weights",
    "measured_mask",
    "smooth_along_arc",
]

REPORT_BANDS: tuple[tuple[float, float], ...] = ((2.5, 7.5), (4.5, 5.5))
"""The force bands of §2.5.1.1 [N]: "roughly right" and "right"."""

LENGTH_STEP = 5e-4
"""Default spacing [m] of the polyline through which a trace's length is
measured, above its jitter (see :func:`contour_stats`)."""


@dataclasses.dataclass(frozen=True)
class BandShare:
    """The part of the contour followed with the force in [low, high].

    Attributes:
        low, high: the band [N], bounds included.
        length: contour length attributed to in-band samples [m].
        percent: that length over the whole contour length [%].
    """

    low: float
    high: float
    length: float
    percent: float


@dataclasses.dataclass(frozen=True)
class ContourStats:
    """The statistics of §2.5.1 for one run.

    Attributes:
        n_points: samples in the log.
        n_contact: measured samples with ``force ≥ contact_threshold``.
        n_losses: contact losses (a measured contact sample followed by a
            measured non-contact one).
        length: arc length of the traced contour ``(u, v)`` [m].
        setpoint: force set-point F_d [N].
        contact_threshold: the contact threshold [N].
        mean_force, std_force: over all measured samples with a finite
            force [N] (NaN without any).
        mean_contact_force, std_contact_force: over the measured contact
            samples [N] (NaN without contact).
        excess_percent: ``(mean_contact_force − F_d) / F_d · 100`` [%]
            (§2.5.1.1: 72 % on the serial link, 33 % on shared memory).
        bands: the share of the length in each force band.
        n_held: samples left out of the force statistics because a leg's
            force was held (see the module docstring).
        n_saturated: those of them with a saturated force count.
    """

    n_points: int
    n_contact: int
    n_losses: int
    length: float
    setpoint: float
    contact_threshold: float
    mean_force: float
    std_force: float
    mean_contact_force: float
    std_contact_force: float
    excess_percent: float
    bands: tuple[BandShare, ...]
    n_held: int = 0
    n_saturated: int = 0

    def band_percent(self, low: float, high: float) -> float:
        """The percentage of length in the band [low, high] [N] (one of :attr:`bands`).

        Raises:
            ConfigurationError: no such band was computed.
        """
        for b in self.bands:
            if math.isclose(b.low, low) and math.isclose(b.high, high):
                return b.percent
        have = ", ".join(f"{b.low:g}-{b.high:g} N" for b in self.bands)
        raise ConfigurationError(f"band {low:g}-{high:g} N was not computed; have {have}",
                                 key="bands")

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready values for ``stats.json`` (units in the keys, NaN as None)."""
        return {
            "n_points": self.n_points,
            "n_contact": self.n_contact,
            "n_losses": self.n_losses,
            "n_held": self.n_held,
            "n_saturated": self.n_saturated,
            "contour_length_m": _json(self.length),
            "force_setpoint_N": _json(self.setpoint),
            "contact_threshold_N": _json(self.contact_threshold),
            "mean_force_N": _json(self.mean_force),
            "std_force_N": _json(self.std_force),
            "variance_force_N2": _json(self.std_force**2),
            "mean_contact_force_N": _json(self.mean_contact_force),
            "std_contact_force_N": _json(self.std_contact_force),
            "variance_contact_force_N2": _json(self.std_contact_force**2),
            "contact_force_excess_percent": _json(self.excess_percent),
            "bands": [{"low_N": b.low, "high_N": b.high, "length_m": _json(b.length),
                       "percent": _json(b.percent)} for b in self.bands],
        }


def contour_stats(log: RunLog, setpoint: float | None = None,
                  contact_threshold: float | None = None,
                  bands: Sequence[tuple[float, float]] = REPORT_BANDS,
                  step: float | None = LENGTH_STEP) -> ContourStats:
    """The §2.5.1 statistics of a contour run (columns ``u``, ``v``, ``force``).

    Args:
        log: the run; at least 2 rows, finite ``u``, ``v`` [m].
        setpoint: F_d [N] (> 0); default the metadata ``force_setpoint``.
        contact_threshold: [N] (≥ 0); default the metadata ``contact_threshold``.
        bands: (low, high) force bands [N], low < high.
        step: the length is measured along a polyline through samples at
            least ``step`` [m] apart (:func:`robust_length_weights`); None
            measures the raw samples (half of each adjacent segment per
            sample). The estimated contour jitters by about 0.1 mm (the
            potentiometers' 61 µm counts, amplified laterally), which the raw
            sample-to-sample lengths add up: on the shared-memory link they
            triple the contour length. The forces stay per sample.

    Raises:
        InputShapeError: fewer than 2 rows.
        ConfigurationError: a missing column, a missing or invalid set-point,
            threshold or band.
        NonFiniteError: non-finite ``u``/``v``, or no finite force at all.
    """
    points = _trace(log)
    force = _forces(log)
    measured = measured_mask(log)
    fd = _metadata_value(log, "force_setpoint", setpoint, strictly_positive=True)
    threshold = _metadata_value(log, "contact_threshold", contact_threshold)
    if step is None:
        w = length_weights(points)
    else:
        w = robust_length_weights(points, as_positive(step, "step", "m"))
    total = float(w.sum())
    counted = float(w[measured].sum())  # the length the measured samples carry
    shares = []
    for lo, hi in bands:
        if not float(lo) < float(hi):
            raise ConfigurationError(f"force band ({lo:g}, {hi:g}) N: low must be below high",
                                     key="bands")
        in_band = (force >= lo) & (force <= hi) & measured  # NaN compares False
        length = float(w[in_band].sum())
        shares.append(BandShare(float(lo), float(hi), length,
                                100.0 * length / counted if counted > 0.0 else math.nan))
    f = force[measured]
    finite = f[np.isfinite(f)]
    contact = f >= threshold
    fc = f[contact]
    mean_c = float(fc.mean()) if fc.size else math.nan
    saturated = _leg_flags(log, "saturated")
    return ContourStats(
        n_points=len(force),
        n_contact=int(contact.sum()),
        n_losses=int((contact[:-1] & ~contact[1:]).sum()),
        length=total,
        setpoint=fd,
        contact_threshold=threshold,
        mean_force=float(finite.mean()) if finite.size else math.nan,
        std_force=float(finite.std()) if finite.size else math.nan,
        mean_contact_force=mean_c,
        std_contact_force=float(fc.std()) if fc.size else math.nan,
        excess_percent=100.0 * (mean_c - fd) / fd,
        bands=tuple(shares),
        n_held=int((~measured).sum()),
        n_saturated=int((saturated & ~measured).sum()),
    )


def measured_mask(log: RunLog) -> np.ndarray:
    """(n,) bool: the samples whose force is a measurement, no leg's force
    held by the controller (the log's ``held`` column is 0; every sample of
    a log without it). See the module docstring."""
    return ~_leg_flags(log, "held")


def _leg_flags(log: RunLog, name: str) -> np.ndarray:
    """(n,) bool: the samples whose leg bitmask column ``name`` is non-zero
    (none when the log has no such column)."""
    if name not in log:
        return np.zeros(len(log), dtype=bool)
    return np.asarray(log[name] != 0.0)


def contact_mask(log: RunLog, contact_threshold: float | None = None) -> np.ndarray:
    """(n,) bool: the samples with ``force ≥ contact_threshold`` [N] (default
    the metadata's ``contact_threshold``), held or not: the contour's points
    (their pose is measured); the force statistics keep the measured ones
    (:func:`measured_mask`)."""
    threshold = _metadata_value(log, "contact_threshold", contact_threshold)
    return np.asarray(_forces(log) >= threshold)


def length_weights(points: Any) -> np.ndarray:
    """(n,) contour length carried by each sample of a polyline [m]: half of
    each adjacent segment (the module's length attribution)."""
    P = as_array(points, "points", (None, 2))
    seg = np.hypot(*np.diff(P, axis=0).T)
    w = np.zeros(len(P))
    w[:-1] += 0.5 * seg
    w[1:] += 0.5 * seg
    return w


def robust_length_weights(points: Any, step: float) -> np.ndarray:
    """(n,) contour length carried by each sample [m], measured through the
    trace's jitter.

    The trace is first smoothed along its arc over 2·``step``
    (:func:`smooth_along_arc`), then a polyline is drawn through the samples
    at least ``step`` [m] apart (each kept when it is ``step`` from the
    previous kept one), the length of each of its segments shared equally by
    the samples it spans. Measured on a 50 mm line sampled every 6 µm: white
    jitter of 0.1 mm, quantised jitter of one 0.1 mm level, and an emulated
    shared-memory run all come within 2 % of the length, where the
    sample-to-sample lengths give 3 to 18 times it. Corners are cut by about
    0.2·step each.
    """
    P = smooth_along_arc(as_array(points, "points", (None, 2)), 2.0 * step)
    w = np.zeros(len(P))
    anchor = 0
    ax, ay = P[0].tolist() if len(P) else (0.0, 0.0)
    for i, (x, y) in enumerate(P.tolist()):
        d = math.hypot(x - ax, y - ay)
        if d >= step or (i == len(P) - 1 and i > anchor):
            w[anchor + 1:i + 1] = d / (i - anchor)
            anchor, ax, ay = i, x, y
    return w


def smooth_along_arc(points: Any, window: float) -> np.ndarray:
    """Moving average of a polyline over a fixed arc length (Fig. 2.18).

    Each output point is the mean of the *piecewise-linear* curve over the
    arc ``[s_i − h, s_i + h]`` with ``h = window / 2`` (an integral over arc
    length, so clusters of samples do not weigh more). Near the ends the
    window shrinks symmetrically, so the end points are kept. A straight
    line is left unchanged; a corner is rounded over about ``h`` on each
    side.

    Args:
        points: (n, 2) ordered points [m].
        window: the averaging arc length [m], > 0.

    Returns:
        (n, 2) smoothed points [m].
    """
    P = as_array(points, "points", (None, 2))
    h = 0.5 * as_positive(window, "window", "m")
    if len(P) < 3:
        return P.copy()
    ds = np.hypot(*np.diff(P, axis=0).T)
    s = np.concatenate(([0.0], np.cumsum(ds)))
    integral = np.vstack(([0.0, 0.0], np.cumsum(0.5 * (P[1:] + P[:-1]) * ds[:, None], axis=0)))
    half = np.minimum(h, np.minimum(s, s[-1] - s))
    a, b = s - half, s + half

    def integral_at(q: np.ndarray) -> np.ndarray:  # ∫_0^q P(s) ds, P linear per segment
        k = np.clip(np.searchsorted(s, q, side="right") - 1, 0, len(s) - 2)
        span = s[k + 1] - s[k]
        frac = np.divide(q - s[k], span, out=np.zeros_like(q), where=span > 0.0)
        Pq = P[k] + frac[:, None] * (P[k + 1] - P[k])
        return np.asarray(integral[k] + 0.5 * (q - s[k])[:, None] * (P[k] + Pq))

    width = b - a
    out = P.copy()
    ok = width > 0.0
    out[ok] = (integral_at(b[ok]) - integral_at(a[ok])) / width[ok, None]
    return out


def filtered_contour(log: RunLog, window: float = 1e-3,
                     contact_threshold: float | None = None) -> np.ndarray:
    """The filtered contour of Fig. 2.18: the contact points ``(u, v)`` only,
    in their order, smoothed by :func:`smooth_along_arc` over ``window`` [m].

    Returns:
        (m, 2) points [m], m the number of contact samples.

    Raises:
        ConfigurationError: fewer than 2 contact samples, or as :func:`contour_stats`.
    """
    points = _trace(log)[contact_mask(log, contact_threshold)]
    if len(points) < 2:
        raise ConfigurationError(f"{len(points)} contact samples; the filtered contour needs "
                                 "at least 2", key="contact_threshold")
    return smooth_along_arc(points, window)


# ------------------------------------------------------------------ helpers
def _trace(log: RunLog) -> np.ndarray:
    if len(log) < 2:
        raise InputShapeError("log", (len(log),), "(N ≥ 2,) rows")
    P = log.stack("u", "v")
    bad = ~np.isfinite(P).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise NonFiniteError("log columns 'u', 'v'", f"row {i} = {P[i].tolist()}")
    return P


def _forces(log: RunLog) -> np.ndarray:
    if len(log) < 1:
        raise InputShapeError("log", (0,), "(N ≥ 1,) rows")
    force = log["force"]
    if not np.isfinite(force).any():
        raise NonFiniteError("log column 'force'", f"no finite value in {len(force)} rows")
    return force


def _metadata_value(log: RunLog, key: str, value: float | None, *,
                    strictly_positive: bool = False) -> float:
    source = "argument"
    if value is None:
        if key not in log.metadata:
            raise ConfigurationError(f"no {key} [N]: pass it or set it in the run's metadata",
                                     source="run metadata", key=key)
        value, source = log.metadata[key], "run metadata"
    x = as_scalar(value, key)
    if x < 0.0 or (strictly_positive and x == 0.0):
        limit = "> 0" if strictly_positive else "≥ 0"
        raise ConfigurationError(f"{key} = {x:g} N must be {limit}", source=source, key=key)
    return x


def _json(x: float) -> float | None:
    return None if math.isnan(x) else float(x)
