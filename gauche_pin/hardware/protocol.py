"""The robot link's wire protocol: framed binary messages over a byte stream.

The workstation and the robot's controller exchange frames over any reliable
byte stream: a TCP connection, a serial line or a pty
(:mod:`~gauche_pin.hardware.streams` reads and writes frames on any of them).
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
``"watchdog"``, ``"no_truth"``, ``"robot"``, ``"shutdown"`` and
``"internal"`` in its ERROR frames (``docs/protocol.md`` §6).

Units: payload lengths in bytes, times in ticks of the robot's clock (the
WELCOME's ``tick_period`` [s]) or in nanoseconds of the sender's monotonic
clock, lengths in potentiometer counts, forces in strain-gauge counts,
speeds in velocity DAC units; the workstation converts them to SI
(``docs/protocol.md`` §8).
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
    BYE = 11  # client → server, empty: the session ends; reply BYE
    ERROR = 12  # server → client, uint8 code length, ASCII code, UTF-8 text


@dataclasses.dataclass(frozen=True)
class Frame:
    """A decoded frame: its type, sequence number and raw payload."""

    kind: Msg
    seq: int
    payload: bytes = b""


def encode_frame(kind: Msg, seq: int, payload: bytes = b"") -> bytes:
    """The bytes of one frame: the 12-byte header, ``payload`` (at most
    :data:`MAX_PAYLOAD` bytes) and its 4-byte CRC-32; ``seq`` is the uint32
    sequence number (0 for the server's own frames).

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


def parse_header(header: bytes, max_payload: int = MAX_PAYLOAD) -> tuple[int, int, int]:
    """(type, sequence, payload length [bytes]) of a 12-byte header, checking
    the magic, the version and the length limit, ``max_payload`` [bytes] (the
    type is checked with the CRC, by :func:`decode_frame`).

    Raises:
        ProtocolError: ``"truncated"``, ``"magic"``, ``"version"`` or
            ``"length"``.
    """
    if len(header) < HEADER.size:
        raise ProtocolError("truncated", f"a header is {HEADER.size} bytes, got {len(header)}")
    magic, version, kind, seq, length = HEADER.unpack_from(header)
    if magic != MAGIC:
        raise ProtocolError("magic", f"frame starts with {magic!r}, expected {MAGIC!r}")
    if version != VERSION:
        raise ProtocolError("version", f"protocol version {version}, this side speaks "
                            f"{VERSION}")
    if length > max_payload:
        raise ProtocolError("length", f"payload length {length} bytes, beyond the limit "
                            f"{max_payload} bytes")
    return kind, seq, length


def decode_frame(data: bytes) -> Frame:
    """The :class:`Frame` of exactly one frame's bytes (header, payload,
    CRC-32).

    Raises:
        ProtocolError: ``"truncated"``, ``"magic"``, ``"version"``,
            ``"length"``, ``"checksum"`` or ``"unknown_type"``, checked in
            that order.
    """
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
    """The 80-byte SAMPLE payload of ``s`` (ticks, nanoseconds and ADC counts
    as integers; the flags as bits :data:`STALLED`, :data:`SLIPPED`,
    :data:`SATURATED`).

    Raises:
        ProtocolError: ``"range"``, a value that does not fit its field.
    """
    flags = ((np.asarray(s.stalled, dtype=bool) * STALLED)
             | (np.asarray(s.slipped, dtype=bool) * SLIPPED)
             | (np.asarray(s.saturated, dtype=bool) * SATURATED))
    try:
        return _SAMPLE.pack(s.tick, s.sample_tick, s.sent_ns, *map(int, s.length_counts),
                            *map(int, s.force_counts), *map(int, flags))
    except struct.error as exc:
        raise ProtocolError("range", f"a SAMPLE value does not fit its field: {exc}") from exc


def decode_sample(payload: bytes) -> Sample:
    """The :class:`Sample` of an 80-byte SAMPLE payload (ticks, nanoseconds,
    counts; ProtocolError ``"length"`` for another size)."""
    _length(payload, _SAMPLE.size, "SAMPLE")
    values = _SAMPLE.unpack(payload)
    flags = np.array(values[15:21], dtype=np.uint8)
    return Sample(values[0], values[1], values[2], np.array(values[3:9], dtype=np.int64),
                  np.array(values[9:15], dtype=np.int64), (flags & STALLED) != 0,
                  (flags & SLIPPED) != 0, (flags & SATURATED) != 0)


def encode_order(values: Any) -> bytes:
    """The 24-byte VELOCITY or POSITION payload of six integers: velocity DAC
    units or potentiometer counts, as int32 (ProtocolError ``"range"``
    beyond int32; the ranges of the DAC and the ADC are the server's check,
    :func:`check_velocity_units`, :func:`check_position_counts`)."""
    try:
        return _ORDER.pack(*(int(v) for v in np.asarray(values).reshape(6)))
    except struct.error as exc:
        raise ProtocolError("range", f"an order does not fit int32: {exc}") from exc


def decode_order(payload: bytes) -> np.ndarray:
    """The (6,) int64 values (velocity DAC units or potentiometer counts) of
    a 24-byte VELOCITY or POSITION payload (ProtocolError ``"length"``)."""
    _length(payload, _ORDER.size, "VELOCITY or POSITION")
    return np.array(_ORDER.unpack(payload), dtype=np.int64)


def check_velocity_units(units: np.ndarray, legs: LegSpec) -> None:
    """Raise ``ProtocolError("range")`` for a unit beyond ±``velocity_count_max``
    [velocity DAC units] (naming the leg, the value and the limit, in units
    and in m/s)."""
    top = legs.velocity_count_max
    bad = np.flatnonzero(np.abs(units) > top)
    if len(bad):
        i = int(bad[0])
        raise ProtocolError("range", f"VELOCITY leg {i + 1}: {int(units[i])} units is beyond "
                            f"the velocity DAC's ±{top} units (±{legs.max_speed:g} m/s)")


def check_position_counts(counts: np.ndarray, legs: LegSpec) -> None:
    """Raise ``ProtocolError("range")`` for a count outside [0,
    ``length_count_max``] [potentiometer counts] (naming the leg, the value
    and the limit)."""
    top = legs.length_count_max
    bad = np.flatnonzero((counts < 0) | (counts > top))
    if len(bad):
        i = int(bad[0])
        raise ProtocolError("range", f"POSITION leg {i + 1}: {int(counts[i])} counts is outside "
                            f"the potentiometer ADC's [0, {top}] counts (the stroke)")


def encode_ack(tick: int, dropped: bool, lost_orders: int) -> bytes:
    """The 16-byte ORDER_ACK payload: the robot's ``tick`` when it took the
    order [ticks], whether it was ``dropped`` (the queue was full), and the
    orders lost so far (a count)."""
    return _ACK.pack(tick, 1 if dropped else 0, lost_orders)


def decode_ack(payload: bytes) -> tuple[int, bool, int]:
    """(the robot's tick when the order was taken [ticks], dropped, orders
    lost so far) of a 16-byte ORDER_ACK payload (ProtocolError
    ``"length"``)."""
    _length(payload, _ACK.size, "ORDER_ACK")
    tick, flags, lost = _ACK.unpack(payload)
    return tick, bool(flags & 1), lost


def encode_advance(ticks: int) -> bytes:
    """The 8-byte ADVANCE payload: how far the robot's clock advances [ticks,
    uint64]."""
    return _ADVANCE.pack(ticks)


def decode_advance(payload: bytes) -> int:
    """The ticks of an 8-byte ADVANCE payload (ProtocolError ``"length"``)."""
    _length(payload, _ADVANCE.size, "ADVANCE")
    return int(_ADVANCE.unpack(payload)[0])


def encode_truth_request(what: int) -> bytes:
    """The 1-byte TRUTH payload: 1 asks for the true state, 2 for the true
    force calibration."""
    return _TRUTH.pack(what)


def decode_truth_request(payload: bytes) -> int:
    """What a 1-byte TRUTH payload asks for, 1 or 2 (ProtocolError
    ``"length"``, or ``"range"`` for another value)."""
    _length(payload, _TRUTH.size, "TRUTH")
    what = int(_TRUTH.unpack(payload)[0])
    if what not in (1, 2):
        raise ProtocolError("range", f"TRUTH asks for {what}: 1 (the state) or 2 (the true "
                            "force calibration)")
    return what


def encode_json(obj: Any) -> bytes:
    """The compact UTF-8 JSON of ``obj`` (a HELLO, WELCOME or TRUTH_REPLY
    payload; floats as the shortest decimal that reads back bit for bit, SI
    units as in ``docs/protocol.md`` §4 and §7)."""
    return json.dumps(obj, separators=(",", ":")).encode("utf-8")


def decode_json(payload: bytes) -> dict[str, Any]:
    """The JSON object of a UTF-8 payload.

    Raises:
        ProtocolError: ``"json"``: not UTF-8, not JSON, nested too deep for
            the parser (a RecursionError, caught), or not an object.
    """
    try:
        obj = json.loads(payload.decode("utf-8"))
    except RecursionError:
        raise ProtocolError("json", f"a JSON payload nested too deep ({len(payload)} "
                            "bytes)") from None
    except ValueError as exc:  # UnicodeDecodeError and JSONDecodeError among them
        raise ProtocolError("json", f"not a UTF-8 JSON payload: {exc}") from exc
    if not isinstance(obj, dict):
        raise ProtocolError("json", f"expected a JSON object, got {type(obj).__name__}")
    return obj


def encode_error(code: str, text: str) -> bytes:
    """The ERROR payload: the code's length [bytes, uint8], the ASCII code
    (at most 255 bytes) and the UTF-8 text (cut to fit a payload)."""
    raw = code.encode("ascii")[:255]
    return bytes([len(raw)]) + raw + text.encode("utf-8")[:MAX_PAYLOAD - 256]


def decode_error(payload: bytes) -> tuple[str, str]:
    """(code, text) of an ERROR payload (ProtocolError ``"length"`` when it
    is shorter than its code)."""
    if not payload or len(payload) < 1 + payload[0]:
        raise ProtocolError("length", f"an ERROR payload of {len(payload)} bytes is shorter "
                            "than its code")
    n = payload[0]
    return (payload[1:1 + n].decode("ascii", "replace"),
            payload[1 + n:].decode("utf-8", "replace"))
