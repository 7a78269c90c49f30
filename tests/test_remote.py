"""The wire protocol, the robot server and RemoteRobot (hardware/protocol.py,
streams.py, served.py, server.py, session.py, link.py, remote.py).

The key property is lock-step determinism: a loop on a RemoteRobot gives the
same readings and orders, bit for bit, as the same loop on an in-process
emulator with the same seed, for the presets that quantise what the wire
carries.
"""

from __future__ import annotations

import errno
import gc
import json
import logging
import os
import selectors
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
import tty
import zlib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from gauche_pin import main_gauche
from gauche_pin.cli import main
from gauche_pin.control import JointPositionController
from gauche_pin.errors import (
    ConfigurationError,
    ContactNotFoundError,
    LinkError,
    LinkTimeoutError,
    ProtocolError,
    RobotClosedError,
    StrokeLimitError,
    TruthUnavailableError,
)
from gauche_pin.hardware import Emulator, RemoteRobot, RobotServer, SupportsTruth, truth_of
from gauche_pin.hardware.descriptions import (
    geometry_fingerprint,
    geometry_from_dict,
    geometry_to_dict,
    truth_from_dict,
    truth_to_dict,
)
from gauche_pin.hardware.protocol import (
    HEADER,
    MAGIC,
    MAX_PAYLOAD,
    VERSION,
    Msg,
    Sample,
    check_position_counts,
    check_velocity_units,
    decode_ack,
    decode_advance,
    decode_error,
    decode_frame,
    decode_json,
    decode_order,
    decode_sample,
    decode_truth_request,
    encode_ack,
    encode_advance,
    encode_error,
    encode_frame,
    encode_json,
    encode_order,
    encode_sample,
    encode_truth_request,
)
from gauche_pin.hardware.server import MAX_HELLO, MAX_PENDING
from gauche_pin.hardware.streams import FdStream, SocketStream, read_frame
from gauche_pin.tasks import load_task

ROOT = Path(__file__).resolve().parents[1]
CONTOUR = ROOT / "controllers" / "contour_wood.toml"
LEGS = main_gauche().legs


def raw_frame(kind: int, seq: int, payload: bytes = b"", version: int = VERSION,
              magic: bytes = MAGIC) -> bytes:
    """A frame built by hand (any type, version or magic), CRC correct."""
    head = HEADER.pack(magic, version, kind, seq, len(payload)) + payload
    return head + struct.pack("<I", zlib.crc32(head))


def a_sample(seed: int = 0) -> Sample:
    rng = np.random.default_rng(seed)
    return Sample(123456789012, 123456789000, time.monotonic_ns(),
                  rng.integers(0, 4096, 6), rng.integers(-2048, 2048, 6),
                  rng.random(6) < 0.5, rng.random(6) < 0.5, rng.random(6) < 0.5)


# -- frames and payloads ---------------------------------------------------------------


def test_frames_and_payloads_round_trip():
    for kind in Msg:
        for payload in (b"", b"x", bytes(range(256)) * 3):
            frame = decode_frame(encode_frame(kind, 4000000000, payload))
            assert (frame.kind, frame.seq, frame.payload) == (kind, 4000000000, payload)
    s = a_sample()
    back = decode_sample(encode_sample(s))
    for name in ("tick", "sample_tick", "sent_ns"):
        assert getattr(back, name) == getattr(s, name)
    for name in ("length_counts", "force_counts", "stalled", "slipped", "saturated"):
        assert np.array_equal(getattr(back, name), getattr(s, name))
    units = np.array([-2047, -1, 0, 1, 2047, 1000])
    assert np.array_equal(decode_order(encode_order(units)), units)
    assert decode_ack(encode_ack(2**40, True, 7)) == (2**40, True, 7)
    assert decode_ack(encode_ack(5, False, 0)) == (5, False, 0)
    assert decode_advance(encode_advance(60000)) == 60000
    assert decode_truth_request(encode_truth_request(2)) == 2
    assert decode_json(encode_json({"a": [1.0, 0.1, 1e-300]})) == {"a": [1.0, 0.1, 1e-300]}
    assert decode_error(encode_error("range", "leg 3: 5000 units ±2047")) == (
        "range", "leg 3: 5000 units ±2047")


def test_a_worked_frame_matches_the_documentation():
    """The hex example of docs/protocol.md: ADVANCE of 16 ticks, sequence 7."""
    frame = encode_frame(Msg.ADVANCE, 7, encode_advance(16))
    assert frame.hex(" ") == ("4d 47 01 08 07 00 00 00 08 00 00 00 "
                              "10 00 00 00 00 00 00 00 "
                              + " ".join(f"{b:02x}" for b in frame[-4:]))
    doc = (ROOT / "docs" / "protocol.md").read_text(encoding="utf-8")
    assert frame.hex(" ") in doc


@pytest.mark.parametrize("data, code", [
    (encode_frame(Msg.READ, 1)[:-1], "truncated"),
    (encode_frame(Msg.READ, 1)[:5], "truncated"),
    (b"XY" + encode_frame(Msg.READ, 1)[2:], "magic"),
    (raw_frame(Msg.READ, 1, version=VERSION + 1), "version"),
    (encode_frame(Msg.READ, 1) + b"\0", "length"),
    (HEADER.pack(MAGIC, VERSION, Msg.HELLO, 1, MAX_PAYLOAD + 1), "length"),
    (encode_frame(Msg.HELLO, 1, b"{}")[:-1] + b"\0", "checksum"),
    (raw_frame(99, 1), "unknown_type"),
], ids=["short", "header only", "magic", "version", "extra byte", "oversized", "checksum",
        "unknown type"])
def test_each_frame_error_has_its_code(data, code):
    with pytest.raises(ProtocolError) as info:
        decode_frame(data)
    assert info.value.code == code


