"""The real objects' imperfections (issue 11, item 2): the tip, the holder,
the texture, the friction map and static friction, the magnets.

Independent truths: the closed forms of each model (F/k, exp decay), finite
differences of the textured distance, the stick-slip of a dragged block
(peaks at μ_s·N, slips at μ·N), and runs of the contour task.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import gauche_pin as gp
from gauche_pin.errors import ConfigurationError
from gauche_pin.simulation import PlanarObjectContact
from gauche_pin.simulation.friction import BristleFriction
from gauche_pin.simulation.outline import contactor_coil, wooden_block
from gauche_pin.simulation.scene import ObjectScene
from gauche_pin.simulation.surface import Surface, SurfaceParams
from gauche_pin.tasks import load_task

I3 = pin.SE3.Identity()
STILL = np.zeros(6)
DT = 1e-3


def at_rest(contact: PlanarObjectContact, T: pin.SE3 = I3, steps: int = 3) -> np.ndarray:
    w = np.zeros(6)
    for _ in range(steps):
        w = contact.wrench(T, STILL, DT)
    return w


# -- the tip and the holder -------------------------------------------------------------


@pytest.mark.parametrize("radius", [0.5e-3, 2e-3])
def test_a_sharp_tip_loses_contact_at_a_convex_corner_and_a_2_mm_one_does_not(radius):
    """The wood's corner at (−30, −20) mm, 4 mm ahead of the start: the 5 N
    preload pushes the platform about 1.6 mm (§2.5.1.1's "perte de contact"
    at corners needs a tip smaller than that)."""
    task = load_task("contour_wood").replace(start=(-0.026, -0.0205 - radius), r_tool=radius,
                                             max_time=60.0, close_contour=False,
                                             stop_distance=0.012)
    result = task.run()
    true_normal = result.log["true_normal"]
    u = result.log["u"]
    assert u.min() < -0.030  # round the corner
    first = int(np.flatnonzero(true_normal > 1.0)[0])
    lost = int(np.count_nonzero(true_normal[first:] <= 0.0))
    if radius < 1e-3:
        assert lost > 5 and result.stats["n_losses"] >= 1, lost
    else:
        assert lost == 0 and result.stats["n_losses"] == 0, lost


def test_the_holder_deflects_by_force_over_stiffness_normally_and_laterally():
    """At rest the tool sits F_n/k_n into the face; held there and moved
    sideways by δ (stuck), the lateral force is k_lat·δ."""
    k_n, k_lat = 3e4, 1.5e4
    scene = ObjectScene("wooden_block", (0.0, -0.0215, 0.015), tool_stiffness=k_n,
                        holder_lateral_stiffness=k_lat, holder_lateral_damping=500.0)
    (contact,) = scene.contacts(gp.main_gauche())
    w = at_rest(contact)
    info = contact.info
    assert info.normal_force == pytest.approx(w[1], rel=1e-12)  # the face pushed along +y
    assert info.penetration == pytest.approx(info.normal_force / k_n, rel=1e-12)
    assert info.penetration == pytest.approx(0.0005, rel=1e-12)  # r − d = 2 − 1.5 mm
    delta = 2e-5  # the platform (and the face) 20 µm along +x, the tool stuck on it
    w = at_rest(contact, pin.SE3(np.eye(3), np.array([delta, 0.0, 0.0])), steps=1)
    assert not contact.info.sliding
    assert -w[0] == pytest.approx(k_lat * delta, rel=1e-9)  # the holder holds the object back
    assert contact.info.tangential_force / k_lat == pytest.approx(delta, rel=1e-9)


def test_an_unstable_lateral_damping_is_refused_naming_the_key():
    with pytest.raises(ConfigurationError, match="holder_lateral_damping"):
        ObjectScene("wooden_block", (0.0, -0.0215, 0.015), holder_lateral_stiffness=2e4,
                    holder_lateral_damping=10.0)
    with pytest.raises(ConfigurationError, match="holder_lateral_damping"):
        load_task("contour_wood").replace(holder_lateral_damping=10.0)


# -- texture ----------------------------------------------------------------------------


def test_roughness_has_its_rms_and_its_correlation_length():
    """Gaussian-filtered white noise of standard deviation ℓ has the
    autocorrelation exp(−τ²/(4ℓ²)): e^−1 at τ = 2ℓ. The 200 mm contour holds
    about 100 correlation lengths, so the estimate is within ±0.12
    (≈ 1/√(100/…) with margin; seeded)."""
    ell = 1e-3
    surf = Surface(wooden_block(), SurfaceParams(roughness=3e-5, roughness_length=ell, seed=4))
    h = surf.height
    assert float(np.sqrt(np.mean(h * h))) == pytest.approx(3e-5, rel=1e-12)
    ds = surf.perimeter / h.size
    lag = round(2 * ell / ds)
    rho = float(np.mean(h * np.roll(h, lag)) / np.mean(h * h))
    assert abs(rho - math.exp(-((lag * ds) ** 2) / (4 * ell * ell))) < 0.12, rho
    again = Surface(wooden_block(), SurfaceParams(roughness=3e-5, roughness_length=ell, seed=4))
    assert np.array_equal(again.height, h)  # seeded
    other = Surface(wooden_block(), SurfaceParams(roughness=3e-5, roughness_length=ell, seed=5))
    assert not np.array_equal(other.height, h)


def test_chips_are_dents_and_steps_are_plateaus_of_their_sizes():
    p = SurfaceParams(chips=25.0, chip_depth=2e-4, chip_width=2e-3, seed=1)
    surf = Surface(wooden_block(), p)
    h = surf.height
    assert h.max() == 0.0  # chips only take material away
    ds = surf.perimeter / h.size
    # the deepest point: a chip's bottom (overlaps would be deeper: none here)
    assert h.min() == pytest.approx(-2e-4, rel=(math.pi * ds / 2e-3) ** 2)
    dents = np.count_nonzero((h[1:] < 0) & (h[:-1] == 0))
    assert 1 <= dents <= 25 * surf.perimeter * 3  # a Poisson count, mean 5
    q = SurfaceParams(steps=20.0, step_height=1e-4, step_length=5e-3, step_ramp=2e-4, seed=2)
    steps = Surface(wooden_block(), q).height
    levels = steps / 1e-4
    whole = np.abs(levels - np.round(levels)) < 1e-9
    # off the ramps (2 × 0.2 mm per 2.5-7.5 mm plateau, about 4 plateaus) the
    # height is a whole number of step heights
    assert whole.mean() > 0.9 and np.count_nonzero(np.round(levels[whole]) != 0) > 0
    assert np.abs(np.diff(steps)).max() <= 1e-4 * ds / 2e-4 * (1 + 1e-9) * 2  # ramps' slope


def test_the_textured_contact_pushes_along_the_gradient_of_its_distance():
    """The normal is the finite-difference gradient of the textured distance
    (d − h(s)), and the force is k_n·(r − d + h). (The tool is put inside one
    interval of the profile's grid: the interpolated h has kinks at the nodes.)"""
    outline = wooden_block()
    surf = Surface(outline, SurfaceParams(waviness=1e-4, waviness_length=0.004, seed=3))
    contact = PlanarObjectContact(outline, [0.01232, -0.0215, 0.015], surface=surf)
    at_rest(contact)
    info = contact.info
    X, Y, Z = 0.01232, -0.0215, 0.015
    e = 1e-7
    dist = [surf._prism(X + dx, Y + dy, Z)[0]
            for dx, dy in ((e, 0), (-e, 0), (0, e), (0, -e))]
    grad = np.array([(dist[0] - dist[1]) / (2 * e), (dist[2] - dist[3]) / (2 * e), 0.0])
    grad /= np.linalg.norm(grad)
    # info.normal is the force direction on the platform: −(object → tool)
    np.testing.assert_allclose(-info.normal, grad, atol=1e-7)
    assert abs(grad[0]) > 1e-3  # the waviness does tilt it
    d = surf._prism(X, Y, Z)[0]
    assert info.penetration == pytest.approx(2e-3 - d, rel=1e-12)
    assert info.normal_force == pytest.approx(2e4 * (2e-3 - d), rel=1e-9)
    h = surf.at(surf.arclength(0, -1, X, -0.02))[0]
    assert h != 0.0
    assert d == pytest.approx(0.0015 - h, abs=1e-12)


def test_an_ideal_surface_changes_nothing():
    outline = contactor_coil()
    plain = PlanarObjectContact(outline, [0.001, -0.0145, 0.012])
    same = PlanarObjectContact(outline, [0.001, -0.0145, 0.012],
                               surface=Surface(outline, SurfaceParams()))
    assert same.surface is None
    T = pin.SE3(pin.rpy.rpyToMatrix(0.01, -0.02, 0.03), np.array([1e-4, -2e-4, 0.0]))
    tw = np.array([1e-4, 2e-4, 0.0, 0.001, 0.0, -0.002])
    for _ in range(5):
        assert np.array_equal(plain.wrench(T, tw, DT), same.wrench(T, tw, DT))


# -- friction map and static friction ---------------------------------------------------


def test_the_friction_map_scales_mu_along_the_contour():
    outline = wooden_block()
    surf = Surface(outline, SurfaceParams(friction_variation=0.3, seed=7))
    f = surf.friction_factor
    assert float(np.sqrt(np.mean((f - 1.0) ** 2))) == pytest.approx(0.3, rel=1e-12)  # none clipped
    assert f.min() >= 0.0
    contact = PlanarObjectContact(outline, [0.0123, -0.0215, 0.015], surface=surf)
    at_rest(contact)
    s = surf.arclength(0, -1, 0.0123, -0.02)
    assert contact.info.mu == pytest.approx(0.3 * surf.at(s)[2], rel=1e-12)


def drag(static_ratio: float, seconds: float = 6.0) -> np.ndarray:
    """A 1 kg block pressed with N = 10 N, μ = 0.3, dragged at 2 mm/s through
    a 2000 N/m spring: the spring's force [N] each 1 ms step (what a force
    sensor in the spring reads)."""
    m, N, mu, k_spring, speed = 1.0, 10.0, 0.3, 2000.0, 2e-3
    fr = BristleFriction(1, k_t=2e4, c_t=2 * math.sqrt(2e4 * m))
    x = v = 0.0
    out = []
    for i in range(round(seconds / DT)):
        pull = k_spring * (speed * i * DT - x)
        f0, _, _, _ = fr.update_point(0, (x, 0.0, 0.0), (v, 0.0, 0.0), mu * N, (0.0, 0.0, 1.0),
                                      None, None if static_ratio == 1.0
                                      else static_ratio * mu * N)
        v += DT * (pull + f0) / m
        x += DT * v
        out.append(pull)
    return np.array(out)


def test_static_friction_above_kinetic_gives_stick_slip_at_low_speed():
    """The spring's force climbs to μ_s·N = 4.5 N while the block sticks,
    then a slip drops it well below μ·N = 3 N, again and again; with μ_s = μ
    it settles at μ·N and stays within a tenth of a newton of it."""
    f = drag(1.5)[1000:]
    peaks = np.flatnonzero((f[1:-1] > f[:-2]) & (f[1:-1] >= f[2:]) & (f[1:-1] > 4.0)) + 1
    assert len(peaks) >= 4
    assert np.all(np.abs(f[peaks] - 4.5) < 0.01), f[peaks]  # the break: μ_s·N, to a step
    assert f.min() < 2.0
    steady = drag(1.0)[3000:]
    assert np.ptp(steady) < 0.2 and abs(steady.mean() - 3.0) < 0.01


def test_static_friction_keeps_the_bristle_passive():
    """A stuck point held up to μ_s·N then released stores at most
    ½(μ_s N)²/k and gives back less: the anchor only moves towards the point."""
    fr = BristleFriction(1, k_t=1e4, c_t=0.0)
    L, Ls = 3.0, 4.5
    energies = []
    for i in range(200):  # pulled steadily in x
        fr.update_point(0, (i * 1e-5, 0.0, 0.0), (0.0, 0.0, 0.0), L, (0.0, 0.0, 1.0), None, Ls)
        energies.append(fr.point_energy(0))
    peak = max(energies)
    assert peak <= 0.5 * Ls * Ls / 1e4 + 1e-15
    assert energies[-1] == pytest.approx(0.5 * L * L / 1e4, rel=1e-9)  # slipping at μ·N


# -- magnets ----------------------------------------------------------------------------


def test_the_magnet_pulls_the_object_onto_the_tool_on_its_edges_only():
    """Coil edge 15 (the left end face, x = −25.5 mm) carries a magnet, edge 0
    does not: across a 0.3 mm gap the pull is F·exp(−gap/λ), at contact F,
    and none off its edges."""
    outline = contactor_coil()
    surf = Surface(outline, SurfaceParams(magnet_edges=(5, 15), magnet_force=2.0,
                                          magnet_range=5e-4))
    x_face = float(outline.vertices[15][0])
    gap = 3e-4
    tool = [x_face - 2e-3 - gap, 0.0, 0.012]
    contact = PlanarObjectContact(outline, tool, surface=surf)
    w = at_rest(contact)
    assert not contact.info.active  # a pull across a gap is not a contact
    assert w[0] == pytest.approx(-2.0 * math.exp(-gap / 5e-4), rel=1e-9)  # towards the tool
    np.testing.assert_allclose(w[1:3], 0.0, atol=1e-15)
    touching = PlanarObjectContact(outline, [x_face - 1.8e-3, 0.0, 0.012], surface=surf)
    w = at_rest(touching)
    fn = touching.info.normal_force
    assert w[0] == pytest.approx(fn - 2.0, rel=1e-9)  # the spring's push less the pull
    plain_tool = [0.0, float(outline.vertices[0][1]) - 2.3e-3, 0.012]  # edge 0, no magnet
    assert np.all(at_rest(PlanarObjectContact(outline, plain_tool, surface=surf)) == 0.0)
    with pytest.raises(ConfigurationError, match="magnet_edges"):
        Surface(outline, SurfaceParams(magnet_edges=(16,), magnet_force=1.0))


def test_the_magnets_pull_is_the_gradient_of_its_potential():
    """The work of the pull from 2 mm to 0.2 mm equals F·λ·(e^{−0.2/λ} − e^{−2/λ})."""
    outline = contactor_coil()
    surf = Surface(outline, SurfaceParams(magnet_edges=(15,), magnet_force=2.0,
                                          magnet_range=5e-4))
    gaps = np.linspace(2e-3, 2e-4, 2001)
    pulls = np.array([surf.magnet_pull(15, g) for g in gaps])
    work = float(np.sum(0.5 * (pulls[1:] + pulls[:-1]) * -np.diff(gaps)))
    lam = 5e-4
    assert work == pytest.approx(2.0 * lam * (math.exp(-2e-4 / lam) - math.exp(-2e-3 / lam)),
                                 rel=1e-6)
