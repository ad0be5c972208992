"""sessions/bench/record.py directly, at the simulated rig's small size: a raw and a dots-mode run through the
real recorder, the figures' accounting, the limit it writes and the recorder then reads, and no data left behind.
Speed is reported, never asserted.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from tankside.sessions.bench.record import run_record_bench
from tankside.sessions.recording.settings import LIMITS_FILE, limit_key, measured_limit

W, H, FPS, SECONDS = 320, 240, 25.0, 1.0


def bench(data: Path, mode: str, write_limit: bool = True) -> dict[str, Any]:
    return run_record_bench(
        width=W, height=H, fps=FPS, duration_s=SECONDS, mode=mode, burst_s=0.3, data_dir=data,
        write_limit=write_limit, preroll_s=0.2,
    )  # fmt: skip


def test_raw_bench_records_a_run_and_writes_the_limit_the_recorder_reads(tmp_path: Path) -> None:
    out = bench(tmp_path, "raw")
    assert out["paced_state"] == "complete" and out["size"] == f"2 × {W}×{H}" and out["mode"] == "raw"
    recorded, dropped = int(out["frames_recorded"]), int(out["frames_dropped"])
    assert recorded + dropped == round(SECONDS * FPS) and recorded > 0
    assert float(out["burst_pairs_per_s"]) > 0 and float(out["stored_mb"]) > 0
    assert float(out["burst_ratio"]) > 1.0  # lossless compression of the dot images
    assert {c["codec"] for c in out["codecs"]} >= {out["codec"]}
    sustainable = float(out["sustainable_fps"])
    if dropped == 0:  # a clean paced run: at least the rate it ran at
        assert sustainable >= FPS
    else:  # never more than it achieved
        assert sustainable <= recorded / SECONDS
    limits = json.loads((tmp_path / LIMITS_FILE).read_text())
    assert list(limits) == [limit_key(W, H, "raw")]
    assert limits[limit_key(W, H, "raw")]["sustainable_fps"] == round(sustainable, 1)
    assert measured_limit(tmp_path, W, H, "raw") == round(sustainable, 1)
    assert [p.name for p in tmp_path.iterdir()] == [LIMITS_FILE]  # the benchmark's run and store are gone


def test_dots_bench_measures_the_live_path_and_keeps_other_limits(tmp_path: Path) -> None:
    (tmp_path / LIMITS_FILE).write_text(json.dumps({"raw:64x48": {"sustainable_fps": 12.0}}))
    out = bench(tmp_path, "dots")
    assert out["paced_state"] == "complete"
    assert float(out["dots_burst_pairs_per_s"]) > 0
    assert int(out["live_reconstructed"]) > 0  # the dots came from the live path
    limits = json.loads((tmp_path / LIMITS_FILE).read_text())
    assert limits["raw:64x48"] == {"sustainable_fps": 12.0}  # another size's measurement is kept
    assert limit_key(W, H, "dots") in limits


def test_without_write_limit_nothing_is_written(tmp_path: Path) -> None:
    out = bench(tmp_path, "raw", write_limit=False)
    assert out["paced_state"] == "complete"
    assert list(tmp_path.iterdir()) == []
    assert measured_limit(tmp_path, W, H, "raw") is None
    assert len(out["load_avg_before"]) == len(out["load_avg_after"]) == 3  # the machine's load is reported
    assert out["cpus"] >= 1 and out["peak_rss_mb"] > 0