@pytest.mark.parametrize("call, code", [
    (lambda: decode_sample(b"\0" * 10), "length"),
    (lambda: decode_order(b"\0" * 23), "length"),
    (lambda: decode_ack(b""), "length"),
    (lambda: decode_advance(b"\0" * 4), "length"),
    (lambda: decode_error(b"\x09ab"), "length"),
    (lambda: encode_frame(Msg.HELLO, 1, b"\0" * (MAX_PAYLOAD + 1)), "length"),
    (lambda: encode_frame(Msg.READ, 2**32), "range"),
    (lambda: encode_order([2**31, 0, 0, 0, 0, 0]), "range"),
    (lambda: decode_truth_request(b"\x03"), "range"),
    (lambda: check_velocity_units(np.array([0, 0, 2048, 0, 0, 0]), LEGS), "range"),
    (lambda: check_position_counts(np.array([0, -1, 0, 0, 0, 0]), LEGS), "range"),
    (lambda: check_position_counts(np.array([0, 0, 0, 0, 0, 4096]), LEGS), "range"),
    (lambda: decode_json(b"{"), "json"),
    (lambda: decode_json(b"[1]"), "json"),
    (lambda: decode_json(b"\xff"), "json"),
    (lambda: decode_json(b"[" * 60000), "json"),
    (lambda: geometry_from_dict({"name": "x"}), "json"),
    (lambda: truth_from_dict([]), "json"),
], ids=["sample size", "order size", "ack size", "advance size", "error size", "payload size",
        "sequence", "int32", "truth request", "velocity", "negative count", "count",
        "bad json", "not an object", "not utf-8", "nesting bomb", "geometry", "truth"])
def test_each_payload_error_has_its_code(call, code):
    with pytest.raises(ProtocolError) as info:
        call()
    assert info.value.code == code


def test_range_errors_name_the_value_and_the_limit():
    with pytest.raises(ProtocolError, match=r"leg 3: 5000 units .*±2047"):
        check_velocity_units(np.array([0, 0, 5000, 0, 0, 0]), LEGS)
    with pytest.raises(ProtocolError, match=r"leg 6: 4096 counts .*\[0, 4095\]"):
        check_position_counts(np.array([0, 0, 0, 0, 0, 4096]), LEGS)


def test_a_frame_incomplete_past_its_timeout_or_at_the_end_is_truncated():
    a, b = socket.socketpair()
    with a, b:
        frame = encode_frame(Msg.HELLO, 1, b'{"protocol": 1}')
        a.sendall(frame[:9])
        start = time.monotonic()
        with pytest.raises(ProtocolError) as info:
            read_frame(SocketStream(b), idle_timeout=1.0, frame_timeout=0.2)
        assert info.value.code == "truncated"
        assert 0.15 < time.monotonic() - start < 2.0
        a.sendall(frame[:20])
        a.shutdown(socket.SHUT_WR)
        with pytest.raises(ProtocolError, match="stream ended") as info:
            read_frame(SocketStream(b), frame_timeout=1.0)
        assert info.value.code == "truncated"
    a, b = socket.socketpair()
    with a, b:
        with pytest.raises(TimeoutError):  # nothing started: idle, not truncated
            read_frame(SocketStream(b), idle_timeout=0.05)
        a.close()
        assert read_frame(SocketStream(b), idle_timeout=1.0) is None


def test_frames_cross_a_pty_as_over_a_serial_line():
    master, slave = os.openpty()
    tty.setraw(slave)
    writer, reader = FdStream(master), FdStream(slave)
    try:
        frames = [encode_frame(Msg.SAMPLE, 0, encode_sample(a_sample(k))) for k in range(5)]
        writer.write(b"".join(frames), timeout=2.0)
        for data in frames:
            assert read_frame(reader, idle_timeout=2.0) == decode_frame(data)
        with pytest.raises(TimeoutError):
            read_frame(reader, idle_timeout=0.05)
        reader.shutdown()  # from any thread: a blocked reader sees the end of the stream
        assert read_frame(reader, idle_timeout=2.0) is None
    finally:
        writer.close()
        reader.close()


def test_the_link_errors_pickle():
    import pickle

    for err in (LinkError("lost", "tcp://127.0.0.1:1", "busy"),
                LinkTimeoutError("no reply", "tcp://127.0.0.1:1", 2.5),
                RobotClosedError("remote"), ProtocolError("range", "5000 units, ±2047"),
                TruthUnavailableError("tcp://127.0.0.1:1", "truth")):
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is type(err) and str(back) == str(err)
        assert back.__dict__.keys() >= {"robot", "reason"} or hasattr(back, "code") \
            or hasattr(back, "what")
    assert issubclass(TruthUnavailableError, AttributeError)
    assert issubclass(LinkTimeoutError, TimeoutError) and issubclass(LinkError, ConnectionError)


def test_descriptions_cross_bit_for_bit():
    for g in (main_gauche(), main_gauche(as_printed=True)):
        back = geometry_from_dict(json.loads(json.dumps(geometry_to_dict(g))))
        assert back == g and geometry_fingerprint(back) == geometry_fingerprint(g)
    assert geometry_fingerprint(main_gauche()) != geometry_fingerprint(
        main_gauche(as_printed=True))
    emu = load_task(CONTOUR).make_robot()
    emu.command_velocity(np.full(6, -0.002))
    emu.advance(3.0)
    truth = emu.truth()
    back = truth_from_dict(json.loads(json.dumps(truth_to_dict(truth))))
    assert np.array_equal(back.pose.homogeneous, truth.pose.homogeneous)
    for name in ("twist", "leg_lengths", "leg_forces", "jack_rates", "stalled"):
        assert np.array_equal(getattr(back, name), getattr(truth, name))
    assert back.contacts[0].normal_force == truth.contacts[0].normal_force
    assert np.array_equal(back.contacts[0].point, truth.contacts[0].point, equal_nan=True)


