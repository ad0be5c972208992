"""``tankside record --duration reflection``: stop when the wall reflection reaches the region of interest,
from the session's flume length, region and depth through the analysis calculator (thesis §2.3.3)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from rec_helpers import record_cmd, run_cli, write_plan
from tankside.sessions.archive.index import Archive
from tankside.sessions.archive.journal import Journal
from tankside.sessions.errors import RecordingError
from tankside.sessions.recording.reflection_stop import reflection_stop

G_MM_S2 = 9806.65
FLUME = {"flume_length_mm": 300.0, "roi_x_mm": [50.0, 150.0]}


def _group_celerity(f_hz: float, h_mm: float) -> float:
    """Linear group celerity from the dispersion relation, solved here by bisection (independent check)."""
    w = 2 * math.pi * f_hz
    lo, hi = 1e-9, 1.0
    for _ in range(200):
        k = 0.5 * (lo + hi)
        lo, hi = (k, hi) if G_MM_S2 * k * math.tanh(k * h_mm) < w * w else (lo, k)
    kh = k * h_mm
    return 0.5 * (w / k) * (1 + 2 * kh / math.sinh(2 * kh))


def test_stop_time_from_the_session_flume() -> None:
    header = {"waveform": "regular", "parameters": json.dumps({"freq_hz": 2.0, "amp_mm": 1.0})}
    st = reflection_stop(FLUME, 50.0, header, preroll_s=0.5)
    c = _group_celerity(2.0, 50.0)
    assert st.celerity == "group" and st.celerity_mm_s == pytest.approx(c, rel=1e-6)
    assert st.duration_s == pytest.approx(0.5 + (2 * 300.0 - 150.0) / c, rel=1e-6)
    assert st.window_s[0] == pytest.approx(0.5 + 150.0 / c + 0.5, rel=1e-6) and st.window_s[1] == st.duration_s
    irregular = reflection_stop(FLUME, 50.0, {"waveform": "irregular", "parameters": "{}"}, preroll_s=0.5)
    assert irregular.celerity == "shallow"  # no single frequency: the fastest linear wave, never late
    assert irregular.duration_s == pytest.approx(0.5 + 450.0 / math.sqrt(G_MM_S2 * 50.0), rel=1e-6)
    assert irregular.duration_s < st.duration_s


@pytest.mark.parametrize(
    ("rig", "depth", "needs"),
    [
        ({}, 50.0, "flume length (--flume-length MM), region of interest along the flume (--roi X0:X1 mm)"),
        ({"flume_length_mm": 300.0}, None, "region of interest along the flume (--roi X0:X1 mm), water depth"),
    ],
)
def test_missing_session_fields_are_named(rig: dict[str, object], depth: float | None, needs: str) -> None:
    with pytest.raises(RecordingError, match=r"needs the session's " + needs.replace("(", r"\(").replace(")", r"\)")):
        reflection_stop(rig, depth, {"parameters": "{}"}, preroll_s=0.5)


def test_no_reflection_free_time_is_refused() -> None:
    short = {"flume_length_mm": 200.0, "roi_x_mm": [50.0, 150.0]}  # the reflection is back before one period
    with pytest.raises(RecordingError, match=r"no reflection-free time on this flume: .* at 1\.\d+ s, before "):
        reflection_stop(short, 50.0, {"parameters": json.dumps({"freq_hz": 2.0})}, preroll_s=0.5)
    with pytest.raises(RecordingError, match="lie inside the flume"):
        reflection_stop({"flume_length_mm": 100.0, "roi_x_mm": [50.0, 150.0]}, 50.0, {}, preroll_s=0.5)


def test_record_stops_at_the_reflection_free_time(tmp_path: Path) -> None:
    plan = write_plan(tmp_path / "PLAN.csv", freq_hz=2.0, cycles=6)
    args = record_cmd(tmp_path, plan, 0.0, "R", "--flume-length", "300", "--roi", "50:150", "--depth", "50")
    args[args.index("--duration") + 1] = "reflection"
    bad_args = list(args)
    bad_args[bad_args.index("--session") + 1] = "NoFlume"
    for flag in ("--flume-length", "--roi", "--depth"):
        i = bad_args.index(flag)
        del bad_args[i : i + 2]
    bad = run_cli(*bad_args[1:], check=False)
    assert bad.returncode == 2 and "needs the session's flume length" in bad.stderr, bad.stderr
    rec = json.loads(run_cli(*args[1:]).stdout)
    expected = 0.5 + (600.0 - 150.0) / _group_celerity(2.0, 50.0)
    assert rec["state"] == "complete", rec
    assert rec["duration_s"] == pytest.approx(expected, abs=1e-3)
    assert rec["frames_recorded"] + rec["frames_dropped"] == round(expected * 100)
    d = tmp_path / rec["directory"]
    meta = json.loads((d / "run.json").read_text())
    assert meta["rig"]["reflection_stop"]["t_ref_s"] == pytest.approx(expected, rel=1e-6)
    last = max(r["id"] for r in Journal.read(d / "journal.jsonl") if r["k"] == "frame")
    assert last / 100 < expected <= (last + 1) / 100 + 1e-3  # the last frame is the last before the reflection
    a = Archive(tmp_path)
    assert a.find_session("R").rig_config == FLUME and a.find_session("R").water_depth_mm == 50.0
    assert [n for _r, n in a.runs()] == ["R"]  # the refused run left nothing behind
    a.close()
