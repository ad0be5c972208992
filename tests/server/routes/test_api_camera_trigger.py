"""Station: the Setup preview paced by the rig controller's trigger on the station's one board link."""

from __future__ import annotations

import json
import time
from collections.abc import Callable

import pytest
from fastapi.testclient import TestClient
from tankside.drivers.cameras.trigger import BoardTrigger


@pytest.fixture()
def board_client(client: TestClient, simulator: None) -> TestClient:
    from tankside.drivers.sim_board import SimOptions

    client.app.state.board_sim = SimOptions(speed=1.0)
    return client


def frames(client: TestClient, name: str, n: int, source: str) -> list[dict]:
    """The next ``n`` preview frames taken with trigger ``source`` (the newest frame from before the switch may
    still be the first one sent)."""
    out = []
    with client.websocket_connect(f"/api/cameras/{name}/live") as ws:
        for _ in range(n + 3):
            meta = json.loads(ws.receive_text())
            ws.receive_bytes()
            if meta["settings"]["trigger_source"] == source:
                out.append(meta)
            if len(out) == n:
                break
    assert len(out) == n, out
    return out


def test_preview_follows_the_board_trigger(board_client: TestClient, as_role: Callable[[str], TestClient]) -> None:
    tech, sup = as_role("technician"), as_role("supervisor")
    assert sup.post("/api/cameras/trigger", json={"source": "board"}).status_code == 403
    tech.post("/api/control/take", json={})
    bad = tech.post("/api/cameras/trigger", json={"source": "board", "fps_hz": 500})
    assert bad.status_code == 400 and "exceeds the maximum 125 Hz" in bad.json()["detail"]
    assert getattr(board_client.app.state, "board", None) is None or board_client.app.state.board.link is None
    r = tech.post("/api/cameras/trigger", json={"source": "board", "fps_hz": 10})
    assert r.status_code == 200, r.text
    assert r.json()["trigger"]["source"] == "board" and r.json()["trigger"]["rate_hz"] == pytest.approx(10)
    assert all(s["trigger_source"] == "Line0" and s["trigger_mode"] == "on" for s in r.json()["settings"].values())
    board = board_client.app.state.board
    live = board_client.app.state.station._live_cameras
    assert isinstance(live.trigger, BoardTrigger) and live.trigger.link is board.link  # one link, no second port
    metas = frames(tech, "cam0", 4, "Line0")
    counts = [m["trigger_count"] for m in metas]
    assert counts == sorted(counts) and len(set(counts)) == 4
    assert board.link.status().trigger_pulses >= counts[-1]  # frames are the board's pulses
    state = tech.get("/api/cameras").json()["trigger"]
    assert state["source"] == "board" and state["polling"] and state["link_errors"] == 0
    polling = live.trigger
    back = tech.post("/api/cameras/trigger", json={"source": "software", "fps_hz": 20})
    assert back.status_code == 200, back.text
    assert all(s["trigger_source"] == "Software" for s in back.json()["settings"].values())
    time.sleep(0.2)
    n = board.link.status().trigger_pulses
    time.sleep(0.3)
    assert board.link.status().trigger_pulses == n  # the board's train was stopped
    assert not polling.running  # its poll thread ended with it
    frames(tech, "cam1", 2, "Software")
