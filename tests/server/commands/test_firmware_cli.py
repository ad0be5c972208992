"""``tankside firmware bench``: the thin command over drivers/firmware_bench.py (the Mega bench itself runs in
tests/firmware/test_fast_step_path.py under simavr)."""

from __future__ import annotations

import json

from tankside.server.cli import build_app
from typer.testing import CliRunner


def test_bench_pc_prints_the_report_as_json() -> None:
    res = CliRunner().invoke(build_app(), ["firmware", "bench", "--board", "pc", "--json"])
    assert res.exit_code == 0, res.output
    report = json.loads(res.output)
    assert report["board"] == "pc" and report["worst_late_us"] == 0.0
    assert report["queue_capacity_segments"] == 4096 and report["queue_seconds_at_max_rate"] > 2.0
    assert {"max_step_rate_hz", "mean_late_us", "flash_bytes", "ram_bytes"} <= set(report)


def test_an_unported_or_unknown_board_is_refused_by_name() -> None:
    for board, words in (("cortex-m4", "not built"), ("uno", "one of mega2560, pc, cortex-m4")):
        res = CliRunner().invoke(build_app(), ["firmware", "bench", "--board", board])
        assert res.exit_code == 2 and words in res.output, res.output
