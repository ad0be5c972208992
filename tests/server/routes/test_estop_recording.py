"""The emergency stop reaches a station recording's wavemaker (one rig: the station's own board and link process).

Through the real station app and the firmware simulator: pressed 2 s into a wave recording, the board is
stopped when ``/api/estop`` answers, fewer steps run than planned, the run ends ``aborted`` naming the stop
and who pressed it, its frames are kept, and no new recording starts until the devices are re-armed."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from station_helpers import journal_of, plan_station, wait_until
from tankside.pipeline.wavemaker import step_schedule as ss
from tankside.pipeline.wavemaker import waveforms as wf
from tankside.pipeline.wavemaker.rig import WavemakerRig

pytestmark = pytest.mark.usefixtures("simulator")


@pytest.fixture
def station(tmp_path: Path) -> Iterator[tuple[TestClient, object, Path]]:
    plan = ss.plan(wf.regular(2.0, 3.0, 16, ramp_cycles=1), WavemakerRig.from_toml(None))
    for c in plan_station(tmp_path / "data", plan):
        yield c, plan, tmp_path / "data"


def test_estop_during_a_recording_stops_the_wavemaker_and_aborts_the_run(station) -> None:  # type: ignore[no-untyped-def]
    c, plan, data = station
    body = {
        "session": "E",
        "plan_path": "plans/PLAN.csv",
        "duration_s": 10.0,
        "fps": 50.0,
        "preroll_s": 0.5,
        "prerender": True,
    }
    r = c.post("/api/record", json=body)
    assert r.status_code == 202, r.text
    run_id = r.json()["run_id"]
    run_dir = data / c.get(f"/api/runs/{run_id}").json()["directory"]
    wait_until(lambda: any(e.get("name") == "motor_start" for e in journal_of(run_dir)), 30, "motor start")
    time.sleep(1.5)  # about 2 s into the recording
    board = c.app.state.board  # type: ignore[attr-defined]
    before = board.link.status().executed_steps
    t0 = time.perf_counter()
    r = c.post("/api/estop")
    answered_ms = (time.perf_counter() - t0) * 1000
    assert r.status_code == 200, r.text
    assert r.json()["stopped"]["wavemaker"] == "stopped"
    stop_ms = r.json()["stopped_after_ms"]["wavemaker"]  # the board acknowledged ESTOP (and had stopped) by then
    assert stop_ms < 250, f"the wavemaker took {stop_ms} ms to stop (the 50 ms target: bench soak)"
    at_answer = board.link.status()
    time.sleep(0.3)
    later = board.link.status()
    assert at_answer.mode == 0 and later.executed_steps == at_answer.executed_steps, "the plunger moved after the stop"
    assert before < at_answer.executed_steps < plan.total_steps
    print(
        f"e-stop answered in {answered_ms:.1f} ms, wavemaker stopped after {stop_ms} ms; board stopped at "
        f"{at_answer.executed_steps} of {plan.total_steps} steps"
    )
    wait_until(lambda: not c.get("/api/record").json()["running"], 60, "run end")
    run = c.get(f"/api/runs/{run_id}").json()
    assert run["state"] == "aborted" and "emergency stop by technician" in run["reason"], run["reason"]
    frames = [r for r in journal_of(run_dir) if r.get("k") == "frame"]
    assert 0 < run["frames_recorded"] == len(frames) < 500  # the frames before the stop are kept, no more
    assert not any(e.get("name") == "motor_done" for e in journal_of(run_dir))
    refused = c.post("/api/record", json=body)
    assert refused.status_code == 409 and "emergency stop by technician" in refused.json()["detail"]
    assert (
        c.post("/api/wavemaker/arm", json={"type": "regular", "freq_hz": 1.0, "amp_mm": 1.0, "cycles": 2}).status_code
        == 409
    )
    assert c.post("/api/devices/rearm").status_code == 200
    short = {**body, "duration_s": 1.0, "plan_path": None}
    r = c.post("/api/record", json=short)
    assert r.status_code == 202, r.text
    wait_until(lambda: not c.get("/api/record").json()["running"], 30, "short run end")
    assert c.get(f"/api/runs/{r.json()['run_id']}").json()["state"] == "complete"


def test_estop_before_the_board_is_connected_keeps_its_drivers_stopped(station) -> None:  # type: ignore[no-untyped-def]
    c, _plan, _data = station
    assert c.post("/api/estop").status_code == 200
    body = {"session": "F", "plan_path": "plans/PLAN.csv", "duration_s": 2.0}
    r = c.post("/api/record", json=body)
    assert r.status_code == 409 and "re-armed" in r.json()["detail"]
    board = c.app.state.board if hasattr(c.app.state, "board") else None  # type: ignore[attr-defined]
    assert board is None or board.link is None  # nothing was opened or sent
    assert c.post("/api/devices/rearm").status_code == 200
    r = c.post("/api/record", json={**body, "duration_s": 1.0})
    assert r.status_code == 202, r.text
    wait_until(lambda: not c.get("/api/record").json()["running"], 60, "run end")
    run = c.get(f"/api/runs/{r.json()['run_id']}").json()
    assert run["state"] == "complete", run["reason"]
