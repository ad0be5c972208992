"""Probes page API, per board input: the routine calibrates a chosen channel of the board, checked against the inputs
the board has, and stores it as ``probe{c}``, the calibration a recording converts channel c with.

On the firmware simulator with three probe inputs of different gains (``rig_sim --probe-channel-gains``: a real
rig's probes differ), so the fit shows which input the board sampled.
"""

from __future__ import annotations

from collections.abc import Callable

import pytest
from fastapi.testclient import TestClient
from tankside.drivers.sim_board import SimOptions
from tankside.pipeline.probes import calibration as pc
from tankside.sessions.recording.board_probes import channel_calibrations

GAINS = (200.0, 150.0, 250.0)  # ADC counts per mm of inputs 0, 1, 2
QUICK = {"n_up": 3, "n_down": 6, "n_up2": 3, "move_s": 0.5, "dwell_s": 1.0}  # 13 points


@pytest.fixture
def tech(client: TestClient, as_role: Callable[[str], TestClient], simulator: None) -> TestClient:
    client.app.state.board_sim = SimOptions(speed=100.0, probe_channel_gains=GAINS)  # type: ignore[attr-defined]
    t = as_role("technician")
    assert t.post("/api/control/take", json={}).status_code == 200
    return t


def test_a_chosen_channel_is_calibrated_and_stored_as_its_probe(
    tech: TestClient, as_role: Callable[[str], TestClient]
) -> None:
    data = tech.app.state.station.data_dir  # type: ignore[attr-defined]
    sup = as_role("supervisor")
    before = sup.get("/api/probes/channels").json()
    assert before["channels"] is None and "connected" in before["why"]  # not counted before the board is open
    assert [r["channel"] for r in before["inputs"]] == [0, 1, 2, 3] and not any(
        r["calibrated"] for r in before["inputs"]
    )

    r = tech.post("/api/probes/calibrate", json={"channel": 3, **QUICK})  # the simulator has inputs 0..2
    assert r.status_code == 422, r.text
    assert r.json()["detail"] == "probe channel 3 is not on this board: it has 3 probe inputs (channels 0..2)"
    r = tech.post("/api/probes/calibrate", json={"channel": 1, "probe": "P1", **QUICK})
    assert r.status_code == 422 and "'probe1'" in r.json()["detail"], r.text
    assert tech.get("/api/probes/calibration").json()["state"] == "idle"  # refused: nothing started
    assert tech.app.state.board.link.status().position_steps == 0  # type: ignore[attr-defined]  # nothing moved

    r = tech.post("/api/probes/calibrate", json={"channel": 1, **QUICK})
    assert r.status_code == 200, r.text
    assert r.json()["probe"] == "probe1" and r.json()["channel"] == 1
    assert tech.app.state.board.wait(60.0)  # type: ignore[attr-defined]
    s = tech.get("/api/probes/calibration").json()
    assert s["state"] == "fitted", s["message"]
    assert s["fit"]["gain"] == pytest.approx(GAINS[1], rel=2e-3)  # input 1's gain: the board sampled input 1
    assert tech.post("/api/probes/calibration/accept").status_code == 200
    current, _ = pc.load(data, "probe1")
    assert current.meta["channel"] == 1 and current.gain == pytest.approx(GAINS[1], rel=2e-3)
    assert channel_calibrations(data, 3)[1][0].probe == "probe1"  # what a recording converts channel 1 with

    after = sup.get("/api/probes/channels").json()
    assert after["channels"] == 3 and after["why"] == ""
    rows = {r["channel"]: r for r in after["inputs"]}
    assert sorted(rows) == [0, 1, 2]
    assert rows[1]["calibrated"] and rows[1]["calibration"]["file"] == "probe1.json"
    assert rows[1]["calibration"]["gain"] == pytest.approx(GAINS[1], rel=2e-3)
    assert not rows[0]["calibrated"] and not rows[2]["calibrated"]  # their counts stay counts in a recording

    r = tech.post("/api/probes/calibration/redo")  # nothing to redo once accepted; a new run of channel 2:
    assert r.status_code == 409
    r = tech.post("/api/probes/calibrate", json={"channel": 2, **QUICK})
    assert r.status_code == 200 and tech.app.state.board.wait(60.0)  # type: ignore[attr-defined]
    s = tech.get("/api/probes/calibration").json()
    assert s["state"] == "fitted" and s["fit"]["gain"] == pytest.approx(GAINS[2], rel=2e-3), s
