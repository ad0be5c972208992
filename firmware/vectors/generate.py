"""Writes the shared protocol vectors firmware/vectors/frames.json and segments.json.

    .venv/bin/python firmware/vectors/generate.py

The C++ host tests (firmware/tests) and the Python tests (tests/drivers/test_protocol.py) both check
them; the Python test also fails, naming this command, when a file differs from what this writes.
Step times in segments.json come from ``pipeline.step_segments.expand`` (the board's arithmetic in
Python); the C++ executor must produce the same times, step for step.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _frames() -> list[dict[str, str]]:
    from tankside.drivers import protocol as p

    def frame(name: str, type_: int, seq: int, payload: bytes) -> dict[str, str]:
        return {
            "kind": "frame",
            "name": name,
            "type": f"{type_:02x}",
            "seq": f"{seq:02x}",
            "payload": payload.hex(),
            "wire": p.encode_frame(type_, seq, payload).hex(),
        }

    def raw_wire(raw: bytes) -> str:
        return (p.cobs_encode(raw) + b"\x00").hex()

    two = p.pack_segments([(1000, 1, 50), p.Segment(500, 0, 100 << 16, -(3 << 16), 1 << 12, 16)])
    many = p.pack_segments([(i + 1, i % 2, 100 + 7 * i) for i in range(p.SEGMENTS_PER_APPEND)])
    out = [
        frame("HELLO", 0x01, 0x01, b""),
        frame("HEARTBEAT seq 255", 0x02, 0xFF, b""),
        frame("SET_CONFIG watchdog 250 ms", 0x04, 0x07, p.pack_config(p.ConfigKey.WATCHDOG_MS, 250)),
        frame("APPEND 2 segments (plain, ramp)", 0x08, 0x08, two),
        frame(f"APPEND {p.SEGMENTS_PER_APPEND} segments", 0x08, 0x09, many),
        frame("response OK with zeros", 0x8A, 0x0A, bytes(9)),
        frame("EVT_FAULT watchdog", 0xC2, 0x03, bytes.fromhex("02fbffffff91d0030000000000")),
    ]
    good = bytes([p.PROTOCOL_VERSION, 0x0A, 0x05])
    crc = p.crc16_ccitt(good).to_bytes(2, "big")
    old = bytes([1, 0x0A, 0x05])
    out += [
        {"kind": "bad", "name": "payload bit flip", "wire": raw_wire(bytes([good[0], 0x1A, 0x05]) + crc), "error": "3"},
        {"kind": "bad", "name": "crc byte flip", "wire": raw_wire(good + bytes([crc[0], crc[1] ^ 1])), "error": "3"},
        {"kind": "bad", "name": "truncated mid-block", "wire": "06010a00", "error": "1"},
        {"kind": "bad", "name": "too short (3 bytes decoded)", "wire": "04010a0500", "error": "2"},
        {
            "kind": "bad",
            "name": "protocol version 1",
            "wire": raw_wire(old + p.crc16_ccitt(old).to_bytes(2, "big")),
            "error": "4",
        },
        {"kind": "bad", "name": "cobs code past end", "wire": "05112200", "error": "1"},
        {"kind": "bad", "name": "overlong garbage", "wire": "55" * 400 + "00", "error": "5"},
    ]
    return out


def _segments() -> list[dict[str, str]]:
    import numpy as np
    from tankside.drivers import protocol as p
    from tankside.pipeline.wavemaker import step_schedule as ss
    from tankside.pipeline.wavemaker import step_segments as sg
    from tankside.pipeline.wavemaker import waveforms as wf
    from tankside.pipeline.wavemaker.rig import WavemakerRig

    S = sg.Segment

    def play(name: str, appends: list[list[sg.Segment]], rate: int = 50_000) -> dict[str, str]:
        segs = [s for a in appends for s in a]
        for s in segs:
            assert p.board_check(s, rate) == p.Result.OK, (name, s, sg.validate(s))
        t, d = sg.expand(segs)
        return {
            "kind": "play",
            "name": name,
            "max_step_rate_hz": str(rate),
            "wire": " ".join(p.pack_segments(a).hex() for a in appends),
            "times": ",".join(str(int(x)) for x in t),
            "dirs": "".join("+" if x > 0 else "-" for x in d),
        }

    def refuse(name: str, segs: list[sg.Segment], result: int, first_bad: int, rate: int = 50_000) -> dict[str, str]:
        got = [p.board_check(s, rate) for s in segs]
        first = next(i for i, r in enumerate(got) if r != p.Result.OK)
        assert (first, got[first]) == (first_bad, result), (name, got)
        return {
            "kind": "refuse",
            "name": name,
            "max_step_rate_hz": str(rate),
            "wire": p.pack_segments(segs).hex(),
            "result": str(int(result)),
            "first_bad": str(first_bad),
        }

    rig = WavemakerRig()
    plan = ss.plan(wf.regular(2.0, 1.5, 1), rig)
    t, pos = plan.step_times()
    fitted = sg.fit(t, np.diff(np.concatenate([[0], pos])))
    chunks = [fitted[i : i + p.SEGMENTS_PER_APPEND] for i in range(0, len(fitted), p.SEGMENTS_PER_APPEND)]
    fine = S(3, 1, 100 << 16, -(10 << 16), 5 << 12, 16)  # intervals 100, 90, 85 µs
    out = [
        play(
            "plain steps and a dwell (protocol v1 semantics)",
            [[S(3, 1, 1000), S(0, 1, 5000), S(2, 0, 333), S(1, 1, 70001)]],
        ),
        play("one ramp: 100, 90, 85 µs", [[fine]]),
        play(
            "ramp with rounding: 100.5 µs falling by 0.25 µs, jerk 2^-12 µs",
            [[S(400, 0, 201 << 15, -(1 << 20), 1 << 12, 10)]],
        ),
        play("single steps: plain and ramp, interval 65535.99998 µs", [[S(1, 1, 20), S(1, 0, 0xFFFFFFFF, 0, 0, 0)]]),
        play("largest scale, negative jerk", [[S(5, 1, 3000 << 16, -100 * 256, -2, 24)]]),
        play(f"2 Hz / 1.5 mm regular wave, one cycle: {len(fitted)} segments for {t.size} steps", chunks),
        refuse(
            "not monotone: 100, 90, 100 µs",
            [fine, S(3, 1, 100 << 16, -(10 << 16), 20 << 12, 16)],
            p.Result.BAD_VALUE,
            1,
        ),
        refuse("a ramp dwell", [fine, S(0, 1, 100 << 16, 0, 0, 0)], p.Result.BAD_VALUE, 1),
        refuse("scale 25", [fine, S(2, 1, 100 << 16, 0, 0, 25)], p.Result.BAD_VALUE, 1),
        refuse("plain with a delta", [S(2, 1, 100, 5, 0, sg.PLAIN)], p.Result.BAD_VALUE, 0),
        refuse("interval falls below zero", [S(40, 1, 100 << 16, -(10 << 16), 0, 16)], p.Result.BAD_VALUE, 0),
        refuse("jerk too large for the steps", [S(60000, 1, 100 << 16, 0, (1 << 23) - 1, 24)], p.Result.BAD_VALUE, 0),
        refuse("11 kHz: a ramp ending at 85 µs", [fine], p.Result.RATE_LIMIT, 0, rate=11_000),
        refuse(
            "11 kHz: a ramp starting at 85 µs", [S(3, 1, 85 << 16, 5 << 16, 0, 16)], p.Result.RATE_LIMIT, 0, rate=11_000
        ),
        refuse("11 kHz: plain at 90 µs", [S(3, 1, 100), S(3, 1, 90)], p.Result.RATE_LIMIT, 1, rate=11_000),
    ]
    reserved = bytearray(p.pack_segments([fine, S(3, 1, 100)]))
    reserved[1 + p.SEGMENT_BYTES + 2] |= p.CTL_RESERVED
    plain_scale = bytearray(p.pack_segments([S(3, 1, 100)]))
    plain_scale[1 + 2] |= 3
    out += [
        {
            "kind": "refuse",
            "name": "reserved ctl bit",
            "max_step_rate_hz": "50000",
            "wire": reserved.hex(),
            "result": str(int(p.Result.BAD_VALUE)),
            "first_bad": "1",
        },
        {
            "kind": "refuse",
            "name": "plain with scale bits",
            "max_step_rate_hz": "50000",
            "wire": plain_scale.hex(),
            "result": str(int(p.Result.BAD_VALUE)),
            "first_bad": "0",
        },
    ]
    return out


def write(path: Path, comment: str, vectors: list[dict[str, str]]) -> str:
    lines = [json.dumps(v) for v in vectors]
    text = json.dumps({"comment": comment})[:-1] + ', "vectors": [\n' + ",\n".join(lines) + "\n]}\n"
    if path is not None:
        path.write_text(text)
    return text


FRAMES_COMMENT = (
    "frames of protocol v2 (wire = COBS + 0x00) and rejected blocks with their FrameError code; "
    "written by firmware/vectors/generate.py, read by firmware/tests and tests/drivers"
)
SEGMENTS_COMMENT = (
    "APPEND payloads of protocol v2 with every step time (µs after START) the board makes for them, "
    "and segments the board refuses (result code, index of the first bad one); written by "
    "firmware/vectors/generate.py, read by firmware/tests and tests/drivers"
)


def texts() -> dict[str, str]:
    """File name -> the text this script writes."""
    return {
        "frames.json": write(None, FRAMES_COMMENT, _frames()),  # type: ignore[arg-type]
        "segments.json": write(None, SEGMENTS_COMMENT, _segments()),
    }  # type: ignore[arg-type]


if __name__ == "__main__":
    for name, text in texts().items():
        tmp = HERE / (name + ".tmp")
        tmp.write_text(text)
        tmp.replace(HERE / name)
        print(f"wrote {HERE / name}", file=sys.stderr)
