"""Focus ROI and peaking threshold: bounded, refusals name value and limit and change nothing; ROI takes effect."""

from __future__ import annotations

import json
from collections.abc import Callable

from fastapi.testclient import TestClient


def metas(client: TestClient, name: str, n: int) -> list[dict]:
    out = []
    with client.websocket_connect(f"/api/cameras/{name}/live") as ws:
        while len(out) < n:
            out.append(json.loads(ws.receive_text()))
            ws.receive_bytes()
    return out


def test_threshold_bounds(as_role: Callable[[str], TestClient]) -> None:
    sup = as_role("supervisor")  # peaking and focus ROI change no hardware: any signed-in user
    cam = sup.get("/api/cameras").json()["cameras"][0]
    assert cam["peaking_threshold_max"] == 1442  # 4·√2·255, Mono8
    for bad, text in (
        (0, "must be above 0 DN/px"),
        (-5, "must be above 0 DN/px"),
        (2000, "exceeds the maximum 1442 DN/px (the largest Sobel magnitude of Mono8)"),
    ):
        r = sup.post("/api/cameras/cam0/peaking", json={"on": False, "threshold": bad})
        assert r.status_code == 400 and f"cam0: peaking threshold {bad:g} DN/px" in r.json()["detail"], r.text
        assert text in r.json()["detail"]
    now = sup.get("/api/cameras").json()["cameras"][0]
    assert now["peaking"] is True and now["peaking_threshold"] == 120  # nothing changed
    ok = sup.post("/api/cameras/cam0/peaking", json={"on": True, "threshold": 300})
    assert ok.status_code == 200 and ok.json()["threshold"] == 300
    assert metas(sup, "cam0", 2)[-1]["peaking_threshold"] == 300


def test_focus_roi_bounds_and_effect(as_role: Callable[[str], TestClient]) -> None:
    sup = as_role("supervisor")
    cam = sup.get("/api/cameras").json()["cameras"][1]
    w, h = cam["settings"]["roi"][2:]
    assert (w, h) == (1024, 768) and cam["focus_roi"] is None
    cases = [
        ([0, 0, 10, 50], "focus ROI 10x50 px is below the minimum 16x16 px"),
        ([-1, 0, 100, 100], "origin x=-1 y=0 px is below the minimum 0 px"),
        ([1000, 700, 100, 100], "exceeds the image 1024x768 px (right edge 1100 px, bottom 800 px)"),
        ([0, 0, 100], "needs 4 numbers [x, y, width, height] px, got 3"),
    ]
    for roi, text in cases:
        r = sup.post("/api/cameras/cam1/focus", json={"roi": roi})
        assert r.status_code == 400 and text in r.json()["detail"] and r.json()["detail"].startswith("cam1: "), r.text
    assert sup.get("/api/cameras").json()["cameras"][1]["focus_roi"] is None
    whole = metas(sup, "cam1", 3)[-1]["focus"]
    sky = [0, 0, 64, 64]  # a corner with no dots: far less Laplacian variance than the whole frame
    r = sup.post("/api/cameras/cam1/focus", json={"roi": sky})
    assert r.status_code == 200 and r.json()["focus_roi"] == sky
    got = [m for m in metas(sup, "cam1", 4) if m["focus_roi"] == sky]
    assert got and got[-1]["focus"] < 0.5 * whole and got[-1]["focus_roi_error"] == ""
    assert sup.post("/api/cameras/cam1/focus", json={"roi": None}).json()["focus_roi"] is None
