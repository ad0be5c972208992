"""Camera API: viewing needs a user, settings need the control lease, bounds refused, read-back, live WS, sync."""

from __future__ import annotations

import json
import time
from collections.abc import Callable

import pytest
from fastapi.testclient import TestClient


def wait_frames(client: TestClient, name: str, n: int = 2) -> list[dict]:
    metas = []
    with client.websocket_connect(f"/api/cameras/{name}/live") as ws:
        while len(metas) < n:
            meta = json.loads(ws.receive_text())
            jpeg = ws.receive_bytes()
            assert jpeg[:2] == b"\xff\xd8"
            metas.append(meta)
    return metas


def first_frame_where(client: TestClient, name: str, pred: Callable[[dict], bool], limit: int = 60) -> dict:
    """The first live frame whose metadata satisfies ``pred`` among the next ``limit`` frames (frames captured
    before a settings change can still be in flight, so a fixed count of frames is not enough)."""
    with client.websocket_connect(f"/api/cameras/{name}/live") as ws:
        for _ in range(limit):
            meta = json.loads(ws.receive_text())
            assert ws.receive_bytes()[:2] == b"\xff\xd8"
            if pred(meta):
                return meta
    raise AssertionError(f"no {name} frame matched within {limit} frames")


def test_cameras_need_a_user(client: TestClient) -> None:
    assert client.get("/api/cameras").status_code == 401


def test_settings_need_control_and_are_read_back(as_role: Callable[[str], TestClient]) -> None:
    tech, sup = as_role("technician"), as_role("supervisor")
    cams = sup.get("/api/cameras").json()["cameras"]
    assert [c["name"] for c in cams] == ["cam0", "cam1"]
    assert cams[0]["info"]["bounds"]["exposure_us"]["maximum"] == 1e6
    assert sup.post("/api/cameras/cam0/settings", json={"exposure_us": 3000}).status_code == 403
    assert tech.post("/api/cameras/cam0/settings", json={"exposure_us": 3000}).status_code == 409
    assert tech.post("/api/control/take", json={}).status_code == 200
    r = tech.post("/api/cameras/cam0/settings", json={"exposure_us": 3000, "gain_db": 12})
    assert r.status_code == 200, r.text
    assert r.json()["settings"]["exposure_us"] == 3000 and r.json()["settings"]["gain_db"] == 12
    bad = tech.post("/api/cameras/cam0/settings", json={"exposure_us": 5000, "gain_db": 50})
    assert bad.status_code == 400 and "exceeds the maximum 24 dB" in bad.json()["detail"]
    now = tech.get("/api/cameras").json()["cameras"][0]["settings"]
    assert now["exposure_us"] == 3000 and now["gain_db"] == 12  # the camera kept its values


def test_live_preview_follows_exposure_and_sync_check(as_role: Callable[[str], TestClient]) -> None:
    tech = as_role("technician")
    tech.post("/api/control/take", json={})
    first = wait_frames(tech, "cam1", 2)[-1]
    assert first["camera"] == "cam1" and first["width"] == 1024 and len(first["histogram"]) == 64
    assert first["focus"] > 0 and first["settings"]["exposure_us"] == 6000
    tech.post("/api/cameras/cam1/settings", json={"exposure_us": 2000})
    later = first_frame_where(tech, "cam1", lambda m: m["settings"]["exposure_us"] == 2000)
    assert later["mean_dn"] < 0.6 * first["mean_dn"]
    for cam in ("cam0", "cam1"):  # the LED clock reads to the millisecond only with short exposures
        assert tech.post(f"/api/cameras/{cam}/settings", json={"exposure_us": 300}).status_code == 200
    end = time.monotonic() + 10
    while True:
        r = tech.get("/api/cameras/sync")
        if r.status_code == 200 and r.json()["same_trigger"] and r.json()["exposures_us"] == [300, 300]:
            break
        assert time.monotonic() < end, r.text
        time.sleep(0.1)
    assert abs(r.json()["offset_ms"]) <= 1.0
    assert r.json()["passed"] is True and r.json()["tolerance_ms"] == 1.0  # the page's PASS


def test_live_socket_refuses_anonymous(client: TestClient) -> None:
    from starlette.websockets import WebSocketDisconnect

    with pytest.raises(WebSocketDisconnect), client.websocket_connect("/api/cameras/cam0/live") as ws:
        ws.receive_text()
