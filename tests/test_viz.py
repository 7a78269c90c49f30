"""Browser viewer (SPEC §8): the headless scene, replay, the 127.0.0.1 server, a real browser.

The scene is read from the viewer's scene cache (what a browser would hold),
so these tests need no browser but the last one, which loads the page in
headless Chromium and checks that the scene rendered.
"""

from __future__ import annotations

import asyncio
import http.client
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_poses

import gauche_pin as gp
from gauche_pin.errors import (
    ConfigurationError,
    InputShapeError,
    NonFiniteError,
    NotARotationError,
)
from gauche_pin.simulation import (
    Crank,
    ObjectScene,
    PlanarObjectContact,
    contactor_coil,
    wooden_block,
)
from gauche_pin.viz import MissingOptionalDependencyError, Viewer, ViewerClosedError, replay
from gauche_pin.viz.colours import COMPRESSION_THICKNESS, RAMP, force_colours
from gauche_pin.viz.contour import CHUNK
from gauche_pin.viz.meshes import convex_hull, polygon_area, prism, triangulate
from gauche_pin.viz.scene import CONTOUR, CRANK, FORCE, LEGS, OBJECT, PLATFORM, ROOT, TOOL

C0 = gp.main_gauche().nominal_pose.translation
TOOL_AT = C0 + np.array([0.03 + 0.002 - 1e-3, 0.0, 0.015])  # 1 mm into the block's sawn face


@pytest.fixture
def viewer() -> Any:
    with Viewer(open_server=False) as v:
        yield v


def positions(obj: dict[str, Any]) -> np.ndarray:
    """The (n, 3) vertex positions of a meshcat BufferGeometry object."""
    attr = obj["geometries"][0]["data"]["attributes"]["position"]
    return np.frombuffer(attr["array"].data, dtype=np.float32).reshape(-1, 3).astype(float)


def world(viewer: Viewer, path: str) -> np.ndarray:
    return viewer.scene.world_transform(path, ROOT)


# -- the headless scene ------------------------------------------------------------------


def test_scene_holds_the_platform_legs_and_base(viewer: Viewer, geometry: gp.Geometry) -> None:
    paths = set(viewer.scene.paths())
    expected = {f"{ROOT}/base/plate", f"{PLATFORM}/plate", f"{FORCE}/shaft", f"{FORCE}/head"}
    expected |= {f"{LEGS}/leg{i}" for i in range(1, 7)}
    expected |= {f"{ROOT}/base/joints/A{i}" for i in range(1, 7)}
    expected |= {f"{PLATFORM}/joints/B{i}" for i in range(1, 7)}
    assert expected <= paths
    # The root shifts the view by the nominal centre; joints sit where the geometry says.
    np.testing.assert_allclose(viewer.scene.transform(ROOT)[:3, 3], -C0)
    for i in range(6):
        np.testing.assert_allclose(world(viewer, f"{ROOT}/base/joints/A{i + 1}")[:3, 3],
                                   geometry.base_points[i])
    assert viewer.frames == 1  # the nominal pose, drawn on construction
    np.testing.assert_allclose(viewer.scene.transform(PLATFORM), geometry.nominal_pose.homogeneous)


def test_platform_and_legs_follow_the_pose(viewer: Viewer, geometry: gp.Geometry) -> None:
    for pose in random_poses(5, 11, geometry):
        viewer.draw(pose, np.zeros(6))
        np.testing.assert_allclose(viewer.scene.transform(PLATFORM), pose.homogeneous,
                                   atol=1e-15)
        B = pose.translation + geometry.platform_points @ pose.rotation.T
        for i in range(6):
            # The platform joints move with the platform node...
            np.testing.assert_allclose(world(viewer, f"{PLATFORM}/joints/B{i + 1}")[:3, 3], B[i],
                                       atol=1e-12)
            # ...and each leg's unit cylinder (axis y, centred) spans A_i → B_i.
            H = world(viewer, f"{LEGS}/leg{i + 1}")
            np.testing.assert_allclose((H @ [0, -0.5, 0, 1])[:3], geometry.base_points[i],
                                       atol=1e-12)
            np.testing.assert_allclose((H @ [0, 0.5, 0, 1])[:3], B[i], atol=1e-12)
            radial = np.linalg.norm(H[:3, [0, 2]], axis=0)
            np.testing.assert_allclose(radial, 0.004)  # [m], a leg in tension or at rest
            assert abs(np.dot(H[:3, 0], H[:3, 1])) < 1e-12  # a rotation times a scale
    assert viewer.frames == 6


