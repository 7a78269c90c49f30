"""Real objects' surfaces: texture, a friction map, static friction and magnets (RR-1003 §2.5).

The report's objects are "peu académiques" (§2.5.1.1): a moulded bobbin, a
sawn block, a spanner, with "des discontinuités de contour importantes ainsi
que des caractéristiques de friction très variables" (§2.5), and "la bobine
présente sur deux de ces arêtes un aimant qui augmente considérablement la
friction". An :class:`Outline` is the ideal polygon; a :class:`Surface` adds
to its side faces, as functions of the arclength s along the contour:

* a **height profile** h(s) [m], positive outwards (material added): seeded
  band-limited *roughness* (Gaussian-filtered white noise of a given RMS and
  correlation length), a sinusoidal *waviness*, *chips* (cosine dents) and
  *steps* (raised or sunk plateaus with short ramps);
* a **friction map** μ(s) = μ_edge·(1 + ε·m(s)), m a seeded smooth noise of
  unit RMS, and a **static** coefficient μ_s = ``static_ratio``·μ above the
  kinetic one, which gives stick-slip at low speed
  (:class:`~gauche_pin.simulation.friction.BristleFriction`'s
  ``static_limit``);
* **magnets** on chosen edges: an attraction of the object towards the tool,
  ``magnet_force``·exp(−gap/``magnet_range``) for a gap > 0 and
  ``magnet_force`` in contact, which the force sensors feel as a force and
  which loads the contact, hence its friction.

The profile is sampled on a periodic grid of ``resolution`` over the
perimeter and interpolated linearly, so the textured distance
d − h(s(x)) is a continuous function of the tool's position. The contact's
normal is its gradient, n − h'(s)·t on an edge (t the edge's tangent) and n
round a vertex, where s does not change. Two simplifications, both second
order in the slope h':

* the penalty force is k_n·pen along that normal, without the factor
  √(1 + h'²) of the exact gradient: under 0.5 % for slopes under 0.1 (the
  steps' ramps are steeper, but brief), so the contact is passive to that
  order, and its dampers take more;
* the texture applies beside the object (the side faces and their rims);
  inside it, at a penetration beyond the tool's radius (never reached under
  the sensors' range), the ideal outline is used.

A magnet acts on the feature the tool is nearest; a switch of feature
between a magnet edge and another at a corner is a jump of at most
``magnet_force``·``magnet_range`` in the potential (a few mJ at most).

Every magnitude's justification is in :class:`SurfaceParams`; the report
gives none of them, so they are inferred (and fitted, see the
``hardware_1989`` work of issue 11).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .._config import Params, param
from ..errors import ConfigurationError
from .outline import Outline

__all__ = ["Surface", "SurfaceParams"]


@dataclasses.dataclass(frozen=True)
class SurfaceParams(Params):
    """The imperfections of an object's surface (SI units; all inferred: the
    report describes them in words only, §2.5).

    Attributes:
        roughness: RMS of the roughness height [m] (0: none). Sawn wood and
            moulded plastic under a grinder tip: tens of µm.
        roughness_length: its correlation length along the contour [m].
        waviness: amplitude of a sinusoidal waviness [m].
        waviness_length: its wavelength [m] (rounded to divide the perimeter).
        chips: mean number of chips per metre of contour [1/m] (Poisson).
        chip_depth: depth of a chip [m].
        chip_width: width of a chip along the contour [m].
        steps: mean number of steps (raised or sunk plateaus) per metre [1/m].
        step_height: height of a plateau, either sign [m].
        step_length: mean length of a plateau [m] (uniform in ½-1½ of it).
        step_ramp: length of a plateau's ramps [m] (the steps' slope is
            step_height/step_ramp).
        friction_variation: relative RMS ε of μ along the contour.
        friction_length: correlation length of that variation [m].
        static_ratio: μ_s/μ, the static coefficient over the kinetic one
            (1: none; dry contacts of wood or plastic: 1.2-1.5).
        magnet_edges: the edges carrying a magnet (indices of the outline).
        magnet_force: the magnet's pull on the object at contact [N].
        magnet_range: its decay length [m].
        seed: the realisation of the random parts; None: 0 here, and the
            episode's seed in a task (each seed another piece of the same
            make).
        resolution: the profile's sampling step along the contour [m].
    """

    roughness: float = param(0.0, unit="m", ge=0.0, le=5e-4)
    roughness_length: float = param(1e-3, unit="m", gt=0.0, le=0.05)
    waviness: float = param(0.0, unit="m", ge=0.0, le=1e-3)
    waviness_length: float = param(0.02, unit="m", gt=1e-3, le=1.0)
    chips: float = param(0.0, unit="1/m", ge=0.0, le=500.0)
    chip_depth: float = param(2e-4, unit="m", ge=0.0, le=2e-3)
    chip_width: float = param(2e-3, unit="m", gt=0.0, le=0.02)
    steps: float = param(0.0, unit="1/m", ge=0.0, le=200.0)
    step_height: float = param(1e-4, unit="m", ge=0.0, le=1e-3)
    step_length: float = param(5e-3, unit="m", gt=0.0, le=0.1)
    step_ramp: float = param(2e-4, unit="m", gt=0.0, le=0.01)
    friction_variation: float = param(0.0, ge=0.0, le=1.0)
    friction_length: float = param(5e-3, unit="m", gt=0.0, le=0.1)
    static_ratio: float = param(1.0, ge=1.0, le=3.0)
    magnet_edges: tuple[int, ...] = ()
    magnet_force: float = param(0.0, unit="N", ge=0.0, le=50.0)
    magnet_range: float = param(5e-4, unit="m", gt=0.0, le=0.01)
    seed: int | None = param(None, ge=0)
    resolution: float = param(5e-5, unit="m", gt=1e-6, le=1e-3)

    def check(self) -> None:
        if self.step_ramp >= self.step_length:
            raise ConfigurationError(f"must be shorter than step_length = {self.step_length!r} "
                                     f"m, got {self.step_ramp!r}", key="step_ramp")
        if any(isinstance(e, bool) or not isinstance(e, int) or e < 0
               for e in self.magnet_edges):
            raise ConfigurationError(f"must be edge indices (integers ≥ 0), got "
                                     f"{self.magnet_edges!r}", key="magnet_edges")

    @property
    def is_ideal(self) -> bool:
        """Whether nothing is added to the ideal outline."""
        return (self.roughness == 0.0 and self.waviness == 0.0 and self.chips == 0.0
                and self.steps == 0.0 and self.friction_variation == 0.0
                and self.static_ratio == 1.0 and self.magnet_force == 0.0)


def _smooth_noise(rng: np.random.Generator, n: int, ds: float, length: float) -> np.ndarray:
    """Periodic white noise filtered by a Gaussian of standard deviation
    ``length`` [m], scaled to unit RMS (n samples ``ds`` apart)."""
    w = rng.standard_normal(n)
    f = np.fft.rfftfreq(n, d=ds)
    out = np.fft.irfft(np.fft.rfft(w) * np.exp(-0.5 * (2.0 * math.pi * f * length) ** 2), n)
    rms = float(np.sqrt(np.mean(out * out)))
    return out / rms if rms > 0.0 else out


def _periodic_offset(s: np.ndarray, centre: float, perimeter: float) -> np.ndarray:
    """Signed arclength from ``centre`` to ``s`` on a closed contour [m]."""
    return (s - centre + 0.5 * perimeter) % perimeter - 0.5 * perimeter


class Surface:
    """An :class:`Outline` with the imperfections of :class:`SurfaceParams`.

    Args:
        outline: the ideal object.
        params: the imperfections.

    Attributes:
        outline, params: as given.
        s: (N,) the profile's grid along the contour [m], from vertex 0.
        height: (N,) h(s) [m], outwards.
        friction_factor: (N,) μ(s)/μ_edge.

    Raises:
        ConfigurationError: a magnet edge that the outline does not have.
    """

    def __init__(self, outline: Outline, params: SurfaceParams | None = None) -> None:
        self.outline = outline
        p = SurfaceParams() if params is None else params
        self.params = p
        n_edges = outline.n_edges
        bad = [e for e in p.magnet_edges if e >= n_edges]
        if bad:
            raise ConfigurationError(f"must be edges of the {n_edges}-edge outline "
                                     f"{outline.name!r}, got {bad[0]}", key="magnet_edges")
        lengths = outline.edge_lengths
        self._starts = np.concatenate(([0.0], np.cumsum(lengths)[:-1])).tolist()
        V = outline.vertices
        self._vertex = [(float(x), float(y)) for x, y in V]
        E = np.roll(V, -1, axis=0) - V
        T = E / lengths[:, None]
        self._tangent = [(float(x), float(y)) for x, y in T]
        P = float(lengths.sum())
        self.perimeter = P
        n = max(math.ceil(P / p.resolution), 16)
        ds = P / n
        self._ds = ds
        s = np.arange(n) * ds
        rng = np.random.default_rng(0 if p.seed is None else p.seed)
        h = np.zeros(n)
        if p.roughness > 0.0:
            h += p.roughness * _smooth_noise(rng, n, ds, p.roughness_length)
        if p.waviness > 0.0:
            waves = max(round(P / p.waviness_length), 1)
            h += p.waviness * np.sin(2.0 * math.pi * waves * s / P + rng.uniform(0, 2 * math.pi))
        if p.chips > 0.0:
            for centre in rng.uniform(0.0, P, rng.poisson(p.chips * P)):
                x = _periodic_offset(s, centre, P)
                inside = np.abs(x) < 0.5 * p.chip_width
                h[inside] -= p.chip_depth * 0.5 * (1.0 + np.cos(2.0 * math.pi * x[inside]
                                                                 / p.chip_width))
        if p.steps > 0.0:
            for start in rng.uniform(0.0, P, rng.poisson(p.steps * P)):
                length = p.step_length * rng.uniform(0.5, 1.5)
                sign = 1.0 if rng.random() < 0.5 else -1.0
                x = (s - start) % P  # from the plateau's start, along the contour
                ramp = p.step_ramp
                up = np.clip(x / ramp, 0.0, 1.0)
                down = np.clip((length - x) / ramp, 0.0, 1.0)
                h += sign * p.step_height * np.minimum(up, down) * (x < length)
        factor = np.ones(n)
        if p.friction_variation > 0.0:
            factor = np.maximum(1.0 + p.friction_variation
                                * _smooth_noise(rng, n, ds, p.friction_length), 0.0)
        for a in (s, h, factor):
            a.flags.writeable = False
        self.s, self.height, self.friction_factor = s, h, factor
        # Python lists: the lookup runs every physics step.
        self._h = h.tolist() + [float(h[0])]
        self._f = factor.tolist() + [float(factor[0])]
        self._n = n
        self._magnets = frozenset(p.magnet_edges)
        self._textured = bool(np.any(h != 0.0))

    @property
    def has_magnets(self) -> bool:
        return self.params.magnet_force > 0.0 and bool(self._magnets)

    def at(self, s: float) -> tuple[float, float, float]:
        """(h [m], h' [-], μ factor) at arclength ``s`` [m] (periodic)."""
        x = (s % self.perimeter) / self._ds
        k = int(x)
        if k >= self._n:
            k = self._n - 1
        frac = x - k
        h0, h1 = self._h[k], self._h[k + 1]
        f0, f1 = self._f[k], self._f[k + 1]
        return h0 + frac * (h1 - h0), (h1 - h0) / self._ds, f0 + frac * (f1 - f0)

    def arclength(self, edge: int, vertex: int, qx: float, qy: float) -> float:
        """The arclength [m] of the outline point (qx, qy) on ``edge`` (or at
        ``vertex`` when ≥ 0), from vertex 0."""
        if vertex >= 0:
            return self._starts[vertex]
        vx, vy = self._vertex[edge]
        tx, ty = self._tangent[edge]
        return self._starts[edge] + (qx - vx) * tx + (qy - vy) * ty

    def _prism(self, X: float, Y: float, Z: float
               ) -> tuple[float, float, float, float, float, float, float, int, float]:
        """:meth:`Outline._prism` of the textured surface (see the module
        docstring): the distance less h(s), the normal tilted by −h'(s)·t,
        the nearest point moved out by h, μ times the map's factor."""
        ol = self.outline
        sd, qx, qy, nx, ny, edge, vertex, mu = ol._closest(X, Y)
        h, dh, factor = self.at(self.arclength(edge, vertex, qx, qy))
        if sd > 0.0 and self._textured:  # beside the object (see the module docstring)
            qx, qy = qx + h * nx, qy + h * ny
            sd -= h
            if vertex < 0:  # on an edge s moves with the tool: the normal tilts
                tx, ty = self._tangent[edge]
                gx, gy = nx - dh * tx, ny - dh * ty
                g = math.sqrt(gx * gx + gy * gy)
                nx, ny = gx / g, gy / g
        return ol._prism_from(sd, qx, qy, nx, ny, edge, mu * factor, X, Y, Z)

    def magnet_pull(self, feature: int, gap: float) -> float:
        """The magnet's pull [N] on the object for the tool nearest
        ``feature`` at ``gap`` [m] from it (≤ 0: touching); 0 off the magnet
        edges, and beyond ten decay lengths."""
        p = self.params
        if feature not in self._magnets or p.magnet_force == 0.0:
            return 0.0
        if gap <= 0.0:
            return p.magnet_force
        if gap > 10.0 * p.magnet_range:
            return 0.0
        return p.magnet_force * math.exp(-gap / p.magnet_range)
