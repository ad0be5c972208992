"""sessions/bench/reconstruct.py directly (the CLI's keys are checked in test_benchmark_smoke.py): the paced live
budget's accounting on a real Reconstructor, and the PNG path (decode-only against ``reconstruct_run``) with the
Hough baseline capped at the pairs rendered.  Speed is reported, never asserted.
"""

from __future__ import annotations

import numpy as np
from flume_scenes import renderer
from tankside.pipeline.stereo.reconstruction import ReconstructionConfig, Reconstructor
from tankside.sessions.bench.reconstruct import live_budget, run_benchmark


def test_live_budget_accounts_for_every_paced_pair() -> None:
    r = renderer(seed=1)
    frames = r.frames(4, fps=50.0)
    with Reconstructor(r.rig, ReconstructionConfig()) as rec:
        first = rec.process(frames[-1].images)  # the grid, acquired on the last pair as a run would have
        assert np.isfinite(first.xyz).any()
        out = live_budget(rec, frames, fps=20.0, seconds=0.5, ring=4)
    assert out["live_fps"] == 20.0 and out["live_pairs"] == 10
    assert out["live_reconstructed"] + out["live_dropped"] == 10 and out["live_reconstructed"] >= 1
    assert out["live_cores"] > 0 and out["live_cpu_ms_per_pair"] > 0 and out["live_wall_s"] >= 0.45
    assert out["live_max_lag_ms"] >= 0


def test_png_path_and_a_baseline_capped_at_the_pairs_rendered() -> None:
    out = run_benchmark(pairs=2, baseline_pairs=5, png_pairs=2)
    assert out["pairs"] == 2 and out["baseline_pairs"] == 2  # min(baseline_pairs, pairs)
    assert out["png_pairs"] == 2
    assert isinstance(out["png_decode_s"], float) and out["png_decode_s"] > 0
    assert isinstance(out["png_reconstruct_s"], float) and out["png_reconstruct_s"] > 0
    assert out["png_reconstruct_over_decode"] == out["png_reconstruct_s"] / out["png_decode_s"]
    assert out["image_size"] == [2048, 1536] and out["grid"] == "27x50"  # the thesis' camera and pattern
    assert out["wrong_index"] == 0 and isinstance(out["z_rmse_mm"], float) and out["z_rmse_mm"] < 0.05
    assert "live_fps" not in out  # no live budget unless asked