def test_leg_colours_and_thickness_encode_the_force(viewer: Viewer) -> None:
    def colour(i: int) -> list[float]:
        return viewer.scene.property(f"{LEGS}/leg{i}", "color")

    pose = viewer.geometry.nominal_pose
    viewer.draw(pose, [0.0, 75.0, 150.0, 300.0, 1000.0, -300.0])
    np.testing.assert_allclose([colour(i)[:3] for i in range(1, 7)],
                               np.round(np.array([RAMP[0], RAMP[1], RAMP[2], RAMP[4], RAMP[4],
                                                  RAMP[4]]) * 255) / 255)
    assert all(colour(i)[3] == 1.0 for i in range(1, 7))
    # Compression (leg 6) is thicker; tension at the same |f| (leg 4) is not.
    r4 = np.linalg.norm(world(viewer, f"{LEGS}/leg4")[:3, 0])
    r6 = np.linalg.norm(world(viewer, f"{LEGS}/leg6")[:3, 0])
    assert r6 == pytest.approx(COMPRESSION_THICKNESS * r4)
    # Colours change with the force, and are only re-sent when they change.
    before = viewer.window.counts["set_property"]
    viewer.draw(pose, [0.0, 75.0, 150.0, 300.0, 1000.0, -300.0])
    assert viewer.window.counts["set_property"] == before
    viewer.draw(pose, [300.0, 75.0, 150.0, 300.0, 1000.0, -300.0])
    assert viewer.window.counts["set_property"] == before + 1
    assert colour(1)[:3] == [1.0, 0.0, 0.0]
    # The ramp is monotone from blue to red and symmetric in the sign.
    c = force_colours(np.linspace(0.0, 300.0, 61), 300.0)
    assert np.all(np.diff(c[:, 0]) >= 0) and np.all(np.diff(c[:, 2]) <= 0)
    np.testing.assert_array_equal(force_colours([-120.0], 300.0), force_colours([120.0], 300.0))
    # The range is the force sensors' (geometry.legs): a 150 N sensor is red at 150 N.
    assert viewer.force_range == viewer.geometry.legs.sensor_range == 300.0
    small = Viewer(viewer.geometry.with_legs(sensor_range=150.0), open_server=False)
    assert small.force_range == 150.0
    small.draw(pose, [150.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert small.scene.property(f"{LEGS}/leg1", "color")[:3] == [1.0, 0.0, 0.0]
    small.close()


def test_tool_object_and_force_arrow(viewer: Viewer) -> None:
    block = wooden_block()
    viewer.show_objects(block, TOOL_AT, r_tool=0.002)
    obj = viewer.scene.object(OBJECT)
    assert obj is not None and obj["object"]["type"] == "Mesh"
    V = positions(obj)  # platform frame: the outline's box and z band
    np.testing.assert_allclose(V.min(axis=0), [-0.03, -0.02, block.z_min], atol=1e-7)
    np.testing.assert_allclose(V.max(axis=0), [0.03, 0.02, block.z_max], atol=1e-7)
    np.testing.assert_allclose(viewer.scene.transform(TOOL)[:3, 3], TOOL_AT)
    tip = viewer.scene.object(f"{TOOL}/tip")
    assert tip is not None and tip["geometries"][0]["radius"] == 0.002
    # No force: the arrow is hidden. A force: shown at the tool, 1 cm per N.
    assert viewer.scene.property(FORCE, "visible") is False
    F = np.array([3.0, -4.0, 0.0])  # [N], |F| = 5 N
    viewer.draw(viewer.geometry.nominal_pose, np.zeros(6), F)
    assert viewer.scene.property(FORCE, "visible") is True
    H = world(viewer, FORCE)
    np.testing.assert_allclose(H[:3, 3], TOOL_AT)
    np.testing.assert_allclose(H[:3, 1], F / 5.0, atol=1e-12)
    shaft, head = world(viewer, f"{FORCE}/shaft"), world(viewer, f"{FORCE}/head")
    tip_point = (head @ [0, 0.5, 0, 1])[:3]
    np.testing.assert_allclose(tip_point, TOOL_AT + 0.01 * F, atol=1e-12)  # 5 cm long
    np.testing.assert_allclose((shaft @ [0, -0.5, 0, 1])[:3], TOOL_AT, atol=1e-12)
    viewer.draw(viewer.geometry.nominal_pose, np.zeros(6), None)
    assert viewer.scene.property(FORCE, "visible") is False


def test_contour_is_drawn_in_chunks_at_the_tool_height(viewer: Viewer) -> None:
    viewer.show_objects(wooden_block(), TOOL_AT)
    pose = pin.SE3(np.eye(3), C0 + [0.001, 0.0, -0.002])
    height = TOOL_AT[2] - pose.translation[2]  # the tool's z in the platform frame
    t = np.linspace(0.0, 2 * np.pi, 2 * CHUNK + 50)
    uv = np.column_stack([0.032 * np.cos(t), 0.022 * np.sin(t)])
    viewer.draw(pose, np.zeros(6), contour=uv)
    chunks = [p for p in viewer.scene.paths() if p.startswith(CONTOUR) and p.endswith("/line")]
    assert chunks == [f"{CONTOUR}/{k}/line" for k in range(3)]
    drawn = np.vstack([positions(viewer.scene.object(p))[(1 if k else 0):]  # type: ignore[arg-type]
                       for k, p in enumerate(chunks)])
    np.testing.assert_allclose(drawn[:, :2], uv, atol=1e-7)  # continuous, every point once
    np.testing.assert_allclose(drawn[:, 2], height, atol=1e-7)
    # One more point re-sends the open chunk only (its line and dots).
    before = viewer.window.counts["set_object"]
    viewer.draw(pose, np.zeros(6), contour=np.vstack([uv, [[0.033, 0.0]]]))
    assert viewer.window.counts["set_object"] == before + 2
    # A contour that does not extend the last one is redrawn from scratch.
    viewer.draw(pose, np.zeros(6), contour=uv[:10] + 0.001)
    lines = [p for p in viewer.scene.paths() if p.startswith(CONTOUR) and p.endswith("/line")]
    assert lines == [f"{CONTOUR}/0/line"]
    viewer.clear_contour()
    assert not [p for p in viewer.scene.paths() if p.startswith(CONTOUR)]


def test_contour_points_added_one_by_one(viewer: Viewer) -> None:
    """The tasks draw each cycle's traced point: the viewer keeps the trace."""
    viewer.show_objects(wooden_block(), TOOL_AT)
    pose = viewer.geometry.nominal_pose
    uv = np.column_stack([np.linspace(0.032, 0.0, 300), np.linspace(-0.022, 0.022, 300)])
    for point in uv:
        viewer.draw(pose, np.zeros(6), [0.0, 5.0, 0.0], point)
    lines = [p for p in viewer.scene.paths() if p.startswith(CONTOUR) and p.endswith("/line")]
    assert lines == [f"{CONTOUR}/0/line", f"{CONTOUR}/1/line"]
    tail = positions(viewer.scene.object(lines[-1]))  # type: ignore[arg-type]
    np.testing.assert_allclose(tail[-1], [0.0, 0.022, 0.015], atol=1e-7)
    viewer.draw(pose, np.zeros(6), None, [0.01, 0.0, 0.005])  # a 3-D point
    np.testing.assert_allclose(positions(viewer.scene.object(lines[-1]))[-1],  # type: ignore[arg-type]
                               [0.01, 0.0, 0.005], atol=1e-7)
    viewer.clear_contour()
    viewer.draw(pose, np.zeros(6), None, [0.01, 0.0])
    assert not [p for p in viewer.scene.paths() if p.startswith(CONTOUR)]  # one point: no line yet


def test_for_task_shows_the_task_scene() -> None:

    class Task:  # what Viewer.for_task uses of gauche_pin.tasks.Task
        def scene(self, geometry: gp.Geometry) -> ObjectScene:
            return ObjectScene("contactor_coil", tuple(TOOL_AT))

    with Viewer.for_task(Task(), open_server=False) as viewer:
        assert viewer.outline is not None and viewer.outline.name == "contactor coil"
        np.testing.assert_allclose(viewer.tool_position, TOOL_AT)
        assert viewer.scene.object(OBJECT) is not None
    with pytest.raises(ConfigurationError):
        Viewer.for_task(object(), open_server=False)


def test_crank_is_drawn(viewer: Viewer) -> None:
    centre = C0 + [0.05, 0.0, 0.0]
    crank = Crank(centre, radius=0.05)
    viewer.show_objects(crank=crank)
    ring = positions(viewer.scene.object(f"{CRANK}/circle"))  # type: ignore[arg-type]
    np.testing.assert_allclose(np.linalg.norm(ring - centre, axis=1), 0.05, rtol=1e-6)
    np.testing.assert_allclose(ring[:, 2], centre[2], atol=1e-6)
    pose = pin.SE3(np.eye(3), C0 + [0.01, 0.02, 0.0])
    viewer.draw(pose, np.zeros(6))
    H = world(viewer, f"{CRANK}/arm")
    np.testing.assert_allclose((H @ [0, -0.5, 0, 1])[:3], centre, atol=1e-12)
    np.testing.assert_allclose((H @ [0, 0.5, 0, 1])[:3], pose.translation, atol=1e-12)
    # With no tool, the force arrow starts at the handle.
    viewer.draw(pose, np.zeros(6), [0.0, 0.0, 2.0])
    np.testing.assert_allclose(world(viewer, FORCE)[:3, 3], pose.translation, atol=1e-12)


def test_bad_input_raises_typed_errors(viewer: Viewer) -> None:
    pose = viewer.geometry.nominal_pose
    bad = pin.SE3(np.eye(3), np.array([0.0, np.nan, 0.5]))
    with pytest.raises(NonFiniteError):
        viewer.draw(bad, np.zeros(6))
    with pytest.raises(NotARotationError):
        viewer.draw(np.diag([1.0, 1.0, 2.0, 1.0]), np.zeros(6))
    with pytest.raises(InputShapeError):
        viewer.draw(pose, np.zeros(5))
    with pytest.raises(NonFiniteError):
        viewer.draw(pose, [0, 0, 0, 0, 0, np.inf])
    with pytest.raises(InputShapeError):
        viewer.draw(pose, np.zeros(6), contour=np.zeros((4, 4)))
    with pytest.raises(ConfigurationError, match="tool"):
        viewer.draw(pose, np.zeros(6), [1.0, 0.0, 0.0])  # a force, but no tool shown
    with pytest.raises(ConfigurationError):
        viewer.show_objects(outline="wooden block")  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError):
        Viewer("main gauche", open_server=False)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError):
        Viewer(open_server=False, force_range=0.0)
    frames = viewer.frames
    viewer.close()
    with pytest.raises(ViewerClosedError):
        viewer.draw(pose, np.zeros(6))
    assert viewer.frames == frames and viewer.url is None


