"""The benchmark runs end to end and reports every key the contract names (speed is not asserted here)."""

import json

from tankside.server.cli import build_app
from typer.testing import CliRunner


def test_bench_reconstruct_json_keys():
    res = CliRunner().invoke(
        build_app(),
        [
            "bench",
            "reconstruct",
            "--pairs",
            "3",
            "--baseline-pairs",
            "1",
            "--live-fps",
            "20",
            "--live-s",
            "0.5",
            "--json",
        ],
    )
    assert res.exit_code == 0, res.output
    r = json.loads(res.output)
    for k in (
        "pairs_per_s",
        "baseline_pairs_per_s",
        "z_rmse_mm",
        "xy_rmse_mm",
        "coverage",
        "peak_rss_mb",
        "cpu_ms_per_pair",
        "baseline_cpu_ms_per_pair",
        "live_cores",
        "live_cpu_ms_per_pair",
    ):
        assert isinstance(r[k], float) and r[k] > 0, k
    # process CPU over every thread: less than the Hough baseline's, and no more than every core for the wall time
    assert r["cpu_ms_per_pair"] < r["baseline_cpu_ms_per_pair"]
    assert r["cpu_ms_per_pair"] <= 1000 / r["pairs_per_s"] * r["cpus"] * 1.05
    assert r["live_pairs"] == 10 and r["live_reconstructed"] + r["live_dropped"] == r["live_pairs"]
    assert r["live_cores"] <= r["cpus"]
    assert r["z_rmse_mm"] < 0.05 and r["coverage"] > 0.995 and r["wrong_index"] == 0
    assert r["baseline_z_rmse_mm"] > r["z_rmse_mm"]


def test_bench_markers_json_keys() -> None:
    """A short run: the keys the report needs and an accuracy that can fail (speed is reported, not asserted)."""
    from tankside.sessions.bench.markers import run_marker_benchmark

    r = run_marker_benchmark(pairs=6)
    assert {"pairs_per_s", "cpu_ms_per_pair", "first_pair_ms", "rmse_mm", "swaps", "pitch_rmse_deg"} <= set(r)
    assert r["measured_percent"] == 100.0 and r["swaps"] == 0 and r["rmse_mm"] < 0.05
