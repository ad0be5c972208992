"""A station recording stores the board's streamed probe samples (issue 13 item 4), not host-side values.

Through the real station app, its link process and the firmware simulator, whose probe reads the run's simulated
surface at the probe's position (the simulation-only water file, ``drivers/probe_stream.py``): the journal's probe
records come from the board (``probe_source`` says so, with the calibration used), at the board's rate, spaced by
exactly its period, on the frames' clock (run seconds), and their values match the simulated water at the probe.
Without a calibration the counts are stored as counts; an e-stop keeps the samples so far and ends the stream.

Tolerance, from the simulator's noise model: the probe reads ``offset + gain · level + noise`` counts, noise σ 3
counts at 200 counts/mm (0.015 mm), rounded to whole counts (0.005 mm steps); a time error δ (the board clock's
anchor is good to ± half its STATUS round trip, stored with the run) adds at most ``2π f a δ``.  So the residual
RMS must be within 2σ plus that term, and no residual beyond 6σ + 0.005 mm plus it."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from rec_helpers import calibrate_sim_probes
from station_helpers import journal_of, plan_station, wait_until
from tankside.drivers import protocol as p
from tankside.pipeline.wavemaker import step_schedule as ss
from tankside.pipeline.wavemaker import waveforms as wf
from tankside.pipeline.wavemaker.rig import WavemakerRig
from tankside.sessions.recording.sim_rig import plan_surface

pytestmark = pytest.mark.usefixtures("simulator")

NOISE_MM = 3.0 / 200.0  # SimOptions: probe_noise 3 counts, probe_gain 200 counts/mm
STEP_MM = 1.0 / 200.0  # one count
FREQ_HZ = 2.0


@pytest.fixture
def station(tmp_path: Path) -> Iterator[tuple[TestClient, ss.StepPlan, Path]]:
    plan = ss.plan(wf.regular(FREQ_HZ, 1.5, 16, ramp_cycles=1), WavemakerRig.from_toml(None))
    for c in plan_station(tmp_path / "data", plan):
        yield c, plan, tmp_path / "data"


def _record(c: TestClient, data: Path, **body: Any) -> tuple[int, Path]:
    req = {"session": "P", "plan_path": "plans/PLAN.csv", "fps": 100.0, "preroll_s": 0.5, "prerender": True, **body}
    r = c.post("/api/record", json=req)
    assert r.status_code == 202, r.text
    run_id = r.json()["run_id"]
    return run_id, data / c.get(f"/api/runs/{run_id}").json()["directory"]


def _event(journal: list[dict[str, Any]], name: str) -> dict[str, Any]:
    found = [e for e in journal if e.get("k") == "event" and e.get("name") == name]
    assert found, f"no {name} event in the journal"
    return found[-1]


def _samples(journal: list[dict[str, Any]], kind: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(run t s, values (N, C), board µs) of the journal's ``kind`` records."""
    t, v, us = [], [], []
    for r in journal:
        if r.get("k") == kind:
            t += r["t"]
            v += r["mm" if kind == "probe" else "counts"]
            us += [r["board_us"] + i * r["period_us"] for i in range(len(r["t"]))]
    return np.asarray(t), np.asarray(v, dtype=np.float64), np.asarray(us, dtype=np.int64)