def test_length_counts_are_the_one_conversion_of_lengths():
    lo, hi = LEGS.stroke
    rho = np.array([lo - 0.01, lo, lo + 0.5 * LEGS.length_count + 1e-9, 0.47, hi, hi + 1.0])
    counts = LEGS.length_counts(rho)
    assert counts.dtype == np.int64
    assert counts.tolist() == [0, 0, 1, round((0.47 - lo) / LEGS.length_count), 4095, 4095]
    emu = Emulator.from_preset("shared_memory")  # quantize_lengths: orders in counts
    status = emu.command_position([0.47123, 0.48, 0.49, 0.5, 0.51, 0.52])
    expected = LEGS.lengths_from_counts(LEGS.length_counts(status.requested))
    assert np.array_equal(status.sent, expected)
    ideal = Emulator.from_preset("ideal")
    assert np.array_equal(ideal.command_position(status.requested).sent, status.requested)
    reading = emu.read()
    assert np.array_equal(reading.leg_length_counts, LEGS.length_counts(emu.truth().leg_lengths))
    assert np.array_equal(reading.leg_lengths, LEGS.lengths_from_counts(
        reading.leg_length_counts))


# -- bad input on the wire ---------------------------------------------------------------


@pytest.fixture
def server():
    emu = Emulator.from_preset("shared_memory", seed=7)
    with RobotServer(emu, frame_timeout=0.3, hello_timeout=3.0) as srv:
        yield srv


def connect(srv: RobotServer) -> socket.socket:
    return socket.create_connection(("127.0.0.1", srv.port), timeout=5.0)


def hello(sock: socket.socket, token: str) -> dict:
    sock.sendall(encode_frame(Msg.HELLO, 1, encode_json({"protocol": VERSION,
                                                          "token": token})))
    frame = read_frame(SocketStream(sock), idle_timeout=5.0)
    assert frame is not None and frame.kind == Msg.WELCOME and frame.seq == 1
    return decode_json(frame.payload)


def expect_error_and_close(sock: socket.socket, code: str) -> str:
    """The next frame is ERROR ``code``; then the server closes the connection."""
    stream = SocketStream(sock)
    frame = read_frame(stream, idle_timeout=5.0)
    assert frame is not None and frame.kind == Msg.ERROR
    got, text = decode_error(frame.payload)
    assert got == code, text
    assert read_frame(stream, idle_timeout=5.0) is None  # closed by the server
    return text


def still_serves(srv: RobotServer) -> None:
    with RemoteRobot(srv.address, srv.token) as robot:
        robot.advance(robot.link_period)
        assert robot.read().leg_length_counts.shape == (6,)
    deadline = time.monotonic() + 5.0
    while srv.active and time.monotonic() < deadline:
        time.sleep(0.01)


def _ok_hello(token: str) -> bytes:
    return encode_frame(Msg.HELLO, 1, encode_json({"protocol": VERSION, "token": token}))


BEFORE_HELLO = {
    "truncated": (lambda t: _ok_hello(t)[:-5], "truncated", ""),
    "wrong token": (lambda t: _ok_hello("not-the-token"), "token", "token"),
    "unknown message": (lambda t: raw_frame(42, 1), "unknown_type", "42"),
    "bad checksum": (lambda t: _ok_hello(t)[:-1] + bytes([_ok_hello(t)[-1] ^ 1]), "checksum",
                     "CRC"),
    "bad magic": (lambda t: b"GET / HTTP/1.1\r\n\r\n", "magic", "b'GE'"),
    "old version": (lambda t: encode_frame(Msg.HELLO, 1, encode_json(
        {"protocol": 0, "token": t})), "version", "protocol 0"),
    "order first": (lambda t: encode_frame(Msg.VELOCITY, 1, encode_order([0] * 6)),
                    "unexpected", "HELLO"),
    "nesting bomb": (lambda t: encode_frame(Msg.HELLO, 1, b"[" * 60000), "length",
                     str(MAX_HELLO)),
    "nesting bomb within the limit": (lambda t: encode_frame(Msg.HELLO, 1, b"[" * 1020),
                                      "json", "nested too deep"),
    "hello numbered 0": (lambda t: encode_frame(Msg.HELLO, 0, encode_json(
        {"protocol": VERSION, "token": t})), "unexpected", "sequence number 0"),
}


@pytest.mark.parametrize("case", sorted(BEFORE_HELLO))
def test_bad_input_before_hello_is_refused_and_the_server_goes_on(server, case):
    make, code, named = BEFORE_HELLO[case]
    with connect(server) as sock:
        sock.sendall(make(server.token))
        assert named in expect_error_and_close(sock, code)
    still_serves(server)


IN_SESSION = {
    "velocity beyond the DAC": (Msg.VELOCITY, encode_order([0, 0, 0, 0, 5000, 0]), "range",
                                ["5000", "2047"]),
    "position beyond the ADC": (Msg.POSITION, encode_order([0, 0, 4096, 0, 0, 0]), "range",
                                ["4096", "4095"]),
    "negative position": (Msg.POSITION, encode_order([-3, 0, 0, 0, 0, 0]), "range",
                          ["-3", "[0, 4095]"]),
    "oversized advance": (Msg.ADVANCE, encode_advance(2**40), "range",
                          [str(2**40), "60000"]),
    "short order": (Msg.VELOCITY, b"\0" * 10, "length", ["24", "10"]),
    "reply as request": (Msg.SAMPLE, encode_sample(a_sample()), "unexpected", ["SAMPLE"]),
    "second hello": (Msg.HELLO, b"{}", "unexpected", ["HELLO"]),
    "request numbered 0": (Msg.READ, b"", "unexpected", ["READ", "sequence number 0"]),
}


@pytest.mark.parametrize("case", sorted(IN_SESSION))
def test_bad_input_in_a_session_is_refused_and_the_server_goes_on(server, case):
    kind, payload, code, named = IN_SESSION[case]
    with connect(server) as sock:
        assert hello(sock, server.token)["watchdog_ticks"] == 0  # lock-step: none
        sock.sendall(encode_frame(kind, 0 if "numbered 0" in case else 2, payload))
        text = expect_error_and_close(sock, code)
        assert all(n in text for n in named), text
    still_serves(server)


