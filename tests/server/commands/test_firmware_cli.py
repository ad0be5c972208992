"""``tankside firmware bench``: the thin command over drivers/firmware_bench.py (the Mega bench itself runs in
tests/firmware/test_fast_step_path.py under simavr, the Cortex-M4 bench in tests/firmware/test_m4_build.py under
QEMU)."""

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


def test_an_unknown_board_is_refused_by_name() -> None:
    res = CliRunner().invoke(build_app(), ["firmware", "bench", "--board", "uno"])
    assert res.exit_code == 2 and "one of mega2560, pc, cortex-m4" in res.output, res.output


def test_the_text_report_carries_the_note() -> None:
    """What the figures are (simulated time, QEMU's instruction clock) is printed with them, not only in JSON."""
    res = CliRunner().invoke(build_app(), ["firmware", "bench", "--board", "pc"])
    assert res.exit_code == 0 and "pc: max" in res.output and "every step at its exact simulated time" in res.output