def test_missing_meshcat_raises_an_import_error_with_the_hint(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "meshcat", None)  # import meshcat now fails
    with pytest.raises(MissingOptionalDependencyError, match="pip install 'meshcat") as info:
        Viewer(open_server=False)
    assert isinstance(info.value, ImportError) and isinstance(info.value, gp.GauchePinError)
    assert info.value.package == "meshcat"


def test_meshes_triangulate_the_objects() -> None:
    for outline in (contactor_coil(), wooden_block(), gp.simulation.flat_spanner()):
        V = outline.vertices
        T = triangulate(V)
        assert T.shape == (len(V) - 2, 3)
        a, b, c = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
        areas = 0.5 * ((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
        assert np.all(areas > 0.0)  # counter-clockwise ears, no overlap as they sum to:
        assert areas.sum() == pytest.approx(polygon_area(V), rel=1e-12)
        points, faces = prism(V, outline.z_min, outline.z_max)
        p0, p1, p2 = (points[faces[:, k]] for k in range(3))
        volume = np.einsum("ij,ij->i", p0, np.cross(p1, p2)).sum() / 6.0  # outward faces
        assert volume == pytest.approx(outline.area * (outline.z_max - outline.z_min), rel=1e-9)
    hull = convex_hull(gp.main_gauche().platform_points[:, :2])
    assert len(hull) == 6 and polygon_area(hull) > 0.0
    merged = gp.main_gauche().platform_points[[0, 0, 2, 2, 4, 4], :2]  # a TSSM's triangle
    assert len(convex_hull(merged)) == 3


# -- live and replay -----------------------------------------------------------------------


def test_follow_draws_the_emulator_truth(viewer: Viewer) -> None:
    from gauche_pin.hardware import Emulator, preset

    contact = PlanarObjectContact(wooden_block(), TOOL_AT)
    emulator = Emulator(preset("ideal"), contacts=[contact], seed=3)
    stop = viewer.follow(emulator, every=0.005, max_rate=None)
    assert viewer.outline is contact.outline
    np.testing.assert_allclose(viewer.tool_position, TOOL_AT)
    emulator.advance(0.02)  # the tool pushes the platform away: still touching at 20 ms
    assert viewer.frames == 1 + 4
    truth = emulator.truth()
    np.testing.assert_allclose(viewer.scene.transform(PLATFORM), truth.pose.homogeneous)
    assert truth.contacts[0].active
    # The arrow shows the force on the tool (the contacts' force on the platform, reversed).
    F = -truth.contacts[0].force
    np.testing.assert_allclose(world(viewer, FORCE)[:3, 1], F / np.linalg.norm(F), atol=1e-9)
    line = positions(viewer.scene.object(f"{CONTOUR}/0/line"))  # type: ignore[arg-type]
    assert len(line) == 4
    np.testing.assert_allclose(line[-1], truth.pose.rotation.T @ (TOOL_AT - truth.pose.translation),
                               atol=1e-7)
    stop()
    emulator.advance(0.05)
    assert viewer.frames == 5


def test_follow_throttles_and_draws_the_last_sample_on_stop(viewer: Viewer) -> None:
    from gauche_pin.hardware import Emulator, preset

    emulator = Emulator(preset("ideal"), seed=1)
    stop = viewer.follow(emulator, every=0.001, max_rate=1e-3)  # one frame, then none
    emulator.advance(0.02)
    assert viewer.frames == 2
    stop()  # draws the last sample
    assert viewer.frames == 3
    np.testing.assert_allclose(viewer.scene.transform(PLATFORM), emulator.truth().pose.homogeneous)


class _Log:
    """A run log with the columns and metadata of gauche_pin.tasks.RunLog."""

    def __init__(self, columns: dict[str, np.ndarray], metadata: dict[str, Any]) -> None:
        self.columns, self.metadata = columns, metadata

    def __len__(self) -> int:
        return len(self.columns["t"])

    def __contains__(self, name: object) -> bool:
        return name in self.columns

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]


def synthetic_log(n: int = 40, seed: int = 5) -> _Log:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.016  # [s]
    th = np.linspace(0.0, np.pi, n)
    u, v = 0.032 * np.cos(th), 0.022 * np.sin(th)  # [m], the tool on the object
    p = TOOL_AT - np.column_stack([u, v, np.full(n, 0.015)])  # C, with the tool fixed
    r = rng.normal(0.0, 0.01, (n, 3))  # [rad]
    cols = {"t": t, "x": p[:, 0], "y": p[:, 1], "z": p[:, 2], "rx": r[:, 0], "ry": r[:, 1],
            "rz": r[:, 2], "u": u, "v": v, "fx": np.cos(th) * 5, "fy": np.sin(th) * 5,
            "fz": np.zeros(n)}
    for i in range(6):
        cols[f"f{i + 1}"] = rng.uniform(-300.0, 300.0, n)
    cols["u"][3] = np.nan  # a row without a contour point
    return _Log(cols, {"object": "wooden_block", "tool_position": TOOL_AT.tolist(),
                       "r_tool": 0.002})


def test_replay_draws_every_frame(viewer: Viewer) -> None:
    log = synthetic_log()
    n = len(log)
    assert replay(viewer, log, realtime=False) == n
    assert viewer.frames == 1 + n
    last = pin.SE3(pin.exp3(np.array([log["rx"][-1], log["ry"][-1], log["rz"][-1]])),
                   np.array([log["x"][-1], log["y"][-1], log["z"][-1]]))
    np.testing.assert_allclose(viewer.scene.transform(PLATFORM), last.homogeneous, atol=1e-12)
    assert viewer.outline is not None and viewer.outline.name == "wooden block"
    np.testing.assert_allclose(viewer.tool_position, TOOL_AT)
    line = positions(viewer.scene.object(f"{CONTOUR}/0/line"))  # type: ignore[arg-type]
    assert len(line) == n - 1  # every finite (u, v)
    np.testing.assert_allclose(line[-1, :2], [log["u"][-1], log["v"][-1]], atol=1e-7)
    assert viewer.scene.property(FORCE, "visible") is True
    colours = np.array([viewer.scene.property(f"{LEGS}/leg{i}", "color")[:3] for i in range(1, 7)])
    f = np.array([log[f"f{i}"][-1] for i in range(1, 7)])
    np.testing.assert_allclose(colours, np.round(force_colours(f, 300.0) * 255) / 255)


def test_replay_in_real_time_keeps_pace_and_ends_on_the_last_row(viewer: Viewer) -> None:
    log = synthetic_log(n=30)
    drawn = replay(viewer, log, speed=4.0, realtime=True, max_rate=1000.0)  # 0.12 s
    assert 1 <= drawn <= 30
    np.testing.assert_allclose(viewer.scene.transform(PLATFORM)[:3, 3],
                               [log["x"][-1], log["y"][-1], log["z"][-1]], atol=1e-12)
    with pytest.raises(ConfigurationError):
        replay(viewer, log, speed=0.0)
    log.columns["x"][2] = np.nan
    with pytest.raises(NonFiniteError, match="row 2"):
        replay(viewer, log, realtime=False)
    del log.columns["f3"]
    with pytest.raises(ConfigurationError, match="f3"):
        replay(viewer, log, realtime=False)


def test_replay_reads_a_saved_run_log(viewer: Viewer, tmp_path: Path) -> None:
    from gauche_pin.tasks.log import RunLog

    log = synthetic_log(n=12)
    RunLog(log.columns, log.metadata).save(tmp_path)
    assert replay(viewer, tmp_path, realtime=False) == 12
    np.testing.assert_allclose(viewer.scene.transform(PLATFORM)[:3, 3],
                               [log["x"][-1], log["y"][-1], log["z"][-1]], atol=1e-12)


# -- the optional import -------------------------------------------------------------------


def _python(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=False)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout.strip()


def test_core_and_emulator_never_import_meshcat() -> None:
    out = _python(
        "import importlib, pkgutil, sys\n"
        "import gauche_pin\n"
        "from gauche_pin.hardware import Emulator\n"
        "emu = Emulator.from_preset('shared_memory')\n"
        "emu.subscribe(lambda truth: None)\n"
        "emu.advance(0.05)\n"
        "for m in pkgutil.walk_packages(gauche_pin.__path__, 'gauche_pin.'):\n"
        "    if not m.name.startswith('gauche_pin.viz') and not m.name.endswith('__main__'):\n"
        "        importlib.import_module(m.name)\n"
        "print(sorted(m for m in ('meshcat', 'tornado') if m in sys.modules))\n"
        "import gauche_pin.viz\n"
        "print(sorted(m for m in ('meshcat', 'tornado', 'zmq', 'IPython') if m in sys.modules))\n")
    assert out.splitlines() == ["[]", "[]"]


# -- the server --------------------------------------------------------------------------


def _get(port: int, path: str, host: str | None = None) -> tuple[int, bytes]:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)  # no proxy
    try:
        conn.request("GET", path, headers={"Host": host or f"127.0.0.1:{port}"})
        response = conn.getresponse()
        return response.status, response.read()
    finally:
        conn.close()


