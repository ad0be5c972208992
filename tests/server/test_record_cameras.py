"""The probes of a board-triggered run share the frames' clock (issue 13: probe and frame times share the board clock).

``tankside record --config`` through two virtual-flume GigE Vision cameras (``tankside sim gige``, Aravis on
loopback) triggered by the firmware simulator, which also streams the probes: frame ``i`` is trigger ``i + 1``, at
trigger 1's board time (the first pair's GVSP time stamp: the edge's board µs on the trigger cable, journaled as
``trigger_board_time``) + ``i`` / rate, and every probe sample carries its board µs.  So a sample's run time must be
its board time less trigger 1's, to the board clock's 1 µs tick, in the journal and in the products (probes.csv):
a sample and the frame at the same board time agree.  The STATUS round-trip anchor (the clock of host-paced runs)
puts trigger 1 later than the run's tick by the TRIGGER command's latency: the run stores that offset, and the test
prints it.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from gige_helpers import serials, sim_gige
from rec_helpers import calibrate_sim_probes, record_cmd, write_plan
from tankside.sessions.archive.journal import Journal

TICK_S = 1e-6  # board time is counted in whole µs (firmware/PROTOCOL.md)
FPS = 50.0


@pytest.fixture(scope="module")
def plan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_plan(tmp_path_factory.mktemp("plan") / "PLAN.csv", freq_hz=2.0, amp_mm=1.0, cycles=2)


def _event(journal: list[dict[str, Any]], name: str) -> dict[str, Any]:
    found = [e for e in journal if e.get("k") == "event" and e.get("name") == name]
    assert found, f"no {name} event in the journal: {[e.get('name') for e in journal if e.get('k') == 'event']}"
    return found[-1]


def test_probe_samples_of_a_board_triggered_run_are_on_the_frames_clock(tmp_path: Path, plan: Path) -> None:
    data = tmp_path / "data"
    calibrate_sim_probes(data)  # the samples in mm: the products (probes.csv) hold them
    with sim_gige(tmp_path, serials("T")) as sim:
        p = subprocess.run(
            record_cmd(data, plan, 1.5, "G", "--config", sim["rig"], "--fps", str(FPS)),
            capture_output=True,
            text=True,
            timeout=300,
            env={**os.environ, "COLUMNS": "200"},
        )
    assert p.stdout.strip(), f"tankside record printed nothing (exit {p.returncode}): {p.stderr[-3000:]}"
    rec = json.loads(p.stdout.strip().splitlines()[-1])
    assert p.returncode == 0 and rec["state"] == "complete", rec.get("reason")
    run = data / rec["directory"]
    journal = list(Journal.read(run / "journal.jsonl"))
    trigger = _event(journal, "trigger_board_time")["detail"]
    assert trigger["rate_hz"] == pytest.approx(FPS, rel=1e-9)  # 20 000 µs: frame i at trigger 1 + i · 20 ms
    trigger1_us = round(trigger["board_s"] * 1e6)  # the cameras' stamp of trigger 1's frames

    src = _event(journal, "probe_source")["detail"]
    assert src["source"] == "board", src

    # each sample's run time is its board time since trigger 1 (the frames' clock), to the board's tick
    samples = [
        (r["board_us"] + k * r["period_us"], t) for r in journal if r.get("k") == "probe" for k, t in enumerate(r["t"])
    ]
    assert len(samples) >= 140, len(samples)  # 1.5 s at 100 Hz, the edges of the window aside
    board_us = np.array([b for b, _ in samples], dtype=np.int64)
    t = np.array([v for _, v in samples])
    on_frames = (board_us - trigger1_us) / 1e6  # the run time of that board time on the frames' clock
    err = t - on_frames
    print(f"probe t − frames' clock: max |error| {np.abs(err).max() * 1e6:.3f} µs over {len(t)} samples")
    assert np.abs(err).max() <= TICK_S
    # e.g. the sample nearest frame 25's board time: its time is frame 25's (25 / 50 Hz) plus the board time between
    i = int(np.argmin(np.abs(board_us - (trigger1_us + 25 * 20_000))))
    assert t[i] == pytest.approx(25 / FPS + (board_us[i] - trigger1_us - 25 * 20_000) / 1e6, abs=TICK_S)

    base = src.get("time_base")
    meta = json.loads((run / "run.json").read_text())
    assert meta["probes"]["time_base"] == base  # run.json says which clock, as the journal does
    assert base["clock"] == "trigger", base
    assert base["trigger1_board_us"] == trigger1_us and base["uncertainty_ms"] == pytest.approx(TICK_S * 1e3)

    # the products use those times: probes.csv's t column is the journal's
    with open(run / rec["products"]["probes"], newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][0] == "t_s" and len(rows) - 1 == len(t)
    assert np.allclose([float(r[0]) for r in rows[1:]], t, atol=TICK_S, rtol=0)

    # the STATUS anchor (the clock a host-paced run uses) puts trigger 1 off the frames' tick by the trigger's latency
    anchor = src["clock"]
    t0 = next(r for r in journal if r.get("k") == "start")["t0_monotonic"]
    status_t1 = anchor["monotonic_s"] + (trigger1_us - anchor["board_us"]) / 1e6 / anchor["time_scale"] - t0
    status_ms, trigger_ms = base["status_uncertainty_ms"], base["uncertainty_ms"]
    print(f"STATUS anchor: trigger 1 at {status_t1 * 1e3:+.3f} ms ± {status_ms} ms; trigger clock: 0 ± {trigger_ms} ms")
    assert base["status_offset_ms"] == pytest.approx(status_t1 * 1e3, abs=1.5e-3)
    assert status_t1 > TICK_S  # the anchor is off by more than the board's tick: what the trigger clock removes
