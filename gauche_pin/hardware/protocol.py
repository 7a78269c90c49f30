"""The robot link's wire protocol: framed binary messages over a byte stream.

The workstation and the robot's controller exchange frames over any reliable
byte stream: TCP here, a serial line or a pty as well
(:mod:`~gauche_pin.hardware.streams` reads frames from any of them).
``docs/protocol.md`` is the specification; this module is its reference
implementation of the frames and their payloads.

A frame is a fixed 12-byte little-endian header, the payload, and a CRC-32::

    offset  size  field
    0       2     magic, b"MG"
    2       1     version (:data:`VERSION`)
    3       1     message type (:class:`Msg`)
    4       4     sequence number, uint32
    8       4     payload length [bytes], uint32, at most :data:`MAX_PAYLOAD`
    12      n     payload
    12+n    4     CRC-32 (zlib) of the header and the payload, uint32

Data frames carry integers only, as the real controller's link did
(RR-1003 §2.3): potentiometer and strain-gauge ADC counts, per-leg flag
bits, the robot's clock as a tick count, velocity orders in units of the
velocity DAC and position orders in potentiometer counts. Only the
handshake (HELLO, WELCOME) and the ground-truth reply carry JSON.

Every decoding problem raises :class:`~gauche_pin.errors.ProtocolError` with
a code: ``"truncated"`` (a frame incomplete at the end of the stream or past
its timeout), ``"magic"``, ``"version"``, ``"length"`` (a payload too long,
or of the wrong size for its type), ``"checksum"``, ``"unknown_type"``,
``"range"`` (a value beyond its limit), ``"json"``; the server adds
``"token"``, ``"busy"``, ``"unexpected"``, ``"mode"``, ``"timeout"``,
``"no_truth"`` and ``"robot"`` in its ERROR frames.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import struct
import zlib
from typing import Any

import numpy as np

from ..errors import ProtocolError
from ..spec import LegSpec

__all__ = ["CRC_SIZE", "HEADER", "MAGIC", "MAX_PAYLOAD", "VERSION", "Frame", "Msg", "Sample",
           "check_position_counts", "check_velocity_units", "decode_ack", "decode_advance",
           "decode_error", "decode_frame", "decode_json", "decode_order", "decode_sample",
           "decode_truth_request", "encode_ack", "encode_advance", "encode_error",
           "encode_frame", "encode_json", "encode_order", "encode_sample",
           "encode_truth_request", "parse_header"]

MAGIC = b"MG"
"""The first two bytes of every frame ("main gauche")."""
VERSION = 1
"""The protocol version, in every header and in the HELLO and WELCOME."""
MAX_PAYLOAD = 1 << 16
"""The longest payload accepted [bytes]."""

HEADER = struct.Struct("<2sBBII")  # magic, version, type, sequence, payload length
_CRC = struct.Struct("<I")
CRC_SIZE = _CRC.size
"""The CRC-32 after the payload [bytes]."""


class Msg(enum.IntEnum):
    """The message types (the header's type byte)."""

    HELLO = 1  # client → server, JSON {"protocol", "token"}
    WELCOME = 2  # server → client, JSON (the robot's description)
    READ = 3  # client → server, empty: asks for a SAMPLE
    SAMPLE = 4  # server → client, the newest sensor sample (binary)
    VELOCITY = 5  # client → server, six int32 velocity DAC units
    POSITION = 6  # client → server, six int32 potentiometer counts
    ORDER_ACK = 7  # server → client, the order's fate
    ADVANCE = 8  # client → server, uint64 ticks (lock-step only); reply SAMPLE
    TRUTH = 9  # client → server, uint8 what (1 state, 2 true calibration)
    TRUTH_REPLY = 10  # server → client, JSON
    BYE = 11  # either way, empty: the session ends
    ERROR = 12  # server → client, uint8 code length, ASCII code, UTF-8 text


@dataclasses.dataclass(frozen=True)
class Frame:
    """A decoded frame: its type, sequence number and raw payload."""

    kind: Msg
    seq: int
    payload: bytes = b""


def encode_frame(kind: Msg, seq: int, payload: bytes = b"") -> bytes:
    """The bytes of one frame (header, payload, CRC-32).

    Raises:
        ProtocolError: ``"length"`` for a payload beyond :data:`MAX_PAYLOAD`,
            ``"range"`` for a sequence number outside uint32.
    """
    if len(payload) > MAX_PAYLOAD:
        raise ProtocolError("length", f"payload of {len(payload)} bytes, beyond the limit "
                            f"{MAX_PAYLOAD} bytes")
    if not 0 <= seq <= 0xFFFFFFFF:
        raise ProtocolError("range", f"sequence number {seq} outside [0, 2**32 - 1]")
    head = HEADER.pack(MAGIC, VERSION, int(kind), seq, len(payload)) + payload
    return head + _CRC.pack(zlib.crc32(head))


def parse_header(header: bytes) -> tuple[int, int, int]:
    """(type, sequence, payload length) of a 12-byte header, checking the
    magic, the version and the length limit (the type is checked with the
    CRC, by :func:`decode_frame`)."""
    if len(header) < HEADER.size:
        raise ProtocolError("truncated", f"a header is {HEADER.size} bytes, got {len(header)}")
    magic, version, kind, seq, length = HEADER.unpack_from(header)
    if magic != MAGIC:
        raise ProtocolError("magic", f"frame starts with {magic!r}, expected {MAGIC!r}")
    if version != VERSION:
        raise ProtocolError("version", f"protocol version {version}, this side speaks "
                            f"{VERSION}")
    if length > MAX_PAYLOAD:
        raise ProtocolError("length", f"payload length {length} bytes, beyond the limit "
                            f"{MAX_PAYLOAD} bytes")
    return kind, seq, length


def decode_frame(data: bytes) -> Frame:
    """The :class:`Frame` of exactly one frame's bytes."""
    kind, seq, length = parse_header(data)
    total = HEADER.size + length + _CRC.size
    if len(data) < total:
        raise ProtocolError("truncated", f"the frame is {total} bytes, got {len(data)}")
    if len(data) > total:
        raise ProtocolError("length", f"{len(data) - total} bytes beyond the frame's {total}")
    body = data[:total - _CRC.size]
    (crc,) = _CRC.unpack_from(data, total - _CRC.size)
    computed = zlib.crc32(body)
    if crc != computed:
        raise ProtocolError("checksum", f"CRC-32 {crc:#010x} in the frame, {computed:#010x} "
                            "computed")
    try:
        msg = Msg(kind)
    except ValueError:
        raise ProtocolError("unknown_type", f"message type {kind}, known: "
                            f"{', '.join(f'{m.value} {m.name}' for m in Msg)}") from None
    return Frame(msg, seq, bytes(body[HEADER.size:]))


# -- payloads ----------------------------------------------------------------------------

_SAMPLE = struct.Struct("<QQQ6i6i6B2x")
_ORDER = struct.Struct("<6i")
_ACK = struct.Struct("<QB3xI")
_ADVANCE = struct.Struct("<Q")
_TRUTH = struct.Struct("<B")
STALLED, SLIPPED, SATURATED = 1, 2, 4
"""The per-leg flag bits of a SAMPLE."""


@dataclasses.dataclass(frozen=True)
class Sample:
    """A SAMPLE's content (integers; the workstation converts them to SI).

    Attributes:
        tick: the robot's clock when the frame was sent [ticks].
        sample_tick: when the sensors were sampled [ticks].
        sent_ns: the sender's monotonic clock when the frame was sent [ns]
            (``time.monotonic_ns``: system-wide, so a receiver on the same
            machine measures the sample's age at arrival).
        length_counts: (6,) potentiometer counts.
        force_counts: (6,) strain-gauge counts.
        stalled, slipped, saturated: (6,) per-leg flags.
    """

    tick: int
    sample_tick: int
    sent_ns: int
    length_counts: np.ndarray
    force_counts: np.ndarray
    stalled: np.ndarray
    slipped: np.ndarray
    saturated: np.ndarray


def _length(payload: bytes, size: int, what: str) -> None:
    if len(payload) != size:
        raise ProtocolError("length", f"a {what} payload is {size} bytes, got {len(payload)}")


def encode_sample(s: Sample) -> bytes:
    flags = ((np.asarray(s.stalled, dtype=bool) * STALLED)
             | (np.asarray(s.slipped, dtype=bool) * SLIPPED)
             | (np.asarray(s.saturated, dtype=bool) * SATURATED))
    try:
        return _SAMPLE.pack(s.tick, s.sample_tick, s.sent_ns, *map(int, s.length_counts),
                            *map(int, s.force_counts), *map(int, flags))
    except struct.error as exc:
        raise ProtocolError("range", f"a SAMPLE value does not fit its field: {exc}") from exc


def decode_sample(payload: bytes) -> Sample:
    _length(payload, _SAMPLE.size, "SAMPLE")
    values = _SAMPLE.unpack(payload)
    flags = np.array(values[15:21], dtype=np.uint8)
    return Sample(values[0], values[1], values[2], np.array(values[3:9], dtype=np.int64),
                  np.array(values[9:15], dtype=np.int64), (flags & STALLED) != 0,
                  (flags & SLIPPED) != 0, (flags & SATURATED) != 0)


def encode_order(values: Any) -> bytes:
    """Six integers (velocity units or position counts) as int32."""
    try:
        return _ORDER.pack(*(int(v) for v in np.asarray(values).reshape(6)))
    except struct.error as exc:
        raise ProtocolError("range", f"an order does not fit int32: {exc}") from exc


def decode_order(payload: bytes) -> np.ndarray:
    _length(payload, _ORDER.size, "VELOCITY or POSITION")
    return np.array(_ORDER.unpack(payload), dtype=np.int64)


def check_velocity_units(units: np.ndarray, legs: LegSpec) -> None:
    """Raise ``ProtocolError("range")`` for a unit beyond ±``velocity_count_max``."""
    top = legs.velocity_count_max
    bad = np.flatnonzero(np.abs(units) > top)
    if len(bad):
        i = int(bad[0])
        raise ProtocolError("range", f"VELOCITY leg {i + 1}: {int(units[i])} units is beyond "
                            f"the velocity DAC's ±{top} units (±{legs.max_speed:g} m/s)")


def check_position_counts(counts: np.ndarray, legs: LegSpec) -> None:
    """Raise ``ProtocolError("range")`` for a count outside [0, length_count_max]."""
    top = legs.length_count_max
    bad = np.flatnonzero((counts < 0) | (counts > top))
    if len(bad):
        i = int(bad[0])
        raise ProtocolError("range", f"POSITION leg {i + 1}: {int(counts[i])} counts is outside "
                            f"the potentiometer ADC's [0, {top}] counts (the stroke)")


def encode_ack(tick: int, dropped: bool, lost_orders: int) -> bytes:
    return _ACK.pack(tick, 1 if dropped else 0, lost_orders)


def decode_ack(payload: bytes) -> tuple[int, bool, int]:
    """(the robot's tick when the order was taken, dropped, orders lost so far)."""
    _length(payload, _ACK.size, "ORDER_ACK")
    tick, flags, lost = _ACK.unpack(payload)
    return tick, bool(flags & 1), lost


def encode_advance(ticks: int) -> bytes:
    return _ADVANCE.pack(ticks)


def decode_advance(payload: bytes) -> int:
    _length(payload, _ADVANCE.size, "ADVANCE")
    return int(_ADVANCE.unpack(payload)[0])


def encode_truth_request(what: int) -> bytes:
    return _TRUTH.pack(what)


def decode_truth_request(payload: bytes) -> int:
    _length(payload, _TRUTH.size, "TRUTH")
    what = int(_TRUTH.unpack(payload)[0])
    if what not in (1, 2):
        raise ProtocolError("range", f"TRUTH asks for {what}: 1 (the state) or 2 (the true "
                            "force calibration)")
    return what


def encode_json(obj: Any) -> bytes:
    return json.dumps(obj, separators=(",", ":")).encode("utf-8")


def decode_json(payload: bytes) -> dict[str, Any]:
    """A JSON object's payload (UTF-8)."""
    try:
        obj = json.loads(payload.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ProtocolError("json", f"not a UTF-8 JSON payload: {exc}") from exc
    if not isinstance(obj, dict):
        raise ProtocolError("json", f"expected a JSON object, got {type(obj).__name__}")
    return obj


def encode_error(code: str, text: str) -> bytes:
    raw = code.encode("ascii")[:255]
    return bytes([len(raw)]) + raw + text.encode("utf-8")[:MAX_PAYLOAD - 256]


def decode_error(payload: bytes) -> tuple[str, str]:
    """(code, text) of an ERROR payload."""
    if not payload or len(payload) < 1 + payload[0]:
        raise ProtocolError("length", f"an ERROR payload of {len(payload)} bytes is shorter "
                            "than its code")
    n = payload[0]
    return (payload[1:1 + n].decode("ascii", "replace"),
            payload[1 + n:].decode("utf-8", "replace"))
