"""After a board fault ends a station recording, the technician's recovery (re-arm, then Home on the Wavemaker
page) brings the rig back without a restart: the page reports the homing's end (never stuck at "homing"), the
wavemaker is no longer stopped, and the next recording plays its whole plan.  Home is accepted as soon as the run
has ended, while it still makes its products (the board is free once the motion and the trigger are over).

Through the real station app, its link process and the firmware simulator (the soak's ``_recover`` path)."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from station_helpers import journal_of, plan_station, wait_until
from tankside.drivers import protocol as p
from tankside.drivers.base import DeviceState
from tankside.drivers.sim_board import SimOptions
from tankside.pipeline.wavemaker import step_schedule as ss
from tankside.pipeline.wavemaker import waveforms as wf
from tankside.pipeline.wavemaker.rig import WavemakerRig

pytestmark = pytest.mark.usefixtures("simulator")


@pytest.fixture
def station(tmp_path: Path) -> Iterator[tuple[TestClient, ss.StepPlan, Path]]:
    plan = ss.plan(wf.regular(2.0, 3.0, 6, ramp_cycles=1), WavemakerRig.from_toml(None))
    for c in plan_station(tmp_path / "data", plan):
        yield c, plan, tmp_path / "data"


BODY = {"session": "R", "plan_path": "plans/PLAN.csv", "duration_s": 4.5, "fps": 25.0, "preroll_s": 0.3}


def _record(c: TestClient, data: Path) -> tuple[int, Path]:
    r = c.post("/api/record", json=BODY)
    assert r.status_code == 202, r.text
    run_id = r.json()["run_id"]
    return run_id, data / c.get(f"/api/runs/{run_id}").json()["directory"]


def _ended(c: TestClient, run_id: int) -> dict:
    wait_until(lambda: c.get(f"/api/runs/{run_id}").json()["state"] not in ("planned", "recording"), 120, "run end")
    return c.get(f"/api/runs/{run_id}").json()


def test_rearm_and_home_after_a_board_fault_let_the_next_recording_play(station) -> None:
    c, plan, data = station
    run_id, run_dir = _record(c, data)
    wait_until(lambda: any(e.get("name") == "motor_start" for e in journal_of(run_dir)), 60, "motor start")
    time.sleep(0.5)
    board = c.app.state.board
    assert board.link.request(p.Cmd.ESTOP) == b""  # a fault on the board itself, not the station's e-stop
    run = _ended(c, run_id)
    assert run["state"] == "aborted" and "ESTOP" in run["reason"], run
    wm = c.app.state.station.registry.get("wavemaker")
    assert wm.state == DeviceState.STOPPED
    assert board.link.status().position_steps != 0  # left off home by the fault
    assert c.post("/api/record", json=BODY).status_code == 409  # nothing moves before the recovery

    assert c.post("/api/devices/rearm").status_code == 200
    r = c.post("/api/wavemaker/home")  # at once: the aborted run may still be making its products
    assert r.status_code == 200, r.text
    assert r.json()["state"] in ("homing", "idle"), r.json()
    wait_until(lambda: c.get("/api/wavemaker/state").json()["state"] != "homing", 60, "the page to leave 'homing'")
    s = c.get("/api/wavemaker/state").json()
    assert s["state"] == "idle" and "homed" in s["message"], s
    assert board.link.status().position_steps == 0 and wm.state == DeviceState.OK

    wait_until(lambda: not c.get("/api/record").json()["running"], 120, "the aborted run's products")
    run_id, run_dir = _record(c, data)
    run = _ended(c, run_id)
    assert run["state"] == "complete", run
    done = [e for e in journal_of(run_dir) if e.get("name") == "motor_done"]
    assert done and done[0]["detail"]["executed_steps"] == done[0]["detail"]["planned"] == plan.total_steps


def test_the_homing_page_state_never_follows_its_end(station) -> None:
    """A homing that ends at once (already home, fast simulator) still leaves the page at its end state: the
    "homing" state is published before the job can finish."""
    c, _plan, _data = station
    c.app.state.board_sim = SimOptions(speed=500.0)
    for _ in range(5):
        assert c.post("/api/wavemaker/home").status_code == 200
        board = c.app.state.board
        assert board.wait(30.0)
        s = c.get("/api/wavemaker/state").json()
        assert s["state"] == "idle" and "homed" in s["message"], s
        assert c.post("/api/probes/home").status_code == 200
        assert board.wait(30.0)
        s = c.get("/api/probes/calibration").json()
        assert s["state"] == "idle" and "homed" in s["message"], s


def test_the_setup_previews_pause_while_the_simulated_rig_records(station) -> None:
    """One rig: the simulated cameras that record the run are the ones the Setup page previews, so the previews
    pause for the run (as GenICam cameras' do) instead of rendering and analysing the flume beside it, and come
    back once the acquisition is over."""
    c, _plan, data = station
    with c.websocket_connect("/api/cameras/cam0/live?peaking=1") as ws:
        for _ in range(2):
            ws.receive_text()
            ws.receive_bytes()
    live = c.app.state.station._live_cameras
    preview = live.previews["cam0"]
    run_id, run_dir = _record(c, data)
    wait_until(lambda: any(e.get("name") == "motor_start" for e in journal_of(run_dir)), 60, "motor start")
    seq, _jpeg, _meta = preview.wait_newer(preview.latest()[0], timeout_s=1.0)  # a worker mid-grab finishes
    assert preview.wait_newer(seq, timeout_s=1.5)[0] == seq  # then nothing new while the run records
    run = _ended(c, run_id)
    assert run["state"] == "complete", run
    wait_until(lambda: preview.wait_newer(seq, timeout_s=0.5)[0] > seq, 30, "a preview frame after the run")