def test_a_frame_corrupted_in_a_session_is_refused(server):
    with connect(server) as sock:
        hello(sock, server.token)
        good = encode_frame(Msg.VELOCITY, 2, encode_order([1, 2, 3, 4, 5, 6]))
        sock.sendall(good[:14] + bytes([good[14] ^ 0x10]) + good[15:])
        expect_error_and_close(sock, "checksum")
        sock2 = connect(server)
        with sock2:
            hello(sock2, server.token)
            sock2.sendall(encode_frame(Msg.READ, 2)[:-2])
            expect_error_and_close(sock2, "truncated")
    still_serves(server)


def test_the_client_gets_typed_link_errors(server):
    with pytest.raises(LinkError) as info:
        RemoteRobot(server.address, "wrong-token")
    assert info.value.reason == "token"
    first = RemoteRobot(server.address, server.token)
    with pytest.raises(LinkError) as info:
        RemoteRobot(server.address, server.token)
    assert info.value.reason == "busy"
    first.close()
    still_serves(server)
    with pytest.raises(LinkError) as info:
        RemoteRobot(server.address, server.token, geometry=main_gauche(as_printed=True))
    assert info.value.reason == "geometry"
    with socket.socket() as unused:
        unused.bind(("127.0.0.1", 0))
        port = unused.getsockname()[1]
    with pytest.raises(LinkError) as info:
        RemoteRobot(f"tcp://127.0.0.1:{port}", "token")
    assert info.value.reason == "refused"
    for address in ("127.0.0.1:80", "tcp://127.0.0.1", "tcp://127.0.0.1:0", 5):
        with pytest.raises(ConfigurationError):
            RemoteRobot(address, "token")
    emu = Emulator.from_preset("ideal")
    with pytest.raises(ConfigurationError, match="this machine only"):
        RobotServer(emu, host="0.0.0.0")
    with pytest.raises(ConfigurationError):
        RobotServer(emu, mode="fast")  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="port"):
        RobotServer(emu, port=server.port)


def test_a_lost_or_silent_robot_raises_link_errors():
    emu = Emulator.from_preset("shared_memory", seed=3)
    srv = RobotServer(emu).start()
    robot = RemoteRobot(srv.address, srv.token)
    srv.close()  # the robot goes away
    with pytest.raises(LinkError) as info:
        robot.advance(robot.link_period)
    assert info.value.reason == "closed"
    with pytest.raises(LinkError):
        robot.read()
    robot.close()  # nothing to send: closes without raising
    assert robot.closed
    with socket.create_server(("127.0.0.1", 0)) as silent:  # accepts, never answers
        port = silent.getsockname()[1]
        start = time.monotonic()
        with pytest.raises(LinkTimeoutError) as timeout:
            RemoteRobot(f"tcp://127.0.0.1:{port}", "token", timeout=0.3)
        assert timeout.value.reason == "timeout" and time.monotonic() - start < 3.0


def test_a_server_may_withhold_the_truth():
    emu = Emulator.from_preset("shared_memory", seed=2)
    with RobotServer(emu, truth=False) as srv, RemoteRobot(srv.address, srv.token) as robot:
        assert isinstance(robot, SupportsTruth) and not robot.has_truth
        assert truth_of(robot) is None
        with pytest.raises(TruthUnavailableError):
            robot.truth()
        with pytest.raises(TruthUnavailableError):
            robot.true_force_calibration  # noqa: B018
        with pytest.raises(ConfigurationError, match="exact"):
            load_task(CONTOUR).prepare(robot)
        # 0.5 s ends before the first contact: the run refuses to analyse
        # it, and carries its log.
        with pytest.raises(ContactNotFoundError) as info:
            load_task(CONTOUR).replace(calibration="none", max_time=0.5).run(robot=robot)
        assert np.isnan(info.value.log.columns["true_normal"]).all()


# -- lock-step determinism -----------------------------------------------------------------


def _joint_position_loop(robot, cycles: int, between=None) -> list[tuple]:
    g = robot.geometry
    goal = g.leg_lengths(pin.SE3(pin.exp3(np.array([0.0, 0.03, 0.02])),
                                 g.nominal_pose.translation + (0.01, -0.01, 0.015)))
    controller = JointPositionController.from_params(
        g, target=tuple(goal), limits={"period": robot.link_period,
                                       "latency": robot.order_latency})
    out = []
    for k in range(cycles):
        if k == cycles // 3:  # a table loaded while a sample is in flight
            robot.set_force_calibration(robot.true_force_calibration)
        reading = robot.read()
        command = controller.update(reading)
        status = robot.command_velocity(command.rho_dot)
        out.append((robot.time, reading, command.rho_dot, status, robot.lost_orders))
        if between is not None:
            between(k)
        robot.advance(robot.link_period)
    return out


def assert_same_runs(local: list[tuple], far: list[tuple]) -> None:
    for (t1, r1, c1, s1, l1), (t2, r2, c2, s2, l2) in zip(local, far, strict=True):
        assert t1 == t2 and r1.t == r2.t and l1 == l2
        for name in ("leg_lengths", "leg_forces", "leg_length_counts", "leg_force_counts",
                     "force_saturated", "stalled", "slipped"):
            assert np.array_equal(getattr(r1, name), getattr(r2, name)), name
        assert np.array_equal(c1, c2)
        assert (s1.t, s1.kind, s1.dropped) == (s2.t, s2.kind, s2.dropped)
        assert np.array_equal(s1.sent, s2.sent) and np.array_equal(s1.saturated, s2.saturated)


