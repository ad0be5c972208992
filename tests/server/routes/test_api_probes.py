"""Probes page API: the calibration wizard on the firmware simulator (fast-forwarded), accept/redo, history."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pytest
from fastapi.testclient import TestClient
from tankside.drivers.sim_board import SimOptions
from tankside.pipeline.probes import calibration as pc

GAIN = 187.5  # ADC counts per mm of the simulated probe


@pytest.fixture
def tech(client: TestClient, as_role: Callable[[str], TestClient], simulator: None) -> TestClient:
    # 316 s of routine in simulated time, about 0.6 s of wall time
    client.app.state.board_sim = SimOptions(speed=500.0, probe_gain=GAIN, probe_offset=30000.0)
    t = as_role("technician")
    assert t.post("/api/control/take", json={}).status_code == 200
    return t


def _run(tech: TestClient, probe: str) -> dict:
    r = tech.post("/api/probes/calibrate", json={"probe": probe})
    assert r.status_code == 200, r.text
    assert tech.app.state.board.wait(30.0)  # type: ignore[attr-defined]
    return tech.get("/api/probes/calibration").json()


def test_calibration_streams_points_and_fits_the_known_gain(tech: TestClient) -> None:
    with tech.websocket_connect("/api/events") as ws:
        assert ws.receive_json()["type"] == "hello"
        assert tech.post("/api/probes/calibrate", json={"probe": "P1"}).status_code == 200
        counts = []
        while True:
            ev = ws.receive_json()
            if ev["type"] != "probe_cal":
                continue
            counts.append(len(ev["points"]))
            if ev["state"] != "running":
                break
    assert ev["state"] == "fitted", ev["message"]
    assert counts[-1] == 53 and len(set(counts)) > 40  # points arrived one by one, not all at the end
    pos = np.array([p["position_mm"] for p in ev["points"]])
    assert pos.max() == pytest.approx(52.0) and pos.min() == pytest.approx(-52.0)  # 13 up, 26 down, 13 up x 4 mm
    assert [p["pass"] for p in ev["points"]].count("down") == 26
    fit = ev["fit"]
    assert fit["gain"] == pytest.approx(GAIN, rel=1e-3) and fit["r2"] > 0.9999
    assert len(fit["residual_mm"]) == 53 and fit["hysteresis_mm"] < 0.05
    assert not (tech.app.state.station.data_dir / "probes" / "P1.json").exists()  # type: ignore[attr-defined]


def test_accept_redo_and_history(tech: TestClient, as_role: Callable[[str], TestClient]) -> None:
    data = tech.app.state.station.data_dir  # type: ignore[attr-defined]
    assert tech.post("/api/probes/calibration/accept").status_code == 409  # nothing to accept yet
    s = _run(tech, "P2")
    assert s["state"] == "fitted"
    r = tech.post("/api/probes/calibration/accept")
    assert r.status_code == 200 and r.json()["state"] == "accepted"
    current, hist = pc.load(data, "P2")  # the CLI's storage
    assert len(hist) == 1 and current.gain == pytest.approx(s["fit"]["gain"]) and current.meta["accepted_by"]
    r = tech.post("/api/probes/calibration/redo")
    assert r.status_code == 409  # accepted: nothing to redo
    s = _run(tech, "P2")
    assert tech.post("/api/probes/calibration/redo").status_code == 200  # discards the fit, runs again
    assert tech.app.state.board.wait(30.0)  # type: ignore[attr-defined]
    s = tech.get("/api/probes/calibration").json()
    assert s["state"] == "fitted", s["message"]
    assert tech.post("/api/probes/calibration/accept").status_code == 200
    sup = as_role("supervisor")
    h = sup.get("/api/probes/P2/history").json()["history"]
    assert len(h) == 2 and h[0]["created_unix"] > h[1]["created_unix"]  # newest first
    assert [p["probe"] for p in sup.get("/api/probes").json()["probes"]] == ["P2"]
    assert sup.get("/api/probes/P9/history").status_code == 404


def test_refusals_change_nothing(tech: TestClient, as_role: Callable[[str], TestClient]) -> None:
    sup = as_role("supervisor")
    assert sup.post("/api/probes/calibrate", json={"probe": "P1"}).status_code == 403
    r = tech.post("/api/probes/calibrate", json={"probe": "../etc"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"][-1] == "probe"
    r = tech.post("/api/probes/calibrate", json={"probe": "P1", "step_mm": 50})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"][-1] == "step_mm"
    assert "20" in r.json()["detail"][0]["msg"]
    assert tech.get("/api/probes/calibration").json()["state"] == "idle"
    assert tech.app.state.board.link is None  # type: ignore[attr-defined]  # nothing was sent anywhere
    assert tech.post("/api/control/release").status_code == 200
    assert tech.post("/api/probes/calibrate", json={"probe": "P1"}).status_code == 409


def test_estop_stops_a_calibration(tech: TestClient) -> None:
    tech.app.state.board_sim = SimOptions(speed=20.0)  # type: ignore[attr-defined]  # slow enough to catch
    assert tech.post("/api/probes/calibrate", json={"probe": "P3"}).status_code == 200
    board = tech.app.state.board  # type: ignore[attr-defined]
    assert tech.post("/api/wavemaker/arm", json={"type": "regular", "freq_hz": 1, "amp_mm": 1}).status_code == 409
    assert tech.post("/api/estop").status_code == 200
    assert board.wait(5.0)
    s = tech.get("/api/probes/calibration").json()
    # stopped by the board's ESTOP fault, or before it started by the station's e-stop latch
    assert s["state"] == "stopped" and ("ESTOP" in s["message"] or "emergency stop" in s["message"])
    assert len(s["points"]) < 53
    assert tech.post("/api/probes/calibrate", json={"probe": "P3"}).status_code == 409  # re-arm first
    assert not (tech.app.state.station.data_dir / "probes" / "P3.json").exists()  # type: ignore[attr-defined]


def test_after_a_fault_home_lets_a_new_routine_start(tech: TestClient) -> None:
    """A routine stopped half-way leaves the rail off its start; after the fault, Home (not a restart) brings it
    back, and the next routine runs to its fit."""
    tech.app.state.board_sim = SimOptions(speed=20.0, probe_gain=GAIN, probe_offset=30000.0)  # type: ignore[attr-defined]
    assert tech.post("/api/probes/calibrate", json={"probe": "P4"}).status_code == 200
    board = tech.app.state.board  # type: ignore[attr-defined]
    deadline = time.monotonic() + 30
    while len(tech.get("/api/probes/calibration").json()["points"]) < 5 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert board.link.request(0x0C) == b""  # ESTOP straight to the board: a board fault, not the station's e-stop
    assert board.wait(5.0)
    assert tech.get("/api/probes/calibration").json()["state"] == "stopped"
    assert board.link.status().position_steps != 0
    r = tech.post("/api/probes/home")
    assert r.status_code == 200 and r.json()["state"] == "homing", r.text
    assert board.wait(30.0)
    s = tech.get("/api/probes/calibration").json()
    assert s["state"] == "idle" and "homed" in s["message"], s
    assert board.link.status().position_steps == 0
    tech.app.state.board.sim = SimOptions(speed=500.0, probe_gain=GAIN, probe_offset=30000.0)  # type: ignore[attr-defined]
    s = _run(tech, "P4")
    assert s["state"] == "fitted" and len(s["points"]) == 53, s["message"]
    assert tech.post("/api/estop").status_code == 200
    assert tech.post("/api/probes/home").status_code == 409  # nothing moves while e-stopped
