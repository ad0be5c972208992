"""Host side of the rig-controller protocol, version 2 (``firmware/PROTOCOL.md``).

Wire format: ``COBS(version, type, seq, payload…, crc_hi, crc_lo) + b"\\x00"``, CRC-16/CCITT-FALSE
over ``version…payload``.  The same test vectors (``firmware/vectors/*.json``) check this module and
the firmware's C++ code.  Multi-byte fields are little-endian.  Version 2 changed the APPEND segment
(13 bytes: plain or ramp, :mod:`tankside.pipeline.wavemaker.step_segments`); everything else is as in version 1.
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass

from tankside.pipeline.wavemaker.step_segments import PLAIN, Segment, min_interval_us, validate

from .errors import ProtocolError

PROTOCOL_VERSION = 2
MAX_PAYLOAD = 240
RESPONSE_BIT = 0x80
SEGMENT_BYTES = 13
SEGMENTS_PER_APPEND = 18  # 1 + 18 x 13 = 235 payload bytes
CTL_DIR, CTL_RAMP, CTL_RESERVED, CTL_SCALE = 0x80, 0x40, 0x20, 0x1F


class Cmd(enum.IntEnum):
    HELLO = 0x01
    HEARTBEAT = 0x02
    STATUS = 0x03
    SET_CONFIG = 0x04
    GET_CONFIG = 0x05
    ARM = 0x06
    DISARM = 0x07
    APPEND = 0x08
    END = 0x09
    START = 0x0A
    STOP = 0x0B
    ESTOP = 0x0C
    HOME = 0x0D
    TRIGGER = 0x0E
    CAL_START = 0x0F
    CLEAR = 0x10
    PROBE_STREAM = 0x11


class Evt(enum.IntEnum):
    RUN_DONE = 0xC1
    FAULT = 0xC2
    HOME_DONE = 0xC3
    CAL_SAMPLES = 0xC4
    CAL_DONE = 0xC5
    BAD_FRAME = 0xC6
    PROBE_SAMPLES = 0xC7


class Result(enum.IntEnum):
    OK = 0
    UNKNOWN_CMD = 1
    BAD_LENGTH = 2
    NOT_ARMED = 3
    BUSY = 4
    RATE_LIMIT = 5
    TRAVEL_LIMIT = 6
    QUEUE_FULL = 7
    BAD_VALUE = 8
    ESTOP_ACTIVE = 9
    QUEUE_EMPTY = 10


class Fault(enum.IntEnum):
    NONE = 0
    ESTOP = 1
    WATCHDOG = 2
    TRAVEL = 3
    UNDERRUN = 4
    HOMING = 5
    RATE = 6


class FrameErrorCode(enum.IntEnum):
    """Why a received block was rejected (same numbers as the firmware's ``FrameError``)."""

    COBS = 1
    TOO_SHORT = 2
    CRC = 3
    VERSION = 4
    TOO_LONG = 5


class ConfigKey(enum.IntEnum):
    MAX_STEP_RATE_HZ = 1
    TRAVEL_MIN_STEPS = 2
    TRAVEL_MAX_STEPS = 3
    WATCHDOG_MS = 4
    HOMING_INTERVAL_US = 5
    HOMING_MAX_STEPS = 6
    HOMING_BACKOFF_STEPS = 7
    STEPS_PER_MM = 8
    CAL_STEP_UM = 9
    CAL_N_UP = 10
    CAL_N_DOWN = 11
    CAL_N_UP2 = 12
    CAL_MOVE_MS = 13
    CAL_DWELL_MS = 14
    CAL_SAMPLE_HZ = 15
    LED_MS_BITS = 16
    LED_S_BITS = 17
    TIMER_CLK_HZ = 18
    BOARD_MAX_STEP_RATE_HZ = 19  # read-only: the board's own ceiling (0: none)


def crc16_ccitt(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF); check value of ``b"123456789"`` is 0x29B1."""
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def cobs_encode(data: bytes) -> bytes:
    """Consistent Overhead Byte Stuffing, without the trailing delimiter."""
    out = bytearray([0])
    code_at, code = 0, 1
    for i, byte in enumerate(data):
        if byte == 0:
            out[code_at] = code
            code_at, code = len(out), 1
            out.append(0)
        else:
            out.append(byte)
            code += 1
            if code == 0xFF and i + 1 < len(data):
                out[code_at] = code
                code_at, code = len(out), 1
                out.append(0)
    out[code_at] = code
    return bytes(out)


def cobs_decode(block: bytes) -> bytes:
    """Inverse of :func:`cobs_encode`; raises :class:`ProtocolError` on a malformed block."""
    out = bytearray()
    i = 0
    while i < len(block):
        code = block[i]
        i += 1
        if code == 0 or i + code - 1 > len(block) or 0 in block[i : i + code - 1]:
            raise ProtocolError(f"malformed COBS block at byte {i - 1} (code {code})")
        out += block[i : i + code - 1]
        i += code - 1
        if code != 0xFF and i < len(block):
            out.append(0)
    return bytes(out)


@dataclass(frozen=True)
class Frame:
    """One decoded frame: message ``type``, sequence number ``seq`` and ``payload`` bytes."""

    type: int
    seq: int
    payload: bytes = b""


def encode_frame(type_: int, seq: int, payload: bytes = b"") -> bytes:
    """Complete wire bytes of one frame, delimiter included."""
    if len(payload) > MAX_PAYLOAD:
        raise ProtocolError(f"payload {len(payload)} bytes exceeds the limit {MAX_PAYLOAD} bytes")
    raw = bytes([PROTOCOL_VERSION, type_ & 0xFF, seq & 0xFF]) + payload
    return cobs_encode(raw + crc16_ccitt(raw).to_bytes(2, "big")) + b"\x00"


class BadFrame(ProtocolError):
    """A rejected block; ``code`` is a :class:`FrameErrorCode`."""

    def __init__(self, code: FrameErrorCode, detail: str) -> None:
        super().__init__(f"bad frame ({code.name.lower()}): {detail}")
        self.code = code


def decode_block(block: bytes) -> Frame:
    """Decode one delimiter-free block; raises :class:`BadFrame` naming the reason."""
    if len(block) > MAX_PAYLOAD + 5 + (MAX_PAYLOAD + 5) // 254 + 1:
        raise BadFrame(FrameErrorCode.TOO_LONG, f"{len(block)} bytes")
    try:
        raw = cobs_decode(block)
    except ProtocolError as exc:
        raise BadFrame(FrameErrorCode.COBS, str(exc)) from None
    if len(raw) < 5:
        raise BadFrame(FrameErrorCode.TOO_SHORT, f"{len(raw)} bytes, at least 5 needed")
    if len(raw) > MAX_PAYLOAD + 5:
        raise BadFrame(FrameErrorCode.TOO_LONG, f"{len(raw)} bytes")
    want = int.from_bytes(raw[-2:], "big")
    got = crc16_ccitt(raw[:-2])
    if want != got:
        raise BadFrame(FrameErrorCode.CRC, f"CRC 0x{got:04x} computed, 0x{want:04x} received")
    if raw[0] != PROTOCOL_VERSION:
        raise BadFrame(FrameErrorCode.VERSION, f"version {raw[0]}, this host speaks {PROTOCOL_VERSION}")
    return Frame(raw[1], raw[2], bytes(raw[3:-2]))


class FrameReader:
    """Splits a byte stream at delimiters; :meth:`feed` returns frames and :class:`BadFrame` errors."""

    def __init__(self) -> None:
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[Frame | BadFrame]:
        out: list[Frame | BadFrame] = []
        for byte in data:
            if byte:
                self._buf.append(byte)
                continue
            if not self._buf:
                continue
            block, self._buf = bytes(self._buf), bytearray()
            try:
                out.append(decode_block(block))
            except BadFrame as exc:
                out.append(exc)
        return out


def pack_segment(seg: Segment | tuple[int, ...]) -> bytes:
    """The 13 wire bytes of one segment: ``steps u16, ctl u8, interval u32, delta i24, jerk i24``
    (ctl: bit 7 direction, bit 6 ramp, bits 0..4 scale).  A 3-tuple ``(steps, direction 1|0,
    interval_us)`` is a plain segment, as in protocol version 1."""
    s = Segment(*seg)
    ramp = s.scale != PLAIN
    if not (
        0 <= s.steps <= 0xFFFF
        and s.direction in (0, 1)
        and 0 <= s.interval <= 0xFFFFFFFF
        and (0 <= s.scale <= CTL_SCALE if ramp else True)
    ):
        raise ProtocolError(f"segment {tuple(s)} does not fit the wire format")
    try:
        mant = s.delta.to_bytes(3, "little", signed=True) + s.jerk.to_bytes(3, "little", signed=True)
    except OverflowError:
        raise ProtocolError(f"segment {tuple(s)}: delta and jerk must fit 24 bits") from None
    ctl = (CTL_DIR if s.direction else 0) | ((CTL_RAMP | s.scale) if ramp else 0)
    return struct.pack("<HBI", s.steps, ctl, s.interval) + mant


def unpack_segment(data: bytes) -> Segment:
    """Inverse of :func:`pack_segment` (the reserved ctl bit must be clear)."""
    if len(data) != SEGMENT_BYTES:
        raise ProtocolError(f"segment {len(data)} bytes, expected {SEGMENT_BYTES}")
    steps, ctl, interval = struct.unpack_from("<HBI", data)
    if ctl & CTL_RESERVED or (not ctl & CTL_RAMP and ctl & CTL_SCALE):
        raise ProtocolError(f"segment ctl 0x{ctl:02x}: reserved bit, or scale bits on a plain segment")
    delta = int.from_bytes(data[7:10], "little", signed=True)
    jerk = int.from_bytes(data[10:13], "little", signed=True)
    scale = ctl & CTL_SCALE if ctl & CTL_RAMP else PLAIN
    return Segment(steps, 1 if ctl & CTL_DIR else 0, interval, delta, jerk, scale)


def pack_segments(segments: list[Segment] | list[tuple[int, ...]]) -> bytes:
    """APPEND payload for 1..SEGMENTS_PER_APPEND segments (:class:`Segment` tuples from
    ``StepPlan.segments()``, or plain ``(steps, direction 1|0, interval_us)`` 3-tuples)."""
    if not 1 <= len(segments) <= SEGMENTS_PER_APPEND:
        raise ProtocolError(f"{len(segments)} segments per APPEND, allowed 1..{SEGMENTS_PER_APPEND}")
    return bytes([len(segments)]) + b"".join(pack_segment(s) for s in segments)


def board_check(seg: Segment | tuple[int, ...], max_step_rate_hz: int) -> Result:
    """What the board's APPEND check says of one segment: OK, BAD_VALUE (:func:`validate` names why)
    or RATE_LIMIT (its shortest interval, whole µs, times the rate is below 10⁶)."""
    s = Segment(*seg)
    if validate(s) is not None:
        return Result.BAD_VALUE
    shortest = min_interval_us(s)
    if s.steps > 0 and not (shortest > 0 and shortest * int(max_step_rate_hz) >= 1_000_000):
        return Result.RATE_LIMIT
    return Result.OK


def unpack_segments(payload: bytes) -> list[Segment]:
    """Inverse of :func:`pack_segments`."""
    if not payload or len(payload) != 1 + SEGMENT_BYTES * payload[0]:
        raise ProtocolError(f"APPEND payload of {len(payload)} bytes does not hold its segment count")
    return [unpack_segment(payload[1 + SEGMENT_BYTES * i : 1 + SEGMENT_BYTES * (i + 1)]) for i in range(payload[0])]


def pack_config(key: ConfigKey, value: int) -> bytes:
    return struct.pack("<Bi", int(key), int(value))


@dataclass(frozen=True)
class Status:
    """STATUS response: executor mode (0 idle, 1 run, 2 jog, 3 home), fault, counters, board time."""

    mode: int
    fault: Fault
    armed: bool
    homed: bool
    calibrating: bool
    position_steps: int
    queued: int
    queue_free: int
    executed_steps: int
    trigger_pulses: int
    now_us: int
    bad_frames: int
    leds: int
    estop_input: bool
    limit_switch: bool

    @classmethod
    def unpack(cls, data: bytes) -> Status:
        if len(data) != 39:
            raise ProtocolError(f"STATUS payload {len(data)} bytes, expected 39")
        m, f, a, h, c, pos, q, free, ex, trig, now, bad, leds, es, ls = struct.unpack("<BBBBBiHHIIQIIBB", data)
        return cls(m, Fault(f), bool(a), bool(h), bool(c), pos, q, free, ex, trig, now, bad, leds, bool(es), bool(ls))