@pytest.mark.parametrize("preset, cycles", [("shared_memory", 300), ("serial_link", 120)])
def test_a_controller_in_lockstep_is_bit_identical_to_in_process(preset, cycles):
    local = _joint_position_loop(Emulator.from_preset(preset, seed=11), cycles)
    with RobotServer(Emulator.from_preset(preset, seed=11)) as srv, \
            RemoteRobot(srv.address, srv.token) as remote:
        assert remote.link_period == Emulator.from_preset(preset).link_period
        assert remote.order_latency == Emulator.from_preset(preset).order_latency
        far = _joint_position_loop(remote, cycles)
    assert any(status.dropped for *_, status, _ in local)  # the queue's backlog
    assert_same_runs(local, far)


def test_the_ideal_preset_differs_by_the_counts_the_wire_carries():
    """The ideal preset reports exact lengths and forces and sends exact
    speeds in process; the wire carries counts and DAC units: the remote
    readings of the same state are within half a count, its orders within
    half a unit."""
    emu = Emulator.from_preset("ideal", seed=1)
    order = np.array([1.0, -1.0, 0.5, -0.5, 0.2, -0.2]) * 1.234e-3
    dl = df = 0.0
    with RobotServer(emu) as srv, RemoteRobot(srv.address, srv.token) as remote:
        for _ in range(40):
            status = remote.command_velocity(order)
            assert 0.0 < np.abs(status.sent - order).max() <= 0.5 * LEGS.velocity_unit
            remote.advance(remote.link_period)
            here, there = emu.read(), remote.read()  # the same sample
            assert here.t == there.t
            assert np.array_equal(here.leg_length_counts, there.leg_length_counts)
            dl = max(dl, np.abs(here.leg_lengths - there.leg_lengths).max())
            df = max(df, np.abs(here.leg_forces - there.leg_forces).max())
    assert 0.0 < dl <= 0.5 * LEGS.length_count * (1 + 1e-9)
    assert 0.0 < df <= 0.5 * LEGS.force_count * (1 + 1e-9)
    assert np.array_equal(Emulator.from_preset("ideal").command_velocity(order).sent, order)


def test_reset_is_a_move_over_the_wire():
    g = main_gauche()
    pose = pin.SE3(pin.exp3(np.array([0.01, -0.005, 0.01])),
                   g.nominal_pose.translation + (0.004, -0.003, 0.006))
    # the shared-memory preset's saturated glitches: reset stops only on two in a row
    local_emu = Emulator.from_preset("shared_memory", seed=4)
    local = local_emu.reset(pose)
    emu = Emulator.from_preset("shared_memory", seed=4)
    with RobotServer(emu) as srv, RemoteRobot(srv.address, srv.token) as remote:
        with pytest.raises(StrokeLimitError):
            remote.reset(pin.SE3(np.eye(3), g.nominal_pose.translation + (0.0, 0.0, 0.5)))
        far = remote.reset(pose)
        assert remote.time == local_emu.time > 0.5
        assert np.abs(remote.truth().leg_lengths - g.leg_lengths(pose)).max() < 3e-4
    assert far.t == local.t
    assert np.array_equal(far.leg_lengths, local.leg_lengths)
    assert np.array_equal(far.leg_forces, local.leg_forces)


def test_closing_stops_the_legs_and_a_closed_robot_refuses():
    emu = Emulator.from_preset("shared_memory", seed=5)
    with RobotServer(emu) as srv:
        robot = RemoteRobot(srv.address, srv.token)
        for _ in range(7):  # the queue holds 4: the later orders are lost
            robot.command_velocity(np.full(6, 0.01))
        assert robot.lost_orders >= 2
        robot.advance(0.05)
        robot.close()  # its own stop finds the queue full; the server's is taken
        robot.close()
        for call in (robot.read, lambda: robot.command_velocity(np.zeros(6)),
                     lambda: robot.command_position(g_rho), lambda: robot.advance(0.1),
                     robot.truth, robot.stop):
            with pytest.raises(RobotClosedError):
                call()
        wait_inactive(srv)
        with srv.served.lock:
            emu.advance(1.0)  # long enough for the queue to drain
            assert np.all(emu.truth().jack_speeds == 0.0)
        with connect(srv) as sock:  # a session that breaks without BYE
            hello(sock, srv.token)
            sock.sendall(encode_frame(Msg.VELOCITY, 2, encode_order([500] * 6)))
            frame = read_frame(SocketStream(sock), idle_timeout=5.0)
            assert frame is not None and frame.kind == Msg.ORDER_ACK
        wait_inactive(srv)
        with srv.served.lock:
            emu.advance(1.0)
            assert np.all(emu.truth().jack_speeds == 0.0)


g_rho = main_gauche().nominal_leg_lengths


def wait_inactive(srv: RobotServer) -> None:
    deadline = time.monotonic() + 5.0
    while srv.active:
        assert time.monotonic() < deadline, "the session did not end"
        time.sleep(0.01)


# -- hardening: watchdog, timeouts, limits, shutdown, transports ---------------------------


def next_frame(stream, deadline: float, skip_samples: bool = True):
    """The next frame before ``deadline`` (monotonic), pushed SAMPLEs skipped;
    None at the end of the stream."""
    while True:
        left = deadline - time.monotonic()
        assert left > 0.0, "no frame in time"
        try:
            frame = read_frame(stream, idle_timeout=left)
        except TimeoutError:
            raise AssertionError("no frame in time") from None
        if frame is None or not (skip_samples and frame.kind == Msg.SAMPLE and frame.seq == 0):
            return frame


def legs_stand_still(srv: RobotServer, emu: Emulator) -> bool:
    """Whether the jacks are still once the queue has had time to serve the stop."""
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        with srv.served.lock:
            if srv.mode == "lockstep":
                emu.advance(0.2)
            if np.all(emu.truth().jack_speeds == 0.0):
                return True
        time.sleep(0.05)
    return False


@pytest.fixture
def free_server():
    emu = Emulator.from_preset("shared_memory", seed=8)
    with RobotServer(emu, mode="free", watchdog_periods=16, frame_timeout=0.5) as srv:
        yield srv