def _listening(port: int) -> list[str]:
    """Local addresses (hex, as /proc/net/tcp* writes them) listening on ``port``."""
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        with open(table, encoding="ascii") as handle:
            for row in handle.read().splitlines()[1:]:
                local, state = row.split()[1], row.split()[3]
                address, hexport = local.split(":")
                if int(hexport, 16) == port and state == "0A":  # LISTEN
                    out.append(address)
    return out


async def _receive(url: str, n: int, **headers: str) -> list[dict[str, Any]]:
    import tornado.httpclient
    import tornado.websocket
    import umsgpack

    request = tornado.httpclient.HTTPRequest(url, headers=headers)
    ws = await tornado.websocket.websocket_connect(request)
    try:
        return [umsgpack.unpackb(await asyncio.wait_for(ws.read_message(), 10))
                for _ in range(n)]
    finally:
        ws.close()


def test_server_binds_127_0_0_1_checks_token_and_host_and_pushes_the_scene(
        geometry: gp.Geometry) -> None:
    import tornado.httpclient

    viewer = Viewer(geometry, open_server=True)
    server = viewer.server
    try:
        port = server.port
        assert port > 0 and server.address == ("127.0.0.1", port)
        if os.path.exists("/proc/net/tcp"):
            assert _listening(port) == ["0100007F"]  # 127.0.0.1 only: not 0.0.0.0, not [::]
        assert viewer.url == f"http://127.0.0.1:{port}/{server.token}/"
        token = server.token
        status, page = _get(port, f"/{token}/")
        assert status == 200 and b"main.min.js" in page and b"/ws" not in page.split(b"ws")[0]
        status, script = _get(port, f"/{token}/main.min.js")
        assert status == 200 and b"MeshCat" in script
        assert _get(port, f"/{token}/", host=f"localhost:{port}")[0] == 200
        for path in ("/", "/main.min.js", "/static/", f"/{token[:-1]}/", f"/x{token}/ws",
                     "/favicon.ico"):
            assert _get(port, path)[0] == 403, path
        for host in (f"evil.example:{port}", "127.0.0.1", f"127.0.0.1:{port + 1}"):
            assert _get(port, f"/{token}/", host=host)[0] == 403, host
        ws_url = f"ws://127.0.0.1:{port}/{token}/ws"
        with pytest.raises(tornado.httpclient.HTTPClientError, match="403"):
            asyncio.run(_receive(f"ws://127.0.0.1:{port}/nottoken/ws", 1))
        with pytest.raises(tornado.httpclient.HTTPClientError, match="403"):
            asyncio.run(_receive(ws_url, 1, Host=f"rebound.example:{port}"))
        with pytest.raises(tornado.httpclient.HTTPClientError, match="403"):
            asyncio.run(_receive(ws_url, 1, Origin="http://evil.example"))
        # A browser joining now gets the whole scene, in order.
        pose = random_poses(1, 2, geometry)[0]
        viewer.show_objects(wooden_block(), TOOL_AT)
        viewer.draw(pose, np.full(6, 100.0), [0.0, 5.0, 0.0])
        expected = [c for c, _ in server.scene.commands()]
        got = asyncio.run(_receive(ws_url, len(expected), Origin=f"http://127.0.0.1:{port}"))
        assert [(c["type"], c["path"]) for c in got] == [(c["type"], c["path"]) for c in expected]
        platform = next(c for c in got if c["type"] == "set_transform" and c["path"] == PLATFORM)
        np.testing.assert_allclose(np.reshape(platform["matrix"], (4, 4)).T, pose.homogeneous)
        assert server.n_connections == 1
    finally:
        viewer.close()
    assert not server.running and server.n_clients == 0
    assert not _listening(port)
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection(("127.0.0.1", port), timeout=2).close()


