"""Every checkable number of RR-1003 §2.4.3, §2.4.4, §4.2-4.4 and §5.4,
recomputed, compared, and written up (``gauche-pin reproduce``).

:func:`checks` recomputes each number the report prints in those sections
on the reconciled main gauche geometry (docs/conventions.md: A1/A6 at
(±9.758, 9.098) cm, platform joints 3.57 cm below C, nominal z = 50.99 cm)
and returns it beside the report's value as a :class:`Check`, with the
relative difference and the tolerance it is held to. The tolerance follows
the report's own precision: 0.1 % for the numbers it prints to four or more
digits, the last printed digit for the short ones, and about 10 % where it
says "about". :func:`write_report` writes them as ``reproduction.md`` with
the report's atlas figures re-drawn beside it.

All values are shown in the report's units (cm, N, N/cm, N·cm/rad, cm/s,
rad/s); the library itself computes in SI.

**The same text on every machine.** The document must come out byte for
byte the same whatever the CPU, BLAS kernel or thread count, which change
the last bits of every result:

* numbers are printed to a fixed precision, and a number that is zero up to
  rounding is not printed as its noise: below :data:`NOISE_FLOOR` (1e-10, in
  the report's units) a value prints as ``0`` and a difference as
  ``< 1e-10`` (:func:`_fmt`, :func:`_small`);
* vectors of degenerate subspaces (the three null twists of the 60°-regular
  SSM, the stiffness's equal eigenvalues) are the canonical bases of
  :mod:`.subspace`, never LAPACK's choice;
* the figures are drawn from atlas values rounded by
  :meth:`.atlas.Atlas.rounded` (see :func:`.plots.plot_atlas`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._outputs import output_file
from ..errors import ConfigurationError
from ..families import main_gauche
from ..geometry import Geometry
from ..poses import report_pose
from .atlas import atlas
from .plots import REPORT_FIGURES, plot_atlas
from .quantities import (
    REPORT_FORCE_COUNT,
    compliance,
    compliance_to_report,
    force_error,
    max_load,
    stiffness,
    stiffness_modes,
    stiffness_to_report,
)

__all__ = ["KINDS", "NOISE_FLOOR", "UNREPRODUCIBLE", "Check", "checks", "render", "summary",
           "write_report"]

KINDS = ("number", "claim", "statement", "info")
"""The kinds of :class:`Check` (see :attr:`Check.kind`)."""

_NAMES = ("x", "y", "z", "rx", "ry", "rz")

NOISE_FLOOR = 1e-10
"""A printed value of magnitude below this (in the report's units) is zero
up to rounding and prints as ``0``; a printed difference below it prints as
``< 1e-10`` (the largest rounding noise of this analysis, 5e-14 cm/rad on
a pure rotation's pitch, is far below it)."""


@dataclasses.dataclass(frozen=True)
class Check:
    """One number of the report against ours.

    Attributes:
        section: the report's section, e.g. ``"§4.3.1"``.
        item: what is compared.
        report: the report's value (its units), or None for a statement
            checked as true or false (then ``passed`` says which).
        ours: our value (the report's units).
        unit: the unit of both.
        rtol: the relative tolerance the pair is held to.
        note: how the number is obtained, or why it differs.
        passed: for a statement without a number, whether ours satisfies it.
        report_text: how the report prints it, when not a plain number.
        ours_text: how ours reads, when not a plain number.
        kind: ``"number"`` a number the report prints, held to its printed
            precision; ``"claim"`` a number the report only states loosely
            ("about 100 N", "six times"), held to that looseness;
            ``"statement"`` a fact checked true or false; ``"info"`` what
            we find beyond the report, not counted.
    """

    section: str
    item: str
    report: float | None
    ours: float
    unit: str
    rtol: float
    note: str = ""
    passed: bool | None = None
    report_text: str | None = None
    ours_text: str | None = None
    kind: str = ""

    def __post_init__(self) -> None:
        if not self.kind:
            object.__setattr__(self, "kind", "statement" if self.passed is not None
                               else "number")
        if self.kind not in KINDS:
            raise ConfigurationError(f"unknown check kind {self.kind!r}; known: "
                                     f"{', '.join(KINDS)}", key="kind")

    @property
    def rel_diff(self) -> float | None:
        """|ours − report| / |report|, or None without a report value; for a
        report value of 0, the absolute |ours| (see :attr:`absolute`)."""
        if self.report is None:
            return None
        if self.report == 0.0:
            return abs(self.ours)
        return abs(self.ours - self.report) / abs(self.report)

    @property
    def absolute(self) -> bool:
        """Whether :attr:`rel_diff` and :attr:`rtol` are absolute (report 0)."""
        return self.report == 0.0

    @property
    def ok(self) -> bool:
        """Whether ours matches the report within :attr:`rtol` (always true
        for an ``"info"`` row, which is not counted)."""
        if self.kind == "info":
            return True
        if self.passed is not None:
            return self.passed
        d = self.rel_diff
        return d is not None and math.isfinite(d) and d <= self.rtol


UNREPRODUCIBLE: tuple[tuple[str, str, str], ...] = (
    ("§2.10, Table 2.1", "localisation rounding errors (Δx, Δy, Δm)",
     "No test mass fits the table with a symmetric geometry: a mass on x = 0 gives Δx = 0 "
     "exactly, yet the table prints Δx ≠ 0. The report's simulation must have included an "
     "asymmetry it does not describe (per-sensor gains and offsets, a non-nominal pose). "
     "Only the study's orders of magnitude can be compared (about 1 kg with truncation: "
     "0.46 cm, 0.11 cm, 47 g); it lies outside the sections this report covers."),
    ("§3.2.3, timings", "forward-kinematics times on a SUN 3/60",
     "They measure a 1989 workstation; benchmarks/kinematics.py compares ours with them "
     "without trying to match them."),
    ("§4.2, Figs 4.1-4.4 shape", "\"k_xx is minimal at the nominal pose\"",
     "On the reconciled geometry K_xx has a saddle at the nominal pose over x, y = ±10 cm: "
     "it rises along x and falls slightly along y (48.0 N/cm at (0, −10) cm). The figures "
     "are drawn, the claim is not counted."),
    ("§4.3, eigenvectors", "the printed vec_p columns beyond the soft screw",
     "Degenerate eigenvalue pairs (35.05 ×2, 135166 ×2) have no unique eigenvectors; only "
     "the eigenvalues and the non-degenerate modes are compared."),
    ("§5.4.2.3-5.4.2.4, axis points", "the null twists' axis points \"in the platform frame\" "
     "(4b: (16.97, −2.465) cm; 5a: (−11.62, −2.5) and (−12.55, −21.3) cm)",
     "Our null twists equal the printed eigenvectors, yet no reading of those points "
     "reproduces them: where the axis meets the platform plane (in platform or world "
     "axes), the base plane or C's horizontal plane, the point nearest C, the halves of the "
     "eigenvector swapped. The 4b axis meets the platform plane 5e-4 cm from the platform "
     "joint (4.822, −5.481) cm."),
    ("§5.4.3.2, axis through a joint", "\"the axis passes through platform joint 3\" (first "
     "root) \"and 4\" (second)",
     "It does not: the axes of the three roots pass 0.352, 0.866 and 2.227 cm from the "
     "nearest platform joint (tests/test_singularity.py asserts these gaps)."),
)
"""(section, item, why) for what the report prints but cannot be matched."""


def _matrix_checks(section: str, name: str, ours: np.ndarray, report: np.ndarray,
                   unit: Callable[[int, int], str], note: str, small: float
                   ) -> list[Check]:
    """Term by term for the printed terms above ``small``; the rest, which
    the report prints as its rounding noise, as one bound."""
    out: list[Check] = []
    for i in range(6):
        for j in range(i, 6):
            if abs(report[i, j]) >= small:
                out.append(Check(section, f"{name}[{_NAMES[i]},{_NAMES[j]}]", float(report[i, j]),
                                 float(ours[i, j]), unit(i, j), 1e-3, note))
    tiny = np.abs(report) < small
    scale = float(np.abs(np.diag(report)).min())
    worst = float(np.abs(ours[tiny]).max())
    out.append(Check(section, f"{name}: the other terms (printed as noise below {small:g})",
                     None, worst, "", 0.0,
                     f"largest of ours, against the smallest diagonal term {scale:g}",
                     passed=worst <= small, report_text=f"< {small:g}"))
    return out


def _stiffness_unit(i: int, j: int) -> str:
    rot = (i >= 3) + (j >= 3)
    return ("N/cm", "N/rad", "N·cm/rad")[rot]


def _compliance_unit(i: int, j: int) -> str:
    rot = (i >= 3) + (j >= 3)
    return ("cm/N", "1/N", "rad/(N·cm)")[rot]


_K_NOMINAL_42 = np.array([
    [51.0841, 0.0, 0.0, 0.0, 1472.0605, 0.0087],
    [0.0, 51.0902, -0.0001, -1472.0601, -0.0, 0.0],
    [0.0, -0.0001, 4697.8256, 0.0248, 0.0, -0.0],
    [0.0, -1472.0600, 0.0250, 135150.9687, 0.0005, 0.0001],
    [1472.0605, 0.0, 0.0, 0.0013, 135144.8125, 0.6525],
    [0.0087, 0.0, -0.0, -0.0002, 0.6520, 4033.6647]])
_C_NOMINAL_42 = np.array([
    [22.82468, 0, 0, 0, -0.248617, 0],
    [0, 22.82468, 0, 0.248557, 0, 0],
    [0, 0, 0.170292, 0, 0, 0],
    [0, 0.248557, 0, 0.008627, 0, 0],
    [-0.248617, 0, 0, 0, 0.008627, 0],
    [0, 0, 0, 0, 0, 0.198331]])
_K_PSI50 = np.array([
    [117.107, 0.00116, -0.00079, -3490.18, -409.619, 0.00646],
    [0.00116, 117.112, -0.00019, 409.517, -3490.18, 0.00158],
    [-0.00079, -0.00019, 4565.78, 0.03016, 0.00571, 6980.35],
    [-3490.18, 409.517, 0.03016, 143628.0, 2.93947, -0.23123],
    [-409.619, -3490.18, 0.00571, 2.93947, 143630.0, 0.35412],
    [0.00646, 0.00158, 6980.35, -0.23123, 0.35412, 12290.3]])
_EIG_NOMINAL = (35.0456, 35.0524, 4033.67, 4697.83, 135161.0, 135167.0)
_EIG_PSI50 = (31.1083, 31.1145, 450.426, 16405.7, 143712.0, 143718.0)


def stiffness_checks(g: Geometry) -> list[Check]:
    """§4.2-4.3: the stiffness and compliance at the nominal pose and after
    ψ = 50°, term by term, and the eigenvalues."""
    nominal = g.nominal_pose
    p50 = report_pose(0.0, 0.0, float(nominal.translation[2]) * 1e2, 50.0)
    K0 = stiffness_to_report(stiffness(g, nominal))
    K50 = stiffness_to_report(stiffness(g, p50))
    C0 = compliance_to_report(compliance(g, nominal, k=100.0))
    out = _matrix_checks("§4.2", "K", K0, _K_NOMINAL_42, _stiffness_unit,
                         "K = k·Jinvᵀ·Jinv, k = 800 N/cm", 1.0)
    out += _matrix_checks("§4.2", "C", C0, _C_NOMINAL_42, _compliance_unit,
                          "C = K⁻¹ with k = 1 N/cm", 1e-3)
    # §4.3.1 prints the same matrix again with other roundings: its diagonal.
    raid = (51.0841, 51.0902, 4697.83, 135151.0, 135145.0, 4033.67)
    for i, v in enumerate(raid):
        out.append(Check("§4.3.1", f"raid[{_NAMES[i]},{_NAMES[i]}]", v, float(K0[i, i]),
                         _stiffness_unit(i, i), 1e-3, "the §4.3.1 print of K"))
    out += _eigen_checks("§4.3.1", K0, _EIG_NOMINAL, "nominal")
    out += _matrix_checks("§4.3.2", "K(ψ=50°)", K50, _K_PSI50, _stiffness_unit,
                          "ψ = 50° about z, C unmoved", 5.0)
    out += _eigen_checks("§4.3.2", K50, _EIG_PSI50, "ψ = 50°")
    modes = stiffness_modes(g, p50)
    soft = int(np.argmin(np.abs(modes.report_values - 450.426)))
    tw = modes.twists[:, soft]
    # The report's eigenvector of 450.426: v_z = 0.86143 cm, ω_z = −0.50787 rad.
    out.append(Check("§4.3.2", "soft screw: pitch of its eigen-twist", 0.86143 / -0.50787,
                     float(modes.pitches[soft]) * 1e2, "cm/rad", 1e-3,
                     "v_z/ω_z of the report's vec_p column; ours ω·v/|ω|²"))
    axis_z = abs(tw[5]) / float(np.linalg.norm(tw[3:]))
    out.append(Check("§4.3.2", "soft screw: its axis is z", None, axis_z, "", 0.0,
                     "|ω_z|/|ω| of our eigen-twist", passed=axis_z > 1 - 1e-6,
                     report_text="about z"))
    moved = stiffness_modes(g, report_pose(2.0, -3.0, float(nominal.translation[2]) * 1e2,
                                           50.0)).report_values
    near = float(moved[np.argmin(np.abs(moved - 450.426))])
    out.append(Check("§4.3.2", "soft screw at (2, −3) cm: \"not affected\" by the position",
                     450.426, near, "N/cm", 1e-2,
                     "only nearly independent of the position (docs/conventions.md)",
                     kind="claim"))
    K_rz = atlas(g, "K_rz", ("x", "y"), ((-0.1, 0.1), (-0.1, 0.1)), n=21)
    ratio = K_rz.maximum().value / float(stiffness(g, nominal)[5, 5])
    out.append(Check("§4.2", "K_rz at the edge of x, y = ±10 cm over nominal: \"four times\"",
                     4.0, ratio, "", 0.1, "largest K_rz of the ±10 cm atlas / nominal K_rz",
                     kind="claim"))
    return out


def _eigen_checks(section: str, K_report_units: np.ndarray, report: Sequence[float],
                  where: str) -> list[Check]:
    # The report diagonalises the matrix in its own units (cm), so do we.
    w = np.linalg.eigvalsh(K_report_units)
    return [Check(section, f"eigenvalue {i + 1} of K ({where})", float(r), float(v), "N/cm",
                  1e-3, "ascending; K in the report's units, rotations as cm at 1 cm")
            for i, (r, v) in enumerate(zip(sorted(report), w, strict=True))]


_VELOCITY = (  # name, report min, (x, y), report max, (x, y), unit, rtol
    ("v_x", 6.73, (-8.0, 2.105), 13.64, (-0.421, -8.0), "cm/s"),
    ("v_y", 6.733, (-2.105, 8.0), 15.45, (-0.421, -1.263), "cm/s"),
    ("omega_z", 0.76, (-8.0, 8.0), 2.014, (-0.421, -0.421), "rad/s"),
)


def _precision(printed: float) -> float:
    """The relative size of one unit in the last printed digit."""
    text = repr(float(printed)).rstrip("0").rstrip(".")
    decimals = len(text.split(".")[1]) if "." in text else 0
    return 10.0 ** (-decimals) / abs(printed)


def velocity_checks(g: Geometry) -> list[Check]:
    """§4.4: the extrema of the largest Cartesian velocities over the
    x, y = ±8 cm grid (``linspace(-8, 8, 20)`` cm) and where they are."""
    grid = ((-0.08, 0.08), (-0.08, 0.08))
    out: list[Check] = []
    note = "2 cm/s / max_i |Jinv[i, axis]| over linspace(−8, 8, 20)² cm"
    for name, vmin, at_min, vmax, at_max, unit in _VELOCITY:
        a = atlas(g, name, ("x", "y"), grid, n=20)
        s = a.quantity.report_scale
        for label, value, at, ext in (("min", vmin, at_min, a.minimum()),
                                      ("max", vmax, at_max, a.maximum())):
            out.append(Check("§4.4", f"{name} {label}", value, ext.value * s, unit,
                             max(_precision(value), 1e-3), note))
            where = tuple(round(c * 1e2, 3) for c in ext.coordinates)
            same = bool(np.allclose(where, at, atol=1e-3))
            out.append(Check("§4.4", f"{name} {label} at (x, y) [cm]", None, 0.0, "", 0.0,
                             "the grid point of the extremum", passed=same,
                             report_text=str(at), ours_text=str(where)))
    a = atlas(g, "v_z", ("x", "y"), grid, n=20)
    for label, ext in (("min", a.minimum()), ("max", a.maximum())):
        out.append(Check("§4.4", f"v_z {label} (\"sensibly constant, 2 cm/s\")", 2.0,
                         ext.value * 1e2, "cm/s", 0.01, note, kind="claim"))
    for name, lo, hi, unit in (("omega_x", 0.25, 0.31, "rad/s"),
                               ("omega_y", 0.25, 0.28, "rad/s")):
        a = atlas(g, name, ("x", "y"), grid, n=20)
        s = a.quantity.report_scale
        for label, value, ext in (("min", lo, a.minimum()), ("max", hi, a.maximum())):
            out.append(Check("§4.4", f"{name} {label} (\"{lo:g} to {hi:g}\")", value,
                             ext.value * s, unit, _precision(value),
                             note + "; within one unit of the report's last digit (its two "
                             "digits round neither way consistently: ω_x 0.2597 prints 0.25, "
                             "ω_y 0.2783 prints 0.28)"))
    return out


def load_checks(g: Geometry) -> list[Check]:
    """§2.4.4: the largest loads at C for the 30 daN sensors."""
    out: list[Check] = []
    grid = ((-0.08, 0.08), (-0.08, 0.08))
    note = (f"|leg force| ≤ {g.legs.sensor_range:g} N, a pure force at C, over "
            "linspace(−8, 8, 20)² cm")
    Fx = atlas(g, "F_x", ("x", "y"), grid, n=20)
    Fy = atlas(g, "F_y", ("x", "y"), grid, n=20)
    Fz = atlas(g, "F_z", ("x", "y"), grid, n=20)
    out.append(Check("§2.4.4", "F_x over the grid: \"about 100 N\" (smallest)", 100.0,
                     Fx.minimum().value, "N", 0.1, note, kind="claim"))
    out.append(Check("§2.4.4", "F_y: \"the same\" (smallest)", 100.0, Fy.minimum().value,
                     "N", 0.1, note, kind="claim"))
    F0 = max_load(g, g.nominal_pose)
    limit = g.legs.sensor_range  # "the leg limit": the 30 daN sensors
    out.append(Check("§2.4.4", "F_z at nominal: \"six times the leg limit\"", 6.0 * limit,
                     float(F0[2]), "N", 0.02, "at the nominal pose", kind="claim"))
    out.append(Check("§2.4.4", "F_z over the grid: \"down to once the leg limit\"", limit,
                     Fz.minimum().value, "N", 0.2, note, kind="claim"))
    disc = _disc_extrema(g, 0.01)
    out.append(Check("§2.4.4", "F_z within 1 cm of nominal: \"< 1300 N\"", 1300.0,
                     disc["F_z"][0], "N", 0.02,
                     "the smallest F_z over the 1 cm disc about nominal (x, y), 81² grid"))
    out.append(Check("§2.4.4", "F_y within 1 cm of nominal: \"110 N\" (lateral)", 110.0,
                     disc["F_y"][0], "N", 0.02, "the smallest F_y over the same disc"))
    fx = disc["F_x"][0]
    out.append(Check("§2.4.4", "F_x within 1 cm of nominal: the lateral 110 N is safe", None,
                     fx, "N", 0.0, f"the smallest F_x over the same disc is {fx:.1f} N, "
                     "above 110 N: the report's lateral bound holds along x too, with 4 % "
                     "to spare", passed=fx >= 110.0, report_text="< 110 N",
                     ours_text=f"{fx:.1f} N"))
    return out


def _disc_extrema(g: Geometry, radius: float) -> dict[str, tuple[float, float]]:
    out = {}
    for name in ("F_x", "F_y", "F_z"):
        a = atlas(g, name, ("x", "y"), ((-radius, radius), (-radius, radius)), n=81)
        X, Y = np.meshgrid(*a.grid, indexing="ij")
        v = a.values[X**2 + Y**2 <= radius**2 * (1 + 1e-9)]
        out[name] = (float(v.min()), float(v.max()))
    return out


def force_error_checks(g: Geometry) -> list[Check]:
    """§2.4.3: the Cartesian force error of one ADC count (0.15 N) per leg."""
    e = force_error(g, g.nominal_pose, REPORT_FORCE_COUNT)
    grid = ((-0.08, 0.08), (-0.08, 0.08))
    out = [Check("§2.4.3", "ΔF_z / ΔF_x at nominal: \"about ten times\"", 10.0,
                 float(e[2] / e[0]), "", 0.1,
                 f"ΔF_z = {e[2]:.4f} N, ΔF_x = {e[0]:.4f} N, worst signs, 0.15 N a leg",
                 kind="claim")]
    for name, axis, claim in (("dF_x", 0, "x"), ("dF_y", 0, "x"), ("dF_z", 0, "x"),
                              ("dF_x", 1, "y"), ("dF_z", 1, "y")):
        V = atlas(g, name, ("x", "y"), grid, n=20, count=REPORT_FORCE_COUNT).values
        mirror = V[::-1] if axis == 0 else V[:, ::-1]
        asym = float(np.abs(V - mirror).max() / np.abs(V).max())
        tol = 1e-9 if axis == 0 else 1e-2
        what = "symmetric" if axis == 0 else "nearly symmetric (within 1 %)"
        out.append(Check("§2.4.3", f"{name} {what} in {claim}", None, asym, "", 0.0,
                         "largest relative difference with the mirror image: "
                         f"{_small(asym, '.2g')}", passed=asym <= tol, report_text="symmetric"))
    for name in ("dF_x", "dF_z"):
        V = atlas(g, name, ("x", "y"), grid, n=20, count=REPORT_FORCE_COUNT).values
        # The largest change along y at any x, relative to the mean.
        spread = float((V.max(axis=1) - V.min(axis=1)).max() / V.mean())
        out.append(Check("§2.4.3", f"{name} \"practically the same whatever y\"", None, spread,
                         "", 0.0, f"at any x it changes by at most {100 * spread:.1f} % along "
                         "y (the text names F_x; docs/conventions.md reads F_z: both hold)",
                         passed=spread < 0.05, report_text="practically constant"))
    return out


def _describe(t: Any) -> str:
    """A null twist in words, the report's units."""
    def clean(v: float) -> str:
        return "0" if abs(v) < NOISE_FLOOR else f"{v:.3g}"

    p = ", ".join(clean(v * 1e2) for v in t.point)
    a = ", ".join(clean(v) for v in t.axis)
    if not math.isfinite(t.pitch):
        return f"a translation along ({a})"
    if abs(t.pitch) < 1e-9:
        return f"a rotation about the axis ({a}) through ({p}) cm"
    return f"a screw of pitch {t.pitch * 1e2:.4g} cm/rad about ({a}) through ({p}) cm"


def singularity_checks(g: Geometry) -> list[Check]:
    """§5.4: every singular case the report prints, re-created from geometry
    (:mod:`.report_cases`), found singular, typed and explained."""
    from ..kinematics import inverse_jacobian
    from ..poses import pose_from_coordinates
    from . import singularity as sg
    from .report_cases import report_cases

    out: list[Check] = []
    for case in report_cases():
        sec = case.section
        pose = pose_from_coordinates(case.coordinates)
        J = inverse_jacobian(case.geometry, pose)
        tag = case.key
        if case.printed is not None and case.printed_order is not None:
            diff = float(np.abs((J[list(case.printed_order)] - case.printed)
                                * [1, 1, 1, 1e2, 1e2, 1e2]).max())
            out.append(Check(sec, f"{tag}: our J⁻¹ is the printed one", None, diff, "", 0.0,
                             f"largest difference {_small(diff, '.1e')} (cm moments), rows in the "
                             "printed order", passed=diff < 2e-3, report_text="printed J⁻¹"))
        rank = sg.line_rank(J)
        out.append(Check(sec, f"{tag}: rank of the leg lines", float(6 - case.null_twists),
                         float(rank), "", 0.0, "singular: rank < 6"))
        if case.search:
            cl = sg.classify(case.geometry, pose)
        else:
            L = sg.plucker_lines(case.geometry, pose)[list(case.legs)]
            cl = sg.classify(L, search=False, length=sg.characteristic_length(case.geometry))
        which = ("smallest dependent family" if case.search else
                 f"span of legs {', '.join(str(i + 1) for i in case.legs)}")
        out.append(Check(sec, f"{tag}: type ({case.title})", None, 0.0, "", 0.0,
                         f"{which}; {case.note}" if case.note else which,
                         passed=cl.type == case.report_type, report_text=case.report_type,
                         ours_text=cl.type))
        if not case.search:
            smallest = sg.classify(case.geometry, pose)
            legs = ", ".join(str(i + 1) for i in smallest.lines)
            out.append(Check(sec, f"{tag}: type of the smallest dependent family", None, 0.0,
                             "", 0.0, f"legs {legs}: more degenerate than the report says",
                             report_text="not given", ours_text=smallest.type, kind="info"))
        if case.printed is not None:
            rows = (list(range(6)) if case.search or case.printed_order is None
                    else [case.printed_order.index(leg) for leg in case.legs])
            cp = sg.classify(case.printed[rows], tol=1e-4, search=case.search)
            out.append(Check(sec, f"{tag}: type of the printed matrix itself", None, 0.0, "",
                             0.0, "its five digits classified with tol = 1e-4",
                             passed=cp.type == case.report_type,
                             report_text=case.report_type, ours_text=cp.type))
        twists = sg.null_twists(case.geometry, pose)
        out.append(Check(sec, f"{tag}: number of null twists", float(case.null_twists),
                         float(len(twists)), "", 0.0, "; ".join(_describe(t) for t in twists)))
        if case.report_pitch is not None and twists:
            pitch = max(abs(t.pitch) for t in twists)
            out.append(Check(sec, f"{tag}: pitch of the null twists", case.report_pitch * 1e2,
                             pitch * 1e2, "cm/rad", 1e-9, "pure rotations: the largest |pitch| "
                             "[cm/rad], an absolute difference"))
        if case.report_lead is not None and len(twists) == 1:
            t = twists[0]
            out.append(Check(sec, f"{tag}: lead of the screw, 2π·|pitch|", case.report_lead * 1e2,
                             abs(t.lead) * 1e2, "cm", 1e-3,
                             f"the report's {case.report_lead * 1e2:g} cm is the lead per turn; "
                             f"pitch {t.pitch * 1e2:.4f} cm/rad (the sign is checked with the "
                             "eigenvector)"))
        if case.eigenvector is not None and len(twists) == 1:
            ours = np.asarray(twists[0].twist) * [1e2, 1e2, 1e2, 1, 1, 1]
            theirs = case.eigenvector
            ours, theirs = ours / np.linalg.norm(ours), theirs / np.linalg.norm(theirs)
            gap = float(min(np.abs(ours - theirs).max(), np.abs(ours + theirs).max()))
            out.append(Check(sec, f"{tag}: null twist = the printed eigenvector", None, gap,
                             "", 0.0, f"largest difference {_small(gap, '.1e')} of 5e-4 "
                             "(unit vectors, v in cm; the printed vectors' own zeros reach "
                             f"2.3e-4); {_describe(twists[0])}", passed=gap < 5e-4,
                             report_text="printed"))
    return out


def checks(geometry: Geometry | None = None,
           sections: Iterable[Callable[[Geometry], list[Check]]] | None = None) -> list[Check]:
    """Every check, on ``geometry`` (default the reconciled main gauche)."""
    g = main_gauche() if geometry is None else geometry
    if sections is None:
        sections = (force_error_checks, load_checks, stiffness_checks, velocity_checks,
                    singularity_checks)
    out: list[Check] = []
    for section in sections:
        out += section(g)
    return out


def _fmt(x: float | None) -> str:
    """A value to six significant digits; ``0`` below :data:`NOISE_FLOOR`."""
    if x is None:
        return ""
    if not math.isfinite(x):
        return str(x)
    return "0" if abs(x) < NOISE_FLOOR else f"{x:.6g}"


def _small(x: float, spec: str) -> str:
    """A difference or residue ≥ 0 formatted with ``spec``; ``< 1e-10``
    below :data:`NOISE_FLOOR` (rounding noise, whose digits vary with the
    machine)."""
    return f"< {NOISE_FLOOR:.0e}" if abs(x) < NOISE_FLOOR else format(x, spec)


def render(items: Sequence[Check], figures: Sequence[tuple[str, str, str]] = ()) -> str:
    """The Markdown of the report: a summary, a table per section, the
    unreproducible items, and ``figures`` as (number, caption, relative path)."""
    kinds = _tally(items, lambda c: c.kind)
    by_kind = {k: kinds[k] for k in KINDS if k in kinds}
    tally = "; ".join(f"{a} of {b} {_KIND_WORDS[k]}" for k, (a, b) in by_kind.items())
    ok, total = (sum(v) for v in zip(*by_kind.values(), strict=True))
    lines = [
        "# Reproduction of RR-1003's analysis (§2.4.3, §2.4.4, §4.2-4.4, §5.4)",
        "",
        "Generated by `gauche-pin reproduce` (`gauche_pin.analysis.reproduction`); do not "
        "edit. The reconciled main gauche geometry of docs/conventions.md: A1/A6 at "
        "(±9.758, 9.098) cm, platform joints 3.57 cm below the centre C, nominal pose "
        "(0, 0, 50.99 cm, 0, 0, 0). Values in the report's units.",
        "",
        f"**{ok} of {total} checks match** within their tolerance: {tally}.",
        "",
        "Kinds: a *number* the report prints is held to its printed precision (0.1 % for "
        "four or more digits, one unit of the last digit for shorter ones, 2 % for the "
        "loads); a *claim* the report only states loosely (\"about 100 N\", \"six times\", "
        "\"sensibly constant\") is held to that looseness, given in the tolerance column; "
        "a *statement* is checked true or false; *info* rows are what we find beyond the "
        "report and are not counted. \"abs.\" marks an absolute difference (a report "
        "value of 0).",
        "",
        f"Noise floor: a value whose magnitude is below {NOISE_FLOOR:.0e} in the report's "
        f"units is zero up to rounding and prints as 0, and a difference below it as "
        f"\"< {NOISE_FLOOR:.0e}\", so that the text does not depend on the machine. "
        "Null twists are shown in the canonical basis of `gauche_pin.analysis.subspace`, "
        "which depends on the null space only, not on the machine: the projections onto "
        "it of the axes ω_x, ω_y, ω_z, v_x, v_y, v_z (in that order, coordinates "
        "(v, L·ω) with L the platform radius), orthonormalised, an axis nearly orthogonal "
        "to what remains skipped, each twist with a positive component along its own "
        "axis (a single twist: its first component above √1e-9 in that order is positive). "
        "Another basis of the same null space would be as right.",
        "",
    ]
    by_section: dict[str, list[Check]] = {}
    for c in items:
        key = ".".join(c.section.split(".")[:3]) if c.section.startswith("§5") else c.section
        by_section.setdefault(key, []).append(c)
    for section in sorted(by_section, key=_section_key):
        title = _TITLES.get(section, "")
        lines += [f"## {section} {title}".rstrip(), "",
                  "| item | report | ours | unit | rel. diff | tol. | match | kind | note |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for c in by_section[section]:
            report = c.report_text if c.report_text is not None else _fmt(c.report)
            if c.ours_text is not None:
                ours = c.ours_text
            elif c.report is not None or c.passed is None:
                ours = _fmt(c.ours)
            else:
                ours = "✓" if c.passed else "✗"
            d = c.rel_diff
            prefix = "abs. " if c.absolute else ""
            diff = "" if d is None else f"{prefix}{_small(d, '.2e')}"
            tol = "" if c.report is None else f"{prefix}{c.rtol:.0e}"
            match = "—" if c.kind == "info" else ("yes" if c.ok else "**no**")
            cells = (c.item, report, ours, c.unit, diff, tol, match, c.kind, c.note)
            lines.append("| " + " | ".join(_cell(x) for x in cells) + " |")
        lines.append("")
    lines += ["## What does not reproduce", ""]
    for section, item, why in UNREPRODUCIBLE:
        lines.append(f"- **{section}: {item}.** {why}")
    lines.append("")
    if figures:
        lines += ["## Figures", "",
                  "The report's atlases re-drawn about the nominal pose (▼ minimum, ▲ maximum; "
                  "grey where a leg is beyond its stroke).", ""]
        for number, caption, path in figures:
            lines += [f"### Fig. {number}: {caption}", "", f"![Fig. {number}]({path})", ""]
    return "\n".join(lines)


_TITLES = {
    "§2.4.3": "Cartesian force errors of one ADC count",
    "§2.4.4": "Largest loads for the 30 daN sensors",
    "§4.2": "Stiffness and compliance at the nominal pose",
    "§4.3.1": "Stiffness eigenvalues at the nominal pose",
    "§4.3.2": "Stiffness after ψ = 50°: the soft screw",
    "§4.4": "Largest Cartesian velocities for 2 cm/s legs",
    "§5.4.1": "Singularities of the SSM: the regular SSM and Fichter's",
    "§5.4.2": "Singularities of the TSSM",
    "§5.4.3": "Singularities of the MSSM",
}


def _cell(text: str) -> str:
    """Text for a Markdown table cell: pipes escaped."""
    return str(text).replace("|", "\\|")


def _section_key(s: str) -> tuple[int, ...]:
    return tuple(int(p) for p in s.lstrip("§").split(".") if p.isdigit())


def write_report(folder: str | Path = "docs", *, geometry: Geometry | None = None,
                 items: Sequence[Check] | None = None, figures: bool = True,
                 figure_folder: str = "figures", overwrite: bool = False) -> Path:
    """Write ``folder/reproduction.md`` (and the figures under
    ``folder/figure_folder``) and return its path; ``items`` are the checks
    when already computed (default :func:`checks` of the geometry).

    Files of an earlier reproduction there are replaced only with
    ``overwrite`` (regenerating the committed ``docs/``: ``gauche-pin
    reproduce --out docs --overwrite``); every path is checked before any
    work.

    Raises:
        OutputPathError: a path that cannot be written, or an earlier file
            without ``overwrite``.
    """
    out = Path(folder)
    path = output_file(out / "reproduction.md", overwrite=overwrite, what="reproduction report")
    if figures:
        for f in REPORT_FIGURES:
            output_file(out / figure_folder / f.filename, overwrite=overwrite, what="figure")
    g = main_gauche() if geometry is None else geometry
    if items is None:
        items = checks(g)
    drawn: list[tuple[str, str, str]] = []
    if figures:
        for f in REPORT_FIGURES:
            rel = f"{figure_folder}/{f.filename}"
            plot_atlas(f.compute(g), out / rel, kind=f.kind,
                       title=f"Fig. {f.number}: {f.caption}", dpi=90, overwrite=overwrite)
            drawn.append((f.number, f.caption, rel))
    path.write_text(render(items, drawn), encoding="utf-8")
    return path


_KIND_WORDS = {"number": "printed numbers", "claim": "loose claims", "statement": "statements"}


def _tally(items: Sequence[Check], key: Callable[[Check], str]) -> dict[str, tuple[int, int]]:
    """(matched, total) of the counted checks (not ``"info"``) by ``key``,
    in order of first appearance."""
    out: dict[str, list[int]] = {}
    for c in items:
        if c.kind != "info":
            t = out.setdefault(key(c), [0, 0])
            t[0] += int(c.ok)
            t[1] += 1
    return {k: (a, b) for k, (a, b) in out.items()}


def summary(items: Sequence[Check]) -> dict[str, Any]:
    """Counts of matched checks by section and by kind (``"info"`` rows not
    counted), and the failures."""
    sections = _tally(items, lambda c: c.section)
    kinds = _tally(items, lambda c: c.kind)
    return {"matched": sum(a for a, _ in sections.values()),
            "total": sum(b for _, b in sections.values()),
            "sections": {k: f"{a}/{b}" for k, (a, b) in sections.items()},
            "kinds": {k: "{}/{}".format(*kinds.get(k, (0, 0))) for k in KINDS[:3]},
            "failed": [f"{c.section} {c.item}" for c in items
                       if c.kind != "info" and not c.ok]}