def test_a_station_recording_stores_the_boards_probe_stream_of_the_simulated_water(station) -> None:  # type: ignore[no-untyped-def]
    c, _plan, data = station
    # no calibration yet: the board's counts are stored as counts, and the run says so
    run_id, run_dir = _record(c, data, duration_s=1.5)
    wait_until(lambda: not c.get("/api/record").json()["running"], 120, "first run end")
    assert c.get(f"/api/runs/{run_id}").json()["state"] == "complete"
    journal = journal_of(run_dir)
    src = _event(journal, "probe_source")["detail"]
    assert src["source"] == "board" and src["names"] == ["probe0", "probe1", "probe2"], src
    assert set(src["units"].values()) == {"counts"} and not any(src["calibration"].values()), src
    assert not [r for r in journal if r.get("k") == "probe"], "mm invented without a calibration"
    t, counts, _us = _samples(journal, "probe_counts")
    assert counts.shape[1] == 3 and len(t) >= 100 * (1.5 - 1.0) and np.all(counts > 30000), (counts.shape, counts[:3])

    # one calibration under another name: the Probes page's routine reads input 0, so channel 0 alone is in mm
    calibrate_sim_probes(data, ("wp1",))
    run_id, run_dir = _record(c, data, duration_s=1.0)
    wait_until(lambda: not c.get("/api/record").json()["running"], 120, "second run end")
    src = _event(journal_of(run_dir), "probe_source")["detail"]
    assert src["units"] == {"probe0": "mm", "probe1": "counts", "probe2": "counts"}, src["units"]
    assert src["calibration"]["probe0"]["probe"] == "wp1", src["calibration"]

    calibrate_sim_probes(data)
    duration = 4.0
    run_id, run_dir = _record(c, data, duration_s=duration)
    wait_until(lambda: not c.get("/api/record").json()["running"], 120, "run end")
    run = c.get(f"/api/runs/{run_id}").json()
    assert run["state"] == "complete", run["reason"]
    journal = journal_of(run_dir)
    src = _event(journal, "probe_source")["detail"]
    meta = json.loads((run_dir / "run.json").read_text())
    assert meta["probes"]["source"] == "board", meta["probes"]
    assert meta["probes"]["calibration"]["probe2"]["file"].endswith("probe2.json"), meta["probes"]
    print("probe_source", {k: src[k] for k in ("first_sample_s", "start_timing", "clock")})
    # the stream starts in the cameras' 0.2 s pre-roll, on a loaded machine later: samples from then on
    first = max(0.0, src["first_sample_s"])
    assert first < 1.0, f"the stream started {first:.2f} s into the run"
    assert src["source"] == "board" and set(src["units"].values()) == {"mm"} and src["sim_water"]["given"], src
    assert not [r for r in journal if r.get("k") == "probe_counts"]
    t, mm, us = _samples(journal, "probe")
    period_us = src["period_us"]
    assert period_us == 10_000 and src["rate_hz"] >= 100
    # ≥ 100 samples/s per channel over the whole run, times spaced by exactly the board period
    assert mm.shape == (len(t), 3) and abs(len(t) - (duration - first) * 1e6 / period_us) <= 1, (mm.shape, len(t))
    assert np.all(np.diff(us) == period_us), np.unique(np.diff(us))
    assert np.all(np.abs(np.diff(t) - period_us / 1e6) < 2e-6), np.unique(np.round(np.diff(t), 7))
    assert first <= t[0] < first + period_us / 1e6 and duration - period_us / 1e6 <= t[-1] < duration
    # the frames' clock: run seconds since frame 0, as the frames' t
    frames = [r["t"] for r in journal if r.get("k") == "frame"]
    assert len(frames) == run["frames_recorded"] and max(frames) < duration
    # the values: the run's simulated surface at each probe's position (x, y)
    water = plan_surface(ss.StepPlan.read_csv(data / "plans" / "PLAN.csv").header, 0.5, 50.0)
    delta_s = src["clock_uncertainty_ms"] / 1e3
    assert delta_s < 0.025, f"clock anchor ± {delta_s * 1e3:.1f} ms: too coarse to check the times"
    for j, (x, y) in enumerate(src["positions_mm"]):
        eta = np.array([float(water(x, y, float(ti))) for ti in t])
        assert np.ptp(eta) > 1.0, f"the wave never reached probe {j} at x = {x} mm: nothing to compare"
        res = mm[:, j] - eta
        slope = 2 * math.pi * FREQ_HZ * float(np.abs(eta).max())  # mm/s at most
        rms, worst = float(np.sqrt(np.mean(res**2))), float(np.abs(res).max())
        print(
            f"probe{j} at x = {x} mm: {len(t)} samples, residual RMS {rms:.4f} mm, max {worst:.4f} mm, "
            f"clock ± {delta_s * 1e3:.2f} ms"
        )
        assert rms < 2 * NOISE_MM + slope * delta_s, (j, rms, delta_s)
        assert worst < 6 * NOISE_MM + STEP_MM + slope * delta_s, (j, worst, delta_s)
    end = _event(journal, "probe_end")["detail"]
    assert end["source"] == "board" and end["kept"] == len(t) and end["lost"] == 0, end


def test_an_estop_keeps_the_probe_samples_so_far_and_ends_the_stream(station) -> None:  # type: ignore[no-untyped-def]
    c, _plan, data = station
    calibrate_sim_probes(data)
    run_id, run_dir = _record(c, data, duration_s=10.0)
    wait_until(lambda: any(e.get("name") == "motor_start" for e in journal_of(run_dir)), 60, "motor start")
    wait_until(lambda: len(_samples(journal_of(run_dir), "probe")[0]) >= 100, 30, "a second of probe samples")
    assert c.post("/api/estop").status_code == 200
    wait_until(lambda: not c.get("/api/record").json()["running"], 120, "run end")
    run = c.get(f"/api/runs/{run_id}").json()
    assert run["state"] == "aborted" and "emergency stop" in run["reason"], run["reason"]
    journal = journal_of(run_dir)
    t, _mm, us = _samples(journal, "probe")
    frames = [r["t"] for r in journal if r.get("k") == "frame"]
    assert len(t) >= 100 and np.all(np.diff(us) == 10_000)
    assert t[-1] > max(frames) - 0.5, (t[-1], max(frames))  # kept up to the stop, not cut at an earlier batch
    assert t[-1] < 10.0 - 1.0  # the stream ended with the run, long before its planned end
    end = _event(journal, "probe_end")["detail"]
    assert end["source"] == "board" and end["kept"] == len(t), end
    link = c.app.state.board.link  # type: ignore[attr-defined]
    assert not link._routes and not link._hb_users, "the stream's event route or heartbeats outlived the run"
    frames_after = link.route({p.Evt.PROBE_SAMPLES})
    try:
        time.sleep(0.5)  # a stream still on would send a frame every 160 ms (16 sets at 100 Hz)
        assert frames_after.empty(), "the board still streams after the run"
    finally:
        link.unroute(frames_after)
