"""Post-processing of contour and crank runs (RR-1003 §2.5-2.8) on synthetic
logs with known answers: statistics, filter, polygon, reference path,
friction, circle, plots and bad input."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest

from gauche_pin.errors import (
    ConfigurationError,
    GauchePinError,
    GeometryError,
    InputShapeError,
    NonFiniteError,
)
from gauche_pin.simulation.outline import contactor_coil, wooden_block
from gauche_pin.tasks.log import RunLog
from gauche_pin.tasks.post import plots
from gauche_pin.tasks.post.circle import fit_circle
from gauche_pin.tasks.post.friction import edge_friction
from gauche_pin.tasks.post.polygon import fit_polygon, reference_trajectory
from gauche_pin.tasks.post.stats import contour_stats, filtered_contour, smooth_along_arc

MM = 1e-3  # [m]
NOISE = 20e-6  # [m] point noise of the synthetic traces
VERTEX_TOL = 50e-6
"""[m] fitted vertex error allowed. A TLS line through n points of noise σ
has an offset error σ/√n and an angle error σ√12/(L√n); at a corner the
vertex error is about 2σ/√n (amplified by 1/sin of the corner angle). With
σ = 20 µm and the shortest edges (2-5 mm at 0.1 mm spacing, n ≥ 20) that is
≤ 12 µm, so 50 µm is a 4σ bound (the worst over 60 seeded fits was 29 µm)."""


def sample(V: np.ndarray, step: float = 0.1 * MM, closed: bool = True) -> np.ndarray:
    """Points every ``step`` along a polygon's edges (each edge from its start)."""
    W = np.vstack((V, V[:1])) if closed else V
    out = []
    for a, b in itertools.pairwise(W):
        n = math.ceil(np.linalg.norm(b - a) / step)
        out.append(a + (np.arange(n) / n)[:, None] * (b - a))
    if not closed:
        out.append(W[-1:])
    return np.vstack(out)


def contour_log(points: np.ndarray, forces: np.ndarray, **metadata: float) -> RunLog:
    """A log of the columns the analysis reads, ``forces`` (n, 2) robot on object."""
    n = len(points)
    meta = {"force_setpoint": 5.0, "contact_threshold": 0.5, "object": "synthetic"}
    meta.update(metadata)
    force = np.hypot(*forces.T)
    return RunLog({"t": np.arange(n) * 0.016, "mode": (force >= 0.5).astype(float),
                   "u": points[:, 0], "v": points[:, 1], "fu": forces[:, 0], "fv": forces[:, 1],
                   "force": force, "x": points[:, 0], "y": points[:, 1],
                   "fx": forces[:, 0], "fy": forces[:, 1]}, meta)