def test_server_pushes_live_frames_to_a_connected_browser(geometry: gp.Geometry) -> None:
    import tornado.websocket
    import umsgpack

    poses = random_poses(3, 4, geometry)

    async def client(url: str) -> list[np.ndarray]:
        ws = await tornado.websocket.websocket_connect(url)
        seen: list[np.ndarray] = []
        try:
            while len(seen) < len(poses):
                cmd = umsgpack.unpackb(await asyncio.wait_for(ws.read_message(), 10))
                if cmd["type"] == "set_transform" and cmd["path"] == PLATFORM:
                    H = np.reshape(cmd["matrix"], (4, 4)).T
                    if not np.allclose(H, geometry.nominal_pose.homogeneous):
                        seen.append(H)
        finally:
            ws.close()
        return seen

    with Viewer(geometry) as viewer:
        server = viewer.server

        async def run() -> list[np.ndarray]:
            task = asyncio.ensure_future(client(f"ws://127.0.0.1:{server.port}/{server.token}/ws"))
            await asyncio.get_running_loop().run_in_executor(None, server.wait_for_clients, 1, 10)
            for pose in poses:  # each frame waits for the last one to be sent
                viewer.draw(pose, np.zeros(6))
                await asyncio.sleep(0.05)
            return await task

        seen = asyncio.run(run())
    for H, pose in zip(seen, poses, strict=True):
        np.testing.assert_allclose(H, pose.homogeneous)
    assert not server.running