def test_the_watchdog_stops_the_legs_of_a_silent_client(free_server):
    """HELLO, full speed, then silence with the connection open: the watchdog
    stops the legs after 16 link periods (0.256 s), answers ERROR "watchdog"
    and frees the robot."""
    srv, emu = free_server, free_server.robot
    with connect(srv) as sock:
        welcome = hello(sock, srv.token)
        assert welcome["watchdog_ticks"] == 16 * welcome["link_period_ticks"]
        watchdog = welcome["watchdog_ticks"] * welcome["tick_period"]
        with srv.served.lock:
            before = emu.truth().jack_lengths
        sock.sendall(encode_frame(Msg.VELOCITY, 2, encode_order([2047] * 6)))
        stream = SocketStream(sock)
        silent_from = time.monotonic()
        assert next_frame(stream, silent_from + 2.0).kind == Msg.ORDER_ACK
        frame = next_frame(stream, silent_from + 3.0)
        waited = time.monotonic() - silent_from
        assert frame is not None and frame.kind == Msg.ERROR
        code, text = decode_error(frame.payload)
        assert code == "watchdog" and "16 link periods" in text, text
        assert watchdog * 0.9 < waited < watchdog + 1.5
        assert next_frame(stream, time.monotonic() + 5.0) is None  # closed
    assert srv.watchdog_stops == 1 and not srv.active
    assert legs_stand_still(srv, emu)
    with srv.served.lock:
        travel = np.abs(emu.truth().jack_lengths - before).max()
    # at most the jacks' speed for the watchdog time, the queue's latency and a margin
    assert 0.0 < travel < LEGS.max_speed * (watchdog + emu.order_latency + 1.0)
    still_serves(srv)


def test_a_slow_but_healthy_remote_robot_keeps_its_session(free_server):
    srv = free_server
    with RemoteRobot(srv.address, srv.token) as robot:
        assert robot.watchdog == pytest.approx(16 * 0.016)
        robot.command_velocity(np.full(6, 1e-4))  # the legs move
        for _ in range(6):  # slower than the link, faster than the watchdog
            time.sleep(0.6 * robot.watchdog)
            robot.read()
        robot.advance(4 * robot.watchdog)  # a long wait is a call throughout
        robot.stop()
        time.sleep(4 * robot.watchdog)  # no call, but the legs stand still
        robot.command_velocity(np.full(6, 1e-4))
        assert srv.watchdog_stops == 0 and srv.active
        time.sleep(3 * robot.watchdog)  # hung with its legs moving
        with pytest.raises(LinkError) as info:
            robot.read()
        assert info.value.reason == "watchdog"
    assert srv.watchdog_stops == 1
    assert legs_stand_still(srv, srv.robot)


def test_a_client_that_stops_reading_is_cut_off_and_its_legs_stopped():
    emu = Emulator.from_preset("shared_memory", seed=6)
    with RobotServer(emu, send_timeout=0.3) as srv:
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        with sock:
            sock.connect(("127.0.0.1", srv.port))
            hello(sock, srv.token)
            sock.sendall(encode_frame(Msg.VELOCITY, 2, encode_order([800] * 6)))
            sock.setblocking(False)
            request = encode_frame(Msg.TRUTH, 3, encode_truth_request(1))
            deadline = time.monotonic() + 10.0
            while srv.active and time.monotonic() < deadline:  # ask, never read
                try:
                    sock.send(request * 64)
                except BlockingIOError:
                    time.sleep(0.01)
                except OSError:  # the server gave up on us
                    break
            wait_inactive(srv)
        assert legs_stand_still(srv, emu)
        still_serves(srv)


def test_a_failure_of_the_server_closes_only_its_connection(server, monkeypatch, caplog,
                                                            capfd):
    def broken(frame):
        raise RuntimeError("a bug")

    monkeypatch.setattr(server, "_check_hello", broken)
    with caplog.at_level(logging.DEBUG, logger="gauche_pin.hardware.server"), \
            connect(server) as sock:
        sock.sendall(_ok_hello(server.token))
        assert "RuntimeError" in expect_error_and_close(sock, "internal")
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1 and "a bug" in errors[0].getMessage()
    assert "Traceback" not in capfd.readouterr().err
    monkeypatch.undo()
    still_serves(server)


def test_an_advance_waits_in_proportion_to_its_ticks(server):
    with RemoteRobot(server.address, server.token, timeout=0.1) as robot:
        robot.advance(6.0)  # 6000 ticks: longer than 0.1 s to emulate
        assert robot.time == pytest.approx(6.0)


def test_a_lost_reply_ends_the_link_cleanly(server, monkeypatch):
    advance = server.served.advance

    def slow(payload):
        time.sleep(0.6)
        return advance(payload)

    robot = RemoteRobot(server.address, server.token, timeout=0.2)
    robot.command_velocity(np.full(6, 0.001))
    monkeypatch.setattr(server.served, "advance", slow)
    with pytest.raises(LinkTimeoutError):
        robot.advance(robot.link_period)
    time.sleep(0.6)  # the late reply has come, and is not taken for another's
    for call in (robot.read, lambda: robot.advance(robot.link_period)):
        with pytest.raises(LinkError) as info:
            call()
        assert info.value.reason == "timeout"
    wait_inactive(server)  # the link ended: the server stopped the legs
    robot.close()
    monkeypatch.undo()
    assert legs_stand_still(server, server.robot)
    still_serves(server)


def test_a_remote_robot_runs_over_a_pty_as_over_a_serial_line():
    local = _joint_position_loop(Emulator.from_preset("shared_memory", seed=12), 60)
    master, slave = os.openpty()
    tty.setraw(master)
    path = os.ttyname(slave)
    with RobotServer(Emulator.from_preset("shared_memory", seed=12)) as srv:
        srv.serve_stream(FdStream(master, "pty"))
        try:
            with RemoteRobot(f"serial:{path}", srv.token) as remote:
                assert remote.address == f"serial:{path}"
                far = _joint_position_loop(remote, 60)
        finally:
            os.close(slave)
        wait_inactive(srv)
    assert_same_runs(local, far)