def square_run(levels: tuple[float, ...] = (5.0, 3.0, 1.0, 8.0)) -> RunLog:
    """Once round a 10 mm square from (0, 0), 0.1 mm steps (401 samples,
    the start repeated at the end); the force on edge k is levels[k], and
    the corner sample takes its outgoing edge's force."""
    V = np.array([(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)]) * MM
    P = np.vstack((sample(V), V[:1]))
    f = np.array([levels[min(i // 100, 4) % 4] for i in range(401)])
    return contour_log(P, np.column_stack((np.zeros_like(f), -f)))


# ------------------------------------------------------------------ stats
def test_length_in_band_on_a_square_with_known_forces() -> None:
    s = contour_stats(square_run(), step=None)
    # Each sample owns half of its two segments (0.1 mm inside, 0.05 mm at
    # the ends). 4.5-5.5 N: samples 0-99 and the final corner (0, 0):
    # 0.05 + 99 × 0.1 + 0.05 = 10 mm of 40.
    assert s.length == pytest.approx(0.040, rel=1e-12)
    assert s.band_percent(4.5, 5.5) == pytest.approx(25.0, rel=1e-9)
    # 2.5-7.5 N: samples 0-199 (5 N and 3 N) and the corner: 0.05 + 199 × 0.1 + 0.05.
    assert s.band_percent(2.5, 7.5) == pytest.approx(50.0, rel=1e-9)
    assert s.bands[0].length == pytest.approx(20.0 * MM, rel=1e-9)
    # 0.5-3.5 N: the 3 N and 1 N edges, samples 100-299, 200 × 0.1 mm (the
    # segments 99→100 and 299→300 count half, on the side of their in-band end).
    band = contour_stats(square_run(), bands=((0.5, 3.5),), step=None).bands[0]
    assert (band.length, band.percent) == pytest.approx((20.0 * MM, 50.0), rel=1e-9)
    # 7.9-8.1 N: the last edge, samples 300-399, exactly its 10 mm.
    last = contour_stats(square_run(), bands=((7.9, 8.1),), step=None).bands[0]
    assert last.length == pytest.approx(10.0 * MM, rel=1e-9)


def test_length_share_counts_length_not_samples() -> None:
    """Ten times denser sampling on the 5 N edge leaves its length share
    unchanged but for the half segments at its ends (checked by a loop)."""
    V = np.array([(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)]) * MM
    dense = sample(V[:2], 0.01 * MM, closed=False)[:-1]
    rest = np.vstack((sample(V, 0.1 * MM)[100:], V[:1]))
    P = np.vstack((dense, rest))
    f = np.where(np.arange(len(P)) < len(dense), 5.0, 1.0)
    f[-1] = 5.0
    s = contour_stats(contour_log(P, np.column_stack((f, 0 * f))), step=None)
    inside = 0.0
    for i in range(len(P) - 1):  # each half segment to its end sample
        ell = math.dist(P[i], P[i + 1])
        inside += 0.5 * ell * (int(4.5 <= f[i] <= 5.5) + int(4.5 <= f[i + 1] <= 5.5))
    assert s.band_percent(4.5, 5.5) == pytest.approx(100 * inside / 0.040, rel=1e-9)
    assert s.band_percent(4.5, 5.5) == pytest.approx(25.0 + 100 * (0.05 - 0.005) / 40, rel=1e-9)
    assert s.n_points == 1000 + 300 + 1


def test_means_deviations_excess_and_losses_by_hand() -> None:
    f = np.array([0.0, 0.2, 6.0, 8.0, 0.1, 9.0, 7.0, np.nan, 0.0, 4.0])
    P = np.column_stack((np.arange(10) * MM, np.zeros(10)))
    log = contour_log(P, np.column_stack((f, np.zeros(10))), force_setpoint=4.5)
    s = contour_stats(log, step=None)
    finite = [0.0, 0.2, 6.0, 8.0, 0.1, 9.0, 7.0, 0.0, 4.0]
    contact = [6.0, 8.0, 9.0, 7.0, 4.0]
    assert s.mean_force == pytest.approx(sum(finite) / 9)
    assert s.std_force == pytest.approx(float(np.sqrt(np.mean((np.array(finite)
                                                               - sum(finite) / 9) ** 2))))
    assert s.mean_contact_force == pytest.approx(34.0 / 5)
    assert s.std_contact_force == pytest.approx(math.sqrt(sum((c - 6.8) ** 2 for c in contact) / 5))
    assert s.excess_percent == pytest.approx((6.8 - 4.5) / 4.5 * 100)
    assert (s.n_contact, s.n_losses) == (5, 2)  # 8 → 0.1 and 7 → NaN; a start is no loss
    assert s.length == pytest.approx(9 * MM)


def test_samples_with_a_held_force_are_left_out_of_the_force_statistics() -> None:
    """A sample whose force used a held leg force (a saturated count or a
    rejected glitch, the log's ``held`` bitmask) is no measurement: out of
    the means, deviations, contact count, losses and both sides of the band
    shares, counted in ``n_held``; its (u, v) still makes contour length."""
    f = np.array([5.0, 5.0, 0.2, 5.0, 9.0, 5.0, 5.0, 5.0, 5.0, 5.0])
    P = np.column_stack((np.arange(10) * MM, np.zeros(10)))
    log = contour_log(P, np.column_stack((f, np.zeros(10))))
    held = np.zeros(10)
    held[2], held[4] = 1.0, 2.0**5  # leg 1, leg 6
    saturated = np.zeros(10)
    saturated[4] = 2.0**5
    log.columns["held"], log.columns["saturated"] = held, saturated
    s = contour_stats(log, step=None)
    assert (s.n_held, s.n_saturated) == (2, 1)
    assert s.mean_force == pytest.approx(5.0) and s.std_force == pytest.approx(0.0)
    assert s.mean_contact_force == pytest.approx(5.0)
    assert (s.n_contact, s.n_losses) == (8, 0)  # the 0.2 N sample is no loss: it was held
    assert s.band_percent(4.5, 5.5) == pytest.approx(100.0)  # of the measured samples' length
    assert s.length == pytest.approx(9 * MM)
    d = s.as_dict()
    assert (d["n_held"], d["n_saturated"]) == (2, 1)
    # Without the column (an older log) every sample counts.
    del log.columns["held"], log.columns["saturated"]
    old = contour_stats(log, step=None)
    assert old.n_held == 0 and old.n_losses == 1 and old.mean_force == pytest.approx(f.mean())


def test_report_excess_serial_link() -> None:
    """§2.5.1.1: a mean contact force of 7.74 N at a 4.5 N set-point is 72 % above it."""
    f = np.full(50, 7.74)
    P = np.column_stack((np.arange(50) * MM, np.zeros(50)))
    s = contour_stats(contour_log(P, np.column_stack((f, 0 * f)), force_setpoint=4.5), step=None)
    assert round(s.excess_percent) == 72


def test_the_length_is_measured_through_the_trace_jitter():
    """A 50 mm straight trace sampled every 10 µm with 0.1 mm of jitter (the
    estimated contour on the faulty links): the raw samples add up to many
    times its length, the default robust measure within 3 %."""
    rng = np.random.default_rng(8)
    u = np.linspace(0.0, 50 * MM, 5001)
    P = np.column_stack((u, rng.normal(0.0, 0.1 * MM, u.size)))
    log = contour_log(P, np.column_stack((np.full(u.size, 5.0), 0 * u)))
    raw = contour_stats(log, step=None).length
    smoothed = contour_stats(log).length
    assert raw > 5 * 50 * MM
    assert smoothed == pytest.approx(50 * MM, rel=0.03)


def test_arguments_override_metadata_and_dict_is_json() -> None:
    log = square_run()
    s = contour_stats(log, setpoint=4.0, contact_threshold=4.0, bands=((0.0, 2.0),), step=None)
    assert s.setpoint == 4.0 and s.n_contact == 201  # 5 N and 8 N edges + final corner
    assert s.band_percent(0.0, 2.0) == pytest.approx(25.0)
    with pytest.raises(ConfigurationError, match=r"4\.5-5\.5 N was not computed"):
        s.band_percent(4.5, 5.5)
    quiet = contour_stats(log, contact_threshold=100.0, step=None)
    d = json.loads(json.dumps(quiet.as_dict(), allow_nan=False))
    assert d["mean_contact_force_N"] is None and d["n_contact"] == 0
    assert d["bands"][0]["percent"] == pytest.approx(50.0)


def test_smoothing_keeps_lines_and_shrinks_a_circle_as_the_arc_mean() -> None:
    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(0.0, 0.05, 400))
    line = np.column_stack((x, 0.3 * x + 0.01))
    assert np.allclose(smooth_along_arc(line, 5 * MM), line, atol=1e-12)
    R, w = 20 * MM, 4 * MM  # mean of a circle over ±α = w/(2R): R·sin(α)/α
    a = np.linspace(0.0, 2 * np.pi, 20001)
    circle = R * np.column_stack((np.cos(a), np.sin(a)))
    r = np.hypot(*smooth_along_arc(circle, w).T)[2000:-2000]
    alpha = w / (2 * R)
    assert np.allclose(r, R * math.sin(alpha) / alpha, rtol=1e-6)
    noisy = line + rng.normal(0.0, NOISE, line.shape)
    normal = np.array((-0.3, 1.0)) / math.hypot(0.3, 1.0)
    across = (smooth_along_arc(noisy, 5 * MM) - line) @ normal  # ~40 points a window
    assert across[40:-40].std() < 0.3 * NOISE


def test_filtered_contour_keeps_the_contact_points_only() -> None:
    log = square_run((5.0, 0.0, 5.0, 0.0))
    out = filtered_contour(log, window=1 * MM)
    assert len(out) == 201  # edges 0, 2 and the final corner
    assert np.allclose(out[10:90, 1], 0.0, atol=1e-12)


# ------------------------------------------------------------------ polygon
@pytest.mark.parametrize("outline", [wooden_block(), contactor_coil()], ids=["block", "coil"])
def test_polygon_recovers_the_vertices_of_a_closed_outline(outline) -> None:
    rng = np.random.default_rng(11)
    V = np.asarray(outline.vertices)
    P = sample(V) + rng.normal(0.0, NOISE, (len(sample(V)), 2))
    P = np.roll(P, 123, axis=0)[::-1]  # start in mid-edge, clockwise
    poly = fit_polygon(P, closed=True, tolerance=0.2 * MM)
    assert poly.n_edges == len(V)
    err = [np.min(np.hypot(*(poly.vertices - v).T)) for v in V]
    assert max(err) < VERTEX_TOL
    mids = 0.5 * (poly.starts + poly.ends)
    outside, _, _ = outline.signed_distance(mids + 0.5 * MM * poly.normals)
    inside, _, _ = outline.signed_distance(mids - 0.5 * MM * poly.normals)
    assert np.all(outside > 0.4 * MM) and np.all(inside < -0.4 * MM)  # outward normals
    assert np.allclose(poly.inward_normals, -poly.normals)
    assert poly.perimeter == pytest.approx(outline.perimeter, rel=2e-3)
    assert (poly.labels >= 0).mean() > 0.99
    assert np.all((poly.rms > 0.5 * NOISE) & (poly.rms < 2 * NOISE))


def test_polygon_of_an_open_chain() -> None:
    rng = np.random.default_rng(5)
    V = np.array([(0.0, 0.0), (30.0, 0.0), (30.0, 20.0), (10.0, 20.0)]) * MM
    P = sample(V, closed=False) + rng.normal(0.0, NOISE, (len(sample(V, closed=False)), 2))
    poly = fit_polygon(P, closed=False, tolerance=0.2 * MM)
    assert not poly.closed and poly.n_edges == 3
    assert np.abs(poly.vertices - V).max() < VERTEX_TOL
    assert np.allclose(poly.normals, [(0, -1), (1, 0), (0, 1)], atol=1e-2)  # right-hand
    path = reference_trajectory(poly, spacing=1 * MM)
    assert np.allclose(path.points[[0, -1]], poly.vertices[[0, -1]])
    assert path.arc_length[-1] == pytest.approx(poly.perimeter, rel=1e-12)
    assert set(path.edge) == {0, 1, 2}


def test_polygon_of_a_trace_past_its_start() -> None:
    """A run stops after a distance, not at its start: 5 % of the coil twice."""
    rng = np.random.default_rng(2)
    V = np.asarray(contactor_coil().vertices)
    once = np.roll(sample(V), 700, axis=0)
    P = np.vstack((once, once[: len(once) // 20]))
    poly = fit_polygon(P + rng.normal(0.0, NOISE, P.shape), tolerance=0.2 * MM)
    assert poly.n_edges == len(V)
    assert max(np.min(np.hypot(*(poly.vertices - v).T)) for v in V) < VERTEX_TOL


def test_reference_trajectory_offsets_the_polygon() -> None:
    V = np.asarray(wooden_block().vertices)
    poly = fit_polygon(sample(V), tolerance=0.2 * MM)
    path = reference_trajectory(poly, offset=1 * MM, spacing=0.5 * MM)
    d, _, _ = wooden_block().signed_distance(path.points)
    assert np.all(d >= 1 * MM - 1e-9) and np.all(d <= math.sqrt(2) * MM + 1e-9)  # √2: corners
    assert np.median(d) == pytest.approx(1 * MM, abs=1e-9)
    steps = np.hypot(*np.diff(np.vstack((path.points, path.points[:1])), axis=0).T)
    assert steps.max() <= 0.5 * MM + 1e-12
    assert steps.sum() == pytest.approx(0.200 + 8 * MM, rel=1e-9)  # mitred: + 2·offset a corner
    assert np.allclose(np.hypot(*path.tangents.T), 1.0)
    assert np.allclose(np.einsum("ij,ij->i", path.tangents, path.normals), 0.0)
    with pytest.raises(GeometryError, match="collapses edge"):
        reference_trajectory(poly, offset=-25 * MM)


# ------------------------------------------------------------------ friction
def friction_run(mu: tuple[float, ...], rng: np.random.Generator, passes: int = 1,
                 skip: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Points round the block and the force the tool exerts on it: inward
    normal plus friction along the motion at atan μ (noise 0.005 rad);
    ``passes`` = 2 goes round again the other way. Edge ``skip`` keeps 10 points."""
    V = np.asarray(wooden_block().vertices)
    pts, frc = [], []
    for p in range(passes):
        W = V if p % 2 == 0 else V[::-1]
        for k in range(4):
            a, b = W[k], W[(k + 1) % 4]
            edge = k if p % 2 == 0 else (2 - k) % 4  # index of this side in V
            n = 10 if edge == skip else 200
            s = np.linspace(0.05, 0.95, n)
            t = (b - a) / np.linalg.norm(b - a)
            out = np.array((t[1], -t[0])) if p % 2 == 0 else -np.array((t[1], -t[0]))
            phi = math.atan(mu[edge]) + rng.normal(0.0, 0.005, n)
            pts.append(a + s[:, None] * (b - a) + rng.normal(0.0, NOISE, (n, 2)))
            frc.append(5.0 * (-np.cos(phi)[:, None] * out + np.sin(phi)[:, None] * t))
    return np.vstack(pts), np.vstack(frc)


def test_friction_per_edge_within_one_hundredth() -> None:
    rng = np.random.default_rng(7)
    mu = (0.3, 0.7, 0.3, 0.1)
    P, F = friction_run(mu, rng, skip=3)
    poly = fit_polygon(sample(np.asarray(wooden_block().vertices)), tolerance=0.2 * MM)
    # edge k of the fit holds which side? match by the outline's normals
    side = [int(np.argmax(wooden_block().edge_normals @ n)) for n in poly.normals]
    est = edge_friction(poly, (P, F), min_points=20)
    for e in est:
        truth = mu[side[e.edge]]
        assert e.mu_min <= e.mu <= e.mu_max
        assert e.cone_angle == pytest.approx(math.atan(e.mu))
        if side[e.edge] == 3:
            assert not e.enough and 0 < e.n_points < 20
        else:
            assert e.enough and e.n_points > 150
            assert abs(e.mu - truth) < 0.01


def test_friction_from_a_log_and_traced_both_ways() -> None:
    """The tangential part is signed by the motion: two opposite passes do
    not cancel the friction (a plain mean of D would give μ ≈ 0)."""
    rng = np.random.default_rng(8)
    mu = (0.2, 0.5, 0.2, 0.4)
    P, F = friction_run(mu, rng, passes=2)
    poly = fit_polygon(sample(np.asarray(wooden_block().vertices)), tolerance=0.2 * MM)
    side = [int(np.argmax(wooden_block().edge_normals @ n)) for n in poly.normals]
    for e in edge_friction(poly, contour_log(P, F)):
        assert e.enough and abs(e.mu - mu[side[e.edge]]) < 0.01


# ------------------------------------------------------------------ circle
@pytest.mark.parametrize("arc_deg", [90, 180, 360])
def test_circle_fit_of_an_arc(arc_deg: int) -> None:
    rng = np.random.default_rng(arc_deg)
    centre, r = np.array((12.0, -7.0)) * MM, 50 * MM
    a = np.radians(np.linspace(30.0, 30.0 + arc_deg, 600))
    P = centre + r * np.column_stack((np.cos(a), np.sin(a))) + rng.normal(0, NOISE, (600, 2))
    c = fit_circle(P)
    assert np.linalg.norm(c.center - centre) < 0.1 * MM
    assert c.radius == pytest.approx(r, rel=5e-3)
    # The radial part of isotropic noise has the noise's σ; an rms of n
    # samples is within 4/√(2n) of σ (12 % for 600; measured within 2 %).
    assert c.rms == pytest.approx(NOISE, rel=4 / math.sqrt(2 * len(P)))


# ------------------------------------------------------------------ plots
def _is_png(path: Path) -> bool:
    return path.is_file() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_every_plot_writes_a_png(tmp_path: Path) -> None:
    log = square_run((5.0, 3.0, 0.0, 8.0))
    poly = fit_polygon(log.stack("u", "v")[:-1], tolerance=0.2 * MM)
    friction = edge_friction(poly, log)  # one edge without contact: no estimate drawn
    assert [e.n_points == 0 for e in friction].count(True) == 1
    wood = {"contour": "2.23", "filtered": "2.24", "force": "2.25", "band": "2.26"}
    paths = plots.plot_all_contour(log, tmp_path / "set", polygon=poly, friction=friction,
                                   numbers=wood)
    assert [p.name for p in paths] == [
        "fig_2_23_contour_forces.png", "fig_2_25_force.png", "fig_2_24_filtered_contour.png",
        "fig_2_26_force_band.png", "fig_2_31_polygon.png", "fig_2_32_2_33_friction.png"]
    # Without the report's numbers, the files are named by what they show.
    assert [p.name for p in plots.plot_all_contour(log, tmp_path / "plain")] == [
        "contour_forces.png", "force.png", "filtered_contour.png", "force_band.png"]
    a = np.linspace(0.0, 3.0, 300)
    crank = RunLog({"t": a, "x": 0.03 * np.cos(a), "y": 0.03 * np.sin(a),
                    "fx": -2 * np.sin(a), "fy": 2 * np.cos(a)}, {"force_setpoint": 2.0})
    circle = fit_circle(crank.stack("x", "y"))
    paths.append(plots.plot_crank(crank, tmp_path, circle))
    assert all(_is_png(p) for p in paths), paths


# ------------------------------------------------------------------ bad input
def test_bad_input_raises_typed_errors() -> None:
    log = square_run()
    with pytest.raises(InputShapeError, match=r"\(0,\).*N ≥ 2"):
        contour_stats(log.select(np.zeros(len(log), bool)))
    no_force = RunLog({k: v for k, v in log.columns.items() if k != "force"}, log.metadata)
    with pytest.raises(ConfigurationError, match="no column 'force'"):
        contour_stats(no_force)
    nan = RunLog({**log.columns, "force": np.full(len(log), np.nan)}, log.metadata)
    with pytest.raises(NonFiniteError, match="no finite value in 401 rows"):
        contour_stats(nan)
    with pytest.raises(ConfigurationError, match="contact_threshold") as info:
        contour_stats(RunLog(log.columns, {"force_setpoint": 5.0}))
    assert info.value.key == "contact_threshold"
    with pytest.raises(ConfigurationError, match=r"force_setpoint = -1 N must be > 0"):
        contour_stats(log, setpoint=-1.0)
    with pytest.raises(ConfigurationError, match=r"band \(7.5, 2.5\) N"):
        contour_stats(log, bands=((7.5, 2.5),))
    with pytest.raises(InputShapeError, match=r"\(2, 2\), expected \(N ≥ 3, 2\)"):
        fit_polygon(np.zeros((2, 2)))
    with pytest.raises(GeometryError, match="collinear"):
        fit_polygon(np.column_stack((np.linspace(0, 0.01, 50), np.zeros(50))), closed=True)
    with pytest.raises(ConfigurationError, match="tolerance = 0 m must be > 0"):
        fit_polygon(log.stack("u", "v"), tolerance=0.0)
    with pytest.raises(NonFiniteError):
        fit_circle([[0.0, 0.0], [1.0, np.nan], [0.0, 1.0]])
    with pytest.raises(GeometryError, match="collinear"):
        fit_circle([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])
    for err in (InputShapeError, ConfigurationError, NonFiniteError, GeometryError):
        assert issubclass(err, GauchePinError) and issubclass(err, ValueError)