# -- a run drawn live (issue 10 item 12) -------------------------------------------------


def test_live_view_sends_at_most_rate_frames_per_robot_and_wall_second(viewer: Viewer) -> None:
    from gauche_pin.viz.live import LIVE_RATE

    pose = viewer.geometry.nominal_pose
    clocks = {"robot": 0.0, "wall": 0.0}
    live = viewer.live(lambda: clocks["robot"])
    live._wall = lambda: clocks["wall"]  # a wall clock the test drives
    start = viewer.frames
    for k in range(2000):  # 2 s of robot time in 1 ms cycles, the wall racing ahead
        clocks["robot"], clocks["wall"] = 1e-3 * k, 1.0 * k
        live.draw(pose, np.zeros(6), None, np.array([1e-5 * k, 0.0]))
    assert live.offered == 2000 and live.sent == viewer.frames - start
    assert 2 * LIVE_RATE <= live.sent <= 2 * LIVE_RATE + 1
    live.flush()  # the last offered frame, drawn at the end
    line = np.vstack([positions(viewer.scene.object(f"{CONTOUR}/{i}/line"))  # type: ignore[arg-type]
                      for i in range(viewer._contour.n_chunks)])
    assert len(np.unique(line[:, 0].round(9))) == 2000  # every point of the trace kept
    np.testing.assert_allclose(line[-1, :2], [1e-5 * 1999, 0.0], atol=1e-9)
    sent = live.sent
    for k in range(2000, 4000):  # the robot racing ahead of a 1 ms wall clock: 2 s of wall time
        clocks["robot"], clocks["wall"] = 1.0 * k, 2000.0 + 1e-3 * (k - 2000)
        live.draw(pose)
    assert 2 * LIVE_RATE <= live.sent - sent <= 2 * LIVE_RATE + 1
    with pytest.raises(ConfigurationError):
        viewer.live(lambda: 0.0, rate=0.0)


