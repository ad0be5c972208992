"""The Python protocol codec agrees with the shared vectors that the firmware tests also check."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import pytest
from tankside.drivers import protocol as p
from tankside.pipeline.wavemaker import step_segments as sg
from tankside.pipeline.wavemaker.step_segments import Segment

VECTORS = Path(__file__).resolve().parents[2] / "firmware" / "vectors"


def _vectors(kind: str) -> list[dict[str, str]]:
    out = []
    for name in ("cobs_crc.json", "frames.json"):
        out += [v for v in json.loads((VECTORS / name).read_text())["vectors"] if v["kind"] == kind]
    assert out, f"no {kind} vectors"
    return out


@pytest.mark.parametrize("v", _vectors("crc"), ids=lambda v: v["name"])
def test_crc(v: dict[str, str]) -> None:
    assert p.crc16_ccitt(bytes.fromhex(v["data"])) == int(v["crc"], 16)


@pytest.mark.parametrize("v", _vectors("cobs"), ids=lambda v: v["name"])
def test_cobs(v: dict[str, str]) -> None:
    dec, enc = bytes.fromhex(v["decoded"]), bytes.fromhex(v["encoded"])
    assert p.cobs_encode(dec) == enc
    assert p.cobs_decode(enc) == dec


@pytest.mark.parametrize("v", _vectors("frame"), ids=lambda v: v["name"])
def test_frames(v: dict[str, str]) -> None:
    wire = bytes.fromhex(v["wire"])
    payload = bytes.fromhex(v["payload"])
    assert p.encode_frame(int(v["type"], 16), int(v["seq"], 16), payload) == wire
    (frame,) = p.FrameReader().feed(wire)
    assert frame == p.Frame(int(v["type"], 16), int(v["seq"], 16), payload)


@pytest.mark.parametrize("v", _vectors("bad"), ids=lambda v: v["name"])
def test_bad_frames_rejected_with_reason(v: dict[str, str]) -> None:
    (item,) = p.FrameReader().feed(bytes.fromhex(v["wire"]))
    assert isinstance(item, p.BadFrame)
    assert int(item.code) == int(v["error"])


def test_reader_splits_stream_and_survives_garbage() -> None:
    a = p.encode_frame(p.Cmd.HELLO, 1)
    b = p.encode_frame(p.Cmd.STATUS, 2, b"\x00\x01")
    items = p.FrameReader().feed(b"\x00" + a + b"\x13\x37\x00" + b)
    assert [type(i) for i in items] == [p.Frame, p.BadFrame, p.Frame]


def test_segment_packing_limits() -> None:
    full = p.pack_segments([(1, 1, 100)] * p.SEGMENTS_PER_APPEND)
    assert len(full) == 1 + 13 * 18 <= p.MAX_PAYLOAD
    p.encode_frame(p.Cmd.APPEND, 1, full)
    with pytest.raises(p.ProtocolError, match="19 segments"):
        p.pack_segments([(1, 1, 100)] * 19)
    with pytest.raises(p.ProtocolError, match="exceeds the limit 240 bytes"):
        p.encode_frame(1, 1, bytes(241))
    with pytest.raises(p.ProtocolError, match="24 bits"):
        p.pack_segment(Segment(2, 1, 100 << 16, 1 << 23, 0, 10))


def test_segment_wire_layout() -> None:
    """steps u16, ctl u8 (bit 7 direction, bit 6 ramp, bits 0..4 scale), interval u32, delta i24, jerk i24."""
    assert p.pack_segment((3, 1, 1000)).hex() == "030080e8030000000000000000"  # plain, as v1 had it
    ramp = Segment(0x1234, 0, 0x01020304, -2, 0x7FFFFF, 24)
    assert p.pack_segment(ramp).hex() == "3412" + "58" + "04030201" + "feffff" + "ffff7f"
    assert p.unpack_segments(p.pack_segments([(3, 1, 1000), ramp])) == [Segment(3, 1, 1000), ramp]
    with pytest.raises(p.ProtocolError, match="reserved bit"):
        p.unpack_segment(bytes.fromhex("0300a0e8030000000000000000"))


def test_vector_files_are_current() -> None:
    """The committed vectors are what firmware/vectors/generate.py writes (rerun it after a format change)."""
    spec = importlib.util.spec_from_file_location("generate", VECTORS / "generate.py")
    assert spec and spec.loader
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    for name, text in gen.texts().items():
        assert (VECTORS / name).read_text() == text, (
            f"firmware/vectors/{name} is stale: run .venv/bin/python firmware/vectors/generate.py"
        )


def _segment_vectors(kind: str) -> list[dict[str, str]]:
    out = [v for v in json.loads((VECTORS / "segments.json").read_text())["vectors"] if v["kind"] == kind]
    assert len(out) >= 5
    return out


@pytest.mark.parametrize("v", _segment_vectors("play"), ids=lambda v: v["name"])
def test_segment_vectors_expand_to_the_boards_step_times(v: dict[str, str]) -> None:
    """The C++ executor plays these payloads (firmware/tests); the Python expansion gives the same times."""
    segs = [s for w in v["wire"].split() for s in p.unpack_segments(bytes.fromhex(w))]
    assert all(p.board_check(s, int(v["max_step_rate_hz"])) == p.Result.OK for s in segs)
    t, d = sg.expand(segs)
    assert t.tolist() == [int(x) for x in v["times"].split(",")]
    assert "".join("+" if x > 0 else "-" for x in d) == v["dirs"]


@pytest.mark.parametrize("v", _segment_vectors("refuse"), ids=lambda v: v["name"])
def test_segment_vectors_refused_like_the_board(v: dict[str, str]) -> None:
    payload = bytes.fromhex(v["wire"])
    results = []
    for i in range(payload[0]):
        try:
            seg = p.unpack_segment(payload[1 + 13 * i : 14 + 13 * i])
        except p.ProtocolError:
            results.append(p.Result.BAD_VALUE)
            continue
        results.append(p.board_check(seg, int(v["max_step_rate_hz"])))
    first = next(i for i, r in enumerate(results) if r != p.Result.OK)
    assert (first, int(results[first])) == (int(v["first_bad"]), int(v["result"]))


def test_ramp_closed_form_by_hand() -> None:
    """t_k = S + floor((2^43 + k v0 + C(k,2) d0 + C(k,3) j) / 2^44), computed here with Python integers."""
    seg = Segment(300, 1, 201 << 15, -(1 << 20), 1 << 12, 10)  # 100.5 µs, -0.25 µs/step, +2^-12 µs/step²
    v0, d0, j = seg.interval << 28, seg.delta << 22, seg.jerk << 20
    want = [
        1000 + ((1 << 43) + k * v0 + math.comb(k, 2) * d0 + math.comb(k, 3) * j) // (1 << 44) for k in range(1, 301)
    ]
    assert sg.expand([seg], start_us=1000)[0].tolist() == want
    assert want[:3] == [1000 + 101, 1000 + 201, 1000 + 301]  # 100.5 + 0.5, +100.25, +100.0 (rounded)