class FlakyListener:
    """A listening socket whose first accepts fail as under EMFILE."""

    def __init__(self, sock: socket.socket, failures: int) -> None:
        self.sock, self.failures = sock, failures

    def fileno(self) -> int:
        return self.sock.fileno()

    def accept(self):
        if self.failures:
            self.failures -= 1
            raise OSError(errno.EMFILE, "Too many open files")
        return self.sock.accept()

    def close(self) -> None:
        self.sock.close()


def test_accepting_survives_transient_errors(server, caplog):
    server._listener = FlakyListener(server._listener, 3)
    with caplog.at_level(logging.WARNING, logger="gauche_pin.hardware.server"):
        with RemoteRobot(server.address, server.token, timeout=3.0) as robot:
            robot.advance(robot.link_period)
    assert server._listener.failures == 0
    assert sum("Too many open files" in r.getMessage() for r in caplog.records) == 1


def test_connections_before_hello_are_limited_and_refused_without_a_thread(server):
    silent = [connect(server) for _ in range(MAX_PENDING)]
    try:
        deadline = time.monotonic() + 5.0
        while server._pending < MAX_PENDING:
            assert time.monotonic() < deadline
            time.sleep(0.01)
        threads = threading.active_count()
        for _ in range(3):
            with connect(server) as sock:
                start = time.monotonic()
                assert "too many" in expect_error_and_close(sock, "busy")
                assert time.monotonic() - start < 1.0  # at once, not after a HELLO timeout
        assert threading.active_count() <= threads
    finally:
        for sock in silent:
            sock.close()
    deadline = time.monotonic() + 5.0
    while server._pending:  # their threads see the ends of their streams
        assert time.monotonic() < deadline
        time.sleep(0.01)
    still_serves(server)


def test_closing_the_server_mid_advance_closes_the_robot_after_the_session():
    emu = Emulator.from_preset("shared_memory", seed=9)
    inside: set[int] = set()
    overlaps = []
    advance, close = emu.advance, emu.close

    def watched_advance(duration):
        inside.add(threading.get_ident())
        try:
            advance(duration)
        finally:
            inside.discard(threading.get_ident())

    def watched_close():
        overlaps.append(inside - {threading.get_ident()})
        close()

    emu.advance, emu.close = watched_advance, watched_close
    srv = RobotServer(emu, owns_robot=True).start()
    with connect(srv) as sock:
        welcome = hello(sock, srv.token)
        sock.sendall(encode_frame(Msg.ADVANCE, 2, encode_advance(welcome["max_advance_ticks"])))
        deadline = time.monotonic() + 10.0  # a loaded machine may take a while to start it
        while not inside and time.monotonic() < deadline:
            time.sleep(0.01)
        assert inside  # in the middle of 60 s of robot time
        time.sleep(0.2)
        start = time.monotonic()
        srv.close()
        assert time.monotonic() - start < 3.0  # the ADVANCE stopped at a link period
    assert emu.closed and overlaps == [set()]
    assert 0.0 < emu.time < 60.0


def test_free_running_stops_wait_for_the_clock():
    """A stop that finds the queue full is sent again one link period later
    on the robot's clock, which only the clock thread advances -- at the end
    of a session and when the server closes."""
    for ending in ("disconnect", "server closes"):
        emu = Emulator.from_preset("shared_memory", seed=10, queue_service_period=0.5)
        stops, advancers = [], set()
        advance, command = emu.advance, emu.command_velocity

        def watched_advance(duration, advance=advance, advancers=advancers):
            advancers.add(threading.current_thread().name)
            advance(duration)

        def watched_command(v, emu=emu, command=command, stops=stops):
            status = command(v)
            if not np.any(v):
                stops.append((emu.time, status.dropped))
            return status

        emu.advance, emu.command_velocity = watched_advance, watched_command
        srv = RobotServer(emu, mode="free").start()
        try:
            with connect(srv) as sock:
                hello(sock, srv.token)
                for k in range(6):  # the queue (4 deep, one order per 0.5 s) fills up
                    sock.sendall(encode_frame(Msg.VELOCITY, 2 + k, encode_order([300] * 6)))
                    assert next_frame(SocketStream(sock), time.monotonic() + 2.0).kind \
                        == Msg.ORDER_ACK
                if ending == "server closes":
                    srv.close()
            wait_inactive(srv)
        finally:
            srv.close()
        assert advancers == {"robot-server-clock"}, ending
        assert stops[0][1] and not stops[-1][1] and all(d for _, d in stops[:-1]), (ending, stops)
        gaps = np.diff([t for t, _ in stops])
        assert np.all(gaps >= emu.link_period - 1e-9), (ending, gaps)
        with srv.served.lock:
            emu.advance(3.0)  # the clock is stopped: let the queue (2 s deep) serve the stop
            assert np.all(emu.truth().jack_speeds == 0.0), ending


def test_a_forgotten_remote_robot_frees_its_session(server):
    robot = RemoteRobot(server.address, server.token)
    robot.command_velocity(np.full(6, 0.001))
    assert server.active
    del robot
    gc.collect()
    wait_inactive(server)
    assert legs_stand_still(server, server.robot)
    still_serves(server)


BAD_CLIENTS = {
    "garbage": (lambda t: b"GET / HTTP/1.1\r\n\r\n", "magic"),
    "wrong token": (lambda t: _ok_hello("not-the-token"), "token"),
    "second session": (lambda t: _ok_hello(t), "busy"),
    "nesting bomb": (lambda t: encode_frame(Msg.HELLO, 1, b"[" * 60000), "length"),
    "half a frame": (lambda t: _ok_hello(t)[:7], "truncated"),
    "silent": (lambda t: b"", None),
}