def test_a_task_run_draws_a_bounded_number_of_frames_per_robot_second() -> None:
    """`--view` drew every control cycle and made a run 2.4× slower; the
    run now sends at most LIVE_RATE frames per second of robot time (the
    headless viewer records every command sent), ending on its last pose."""
    from gauche_pin.tasks import load_task
    from gauche_pin.viz.live import LIVE_RATE

    task = load_task(Path(__file__).resolve().parents[1] / "controllers" / "contour_wood.toml"
                     ).replace(preset="ideal", max_time=3.0)
    with Viewer.for_task(task, open_server=False) as viewer:
        frames, transforms = viewer.frames, viewer.window.counts["set_transform"]
        result = task.run(viewer=viewer)
        drawn = viewer.frames - frames
        assert len(result.log) >= 250  # control cycles offered (10 ms each)
        assert 3 <= drawn <= LIVE_RATE * result.sim_time + 2, drawn
        per_frame = 1 + 6 + 3  # the platform, six legs, the arrow's three parts
        assert viewer.window.counts["set_transform"] - transforms <= per_frame * drawn
        last = result.log
        pose = pin.SE3(pin.exp3(np.array([last["rx"][-1], last["ry"][-1], last["rz"][-1]])),
                       np.array([last["x"][-1], last["y"][-1], last["z"][-1]]))
        np.testing.assert_allclose(viewer.scene.transform(PLATFORM), pose.homogeneous,
                                   atol=1e-9)


def test_a_port_that_cannot_be_bound_is_a_configuration_error() -> None:
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    try:
        with pytest.raises(ConfigurationError, match=r"cannot listen on .*--port") as info:
            Viewer(port=taken.getsockname()[1])
        assert info.value.key == "port"
    finally:
        taken.close()


def test_a_browser_tab_closed_mid_stream_is_dropped_quietly(
        caplog: pytest.LogCaptureFixture) -> None:
    """A tab closed while messages are in flight failed their writes, which
    asyncio reported as "Task exception was never retrieved ...
    WebSocketClosedError" tracebacks during the run."""
    import base64
    import gc
    import logging
    import struct

    caplog.set_level(logging.WARNING)
    with Viewer() as viewer:
        server = viewer.server
        rng = np.random.default_rng(0)
        for _ in range(3):  # three tabs, each closed abruptly with writes pending
            tab = socket.socket()
            tab.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # it reads nothing
            tab.connect(("127.0.0.1", server.port))
            key = base64.b64encode(os.urandom(16)).decode()
            tab.sendall((f"GET /{server.token}/ws HTTP/1.1\r\nHost: 127.0.0.1:{server.port}\r\n"
                         "Upgrade: websocket\r\nConnection: Upgrade\r\n"
                         f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
                         ).encode())
            assert tab.recv(12) == b"HTTP/1.1 101"
            assert server.wait_for_clients(1, 10)
            for _ in range(40):  # megabytes the tab never reads
                viewer.draw(viewer.geometry.nominal_pose, np.zeros(6),
                            contour=rng.uniform(-0.03, 0.03, (3000, 3)))
            time.sleep(0.3)  # the server's loop writes what the socket takes
            tab.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
            tab.close()  # a reset, as a killed tab
            deadline = time.monotonic() + 10
            while server.n_clients and time.monotonic() < deadline:
                viewer.draw(viewer.geometry.nominal_pose, np.zeros(6))
                time.sleep(0.01)
            assert server.n_clients == 0
            gc.collect()
    gc.collect()
    noisy = [r for r in caplog.records if r.levelno >= logging.WARNING]
    assert noisy == [], [r.getMessage()[:200] for r in noisy]


def test_run_view_keeps_serving_after_the_run_until_ctrl_c(tmp_path: Path) -> None:
    """`gauche-pin run --view` closed the page as the run ended; with
    --keep-open it serves until Ctrl-C (a terminal does without it), on
    --port, and --no-browser opens no browser."""
    import selectors
    import signal

    free = socket.socket()
    free.bind(("127.0.0.1", 0))
    port = free.getsockname()[1]
    free.close()
    opened = tmp_path / "browser-opened"
    browser = tmp_path / "browser.sh"  # what webbrowser would run ($BROWSER)
    browser.write_text(f"#!/bin/sh\ntouch {opened}\n")
    browser.chmod(0o755)
    proc = subprocess.Popen(
        [sys.executable, "-m", "gauche_pin.cli", "run", "contour_wood", "--max-time", "3",
         "--preset", "ideal", "--quiet", "--view", "--no-browser", "--keep-open", "--port",
         str(port)], cwd=tmp_path, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, env={**os.environ, "BROWSER": str(browser)},
        # Ctrl-C as a terminal delivers it: a suite launched as a background
        # job (`cmd &` in a script) ignores SIGINT, and a child inherits that.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        assert proc.stderr is not None
        lines: list[str] = []
        with selectors.DefaultSelector() as sel:
            sel.register(proc.stderr, selectors.EVENT_READ)
            deadline = time.monotonic() + 120
            while not any("Ctrl-C" in line for line in lines) and time.monotonic() < deadline:
                if sel.select(timeout=1.0):
                    line = proc.stderr.readline()
                    if not line:
                        break
                    lines.append(line)
        waiting = next((line for line in lines if "Ctrl-C" in line), None)
        assert waiting is not None, "".join(lines)
        token = waiting.split(f"http://127.0.0.1:{port}/")[1].split("/")[0]
        assert _get(port, f"/{token}/")[0] == 200  # the run is over, the page is up
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "written to runs/wood/001/" in out
    assert not opened.exists()
    assert not _listening(port)


def test_the_browser_opens_unless_no_browser(monkeypatch: pytest.MonkeyPatch) -> None:
    import argparse
    import webbrowser

    from gauche_pin.cli import runs

    calls: list[str] = []
    monkeypatch.setattr(webbrowser, "open", lambda url, new=0: calls.append(url) or True)
    for no_browser in (False, True):
        args = argparse.Namespace(view=True, port=None, no_browser=no_browser)
        with runs._viewer(args) as viewer:
            assert viewer.server.running
    assert len(calls) == 1 and calls[0].startswith("http://127.0.0.1:")


# -- a real browser ------------------------------------------------------------------------

CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--enable-unsafe-swiftshader",
                  "--window-size=800,600", "--hide-scrollbars")


def test_headless_chromium_renders_the_scene(tmp_path: Path) -> None:
    """The page loads, connects its websocket and renders the legs: all six
    are drawn red (300 N), and the meshcat page has no red of its own."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed: .ci/run installs it (apt-get install chromium)")
        pytest.skip("chromium is not installed (CI installs it: apt-get install chromium)")
    from PIL import Image  # Pillow comes with meshcat

    with Viewer() as viewer:
        viewer.draw(viewer.geometry.nominal_pose, np.full(6, 300.0))
        red = 0
        for attempt in range(3):  # SwiftShader is slow on a loaded machine
            shot = tmp_path / f"shot{attempt}.png"
            with tempfile.TemporaryDirectory() as profile:
                subprocess.run([exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}",
                                f"--virtual-time-budget={4000 * (attempt + 1)}",
                                f"--screenshot={shot}", str(viewer.url)],
                               capture_output=True, timeout=120, check=False)
            if shot.exists():
                rgb = np.asarray(Image.open(shot).convert("RGB")).astype(int)
                red = int(((rgb[..., 0] > 150) & (rgb[..., 1] < 90) & (rgb[..., 2] < 90)).sum())
                if red > 400:
                    break
        assert viewer.server.n_connections >= 1  # the page's websocket connected
    assert red > 400, f"the screenshot shows {red} red pixels: the legs did not render"