def test_a_good_session_is_unaffected_by_misbehaving_clients():
    kinds = sorted(BAD_CLIENTS)
    local = _joint_position_loop(Emulator.from_preset("shared_memory", seed=13), 40)
    emu = Emulator.from_preset("shared_memory", seed=13)
    with RobotServer(emu, frame_timeout=0.2, hello_timeout=0.5) as srv, \
            RemoteRobot(srv.address, srv.token) as good:
        opened, refused = [], []

        def misbehave(k):
            if k % 4:
                return
            kind = kinds[(k // 4) % len(kinds)]
            make, code = BAD_CLIENTS[kind]
            sock = connect(srv)
            opened.append(sock)
            sock.sendall(make(srv.token))
            if code is not None:
                assert expect_error_and_close(sock, code), kind
                refused.append(kind)

        far = _joint_position_loop(good, 40, misbehave)
        assert srv.active and srv.sessions == 1
        for sock in opened:
            sock.close()
    assert sorted(set(refused)) == sorted(k for k, (_, c) in BAD_CLIENTS.items() if c)
    assert_same_runs(local, far)


def test_the_documentation_gives_the_clock_and_the_messages_of_the_code():
    doc = (ROOT / "docs" / "protocol.md").read_text(encoding="utf-8")
    assert "round((tick" not in doc and "StepClock" in doc
    assert "| 11 | BYE         | client → server" in doc
    for code in ("watchdog", "internal", "shutdown"):
        assert f"| `{code}` |" in doc, code


# -- a served process: the wooden block ---------------------------------------------------


class ServedProcess:
    """``gauche-pin serve`` as its own process, terminated on exit."""

    def __init__(self, tmp_path: Path, *args: str) -> None:
        script = Path(sys.executable).with_name("gauche-pin")
        cmd = ([str(script)] if script.exists() else
               [sys.executable, "-c", "import sys; from gauche_pin.cli import main; "
                "sys.exit(main())"])
        self.stderr_path = tmp_path / "serve.stderr"
        self.stderr = self.stderr_path.open("w")
        self.proc = subprocess.Popen([*cmd, "serve", *args], stdout=subprocess.PIPE,
                                     stderr=self.stderr, text=True, cwd=ROOT)
        try:
            with selectors.DefaultSelector() as sel:
                sel.register(self.proc.stdout, selectors.EVENT_READ)  # type: ignore[arg-type]
                if not sel.select(timeout=60.0):
                    raise RuntimeError("gauche-pin serve printed nothing within 60 s")
            line = self.proc.stdout.readline()  # type: ignore[union-attr]
            self.info = json.loads(line)
        except BaseException:
            self.stop()
            raise

    def stop(self) -> int:
        try:
            self.proc.send_signal(signal.SIGTERM)
            return self.proc.wait(timeout=15.0)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
            self.proc.stdout.close()  # type: ignore[union-attr]
            self.stderr.close()


@pytest.fixture
def served_contour(request, tmp_path):
    server = ServedProcess(tmp_path, "--task", str(CONTOUR), "--mode", request.param)
    try:
        yield server
    finally:
        code = server.stop()
        log = server.stderr_path.read_text()
        assert code == 0 and "Traceback" not in log, log


@pytest.mark.parametrize("served_contour", ["lockstep"], indirect=True)
def test_the_wooden_block_over_a_served_process_repeats_the_in_process_run(served_contour,
                                                                           tmp_path):
    info = served_contour.info
    assert info["mode"] == "lockstep" and info["address"].startswith("tcp://127.0.0.1:")
    task = load_task(CONTOUR).replace(stop_distance=0.004, max_time=22.0)
    local = task.run(out=tmp_path / "local")
    with RemoteRobot(info["address"], info["token"]) as remote:
        far = task.run(robot=remote, out=tmp_path / "remote")
    stats = [json.loads((tmp_path / d / "stats.json").read_text()) for d in ("local", "remote")]
    assert stats[0] == stats[1] and far.stats == local.stats
    assert local.sim_time == far.sim_time and far.stop == local.stop
    assert local.stats["n_contact"] > 100  # it did follow the block
    columns = set(local.log.columns) - {"cycle"}
    for name in sorted(columns):
        assert np.array_equal(local.log.columns[name], far.log.columns[name],
                              equal_nan=True), name
    robot = far.log.metadata["robot"]
    assert robot["robot"] == "remote" and robot["server"] == local.log.metadata["robot"]


@pytest.mark.parametrize("served_contour", ["free"], indirect=True)
def test_the_wooden_block_runs_free_and_reports_its_link_latency(served_contour):
    info = served_contour.info
    assert info["mode"] == "free"
    task = load_task(CONTOUR).replace(stop_distance=0.004, max_time=5.0)
    with RemoteRobot(info["address"], info["token"]) as remote:
        result = task.run(robot=remote)
    assert result.stop in ("time limit", "stop distance")
    assert result.sim_time >= 4.9 and result.wall_time > 4.0
    latency = result.log.metadata["robot"]["link_latency_ms"]
    print("free-running link latency [ms]:", json.dumps(latency))
    for key in ("order_round_trip", "sample_age"):
        m = latency[key]
        assert m["n"] > 100
        assert 0.0 < m["median_ms"] <= m["p95_ms"] < 50.0, m


def test_the_cli_reports_a_bad_remote_robot(capsys):
    for argv in (["run", str(CONTOUR), "--robot", "tcp://127.0.0.1:1", "--token", "abc"],
                 ["run", str(CONTOUR), "--robot", "127.0.0.1:80", "--token", "abc"],
                 ["run", str(CONTOUR), "--robot", "tcp://127.0.0.1:1"],
                 ["run", str(CONTOUR), "--token", "abc"],
                 ["run", str(CONTOUR), "--robot", "tcp://127.0.0.1:1", "--token-file",
                  "/nonexistent/token"]):
        assert main(argv) == 2
        error = json.loads(capsys.readouterr().err.strip().splitlines()[-1])
        assert error["error"] in ("LinkError", "ConfigurationError", "MissingFileError")
