"""Session camera presets from the Setup page: save the read-back settings, apply them back, refusals."""

from __future__ import annotations

from collections.abc import Callable

from fastapi.testclient import TestClient
from tankside.sessions.archive.index import Archive
from tankside.sessions.archive.presets import save_camera_presets


def test_save_and_apply_preset(client: TestClient, as_role: Callable[[str], TestClient]) -> None:
    tech, sup = as_role("technician"), as_role("supervisor")
    assert tech.post("/api/sessions", json={"name": "S1"}).status_code == 201
    assert tech.post("/api/cameras/presets/save", json={"session": "S1"}).status_code == 409  # no lease yet
    tech.post("/api/control/take", json={})
    assert sup.post("/api/cameras/presets/save", json={"session": "S1"}).status_code == 403
    fresh = tech.post("/api/cameras/presets/save", json={"session": "new-on-setup"})  # a session made here
    assert fresh.status_code == 200 and fresh.json()["session"] == "new-on-setup", fresh.text
    assert "new-on-setup" in {x["name"] for x in tech.get("/api/sessions").json()["sessions"]}
    assert tech.post("/api/cameras/presets/save", json={"session": "a/b"}).status_code == 422
    r = tech.post(
        "/api/cameras/cam0/settings",
        json={"exposure_us": 2500, "gain_db": 7.5, "pixel_format": "Mono12", "focus_mm": 2600},
    )
    assert r.status_code == 200, r.text
    tech.post("/api/cameras/cam1/settings", json={"exposure_us": 3500, "frame_rate_hz": 30})
    cams = {c["name"]: c["settings"] for c in tech.get("/api/cameras").json()["cameras"]}
    saved = tech.post("/api/cameras/presets/save", json={"session": "S1"})
    assert saved.status_code == 200, saved.text
    keys = ("exposure_us", "gain_db", "frame_rate_hz", "pixel_format", "focus_mm")
    for n in ("cam0", "cam1"):  # what the cameras report, not what was asked
        assert saved.json()["presets"]["cameras"][n] == {k: cams[n][k] for k in keys}
    assert saved.json()["presets"]["saved_by"] == "technician"
    a: Archive = client.app.state.archive
    assert a.find_session("S1").camera_presets["cameras"]["cam0"]["pixel_format"] == "Mono12"
    assert sup.get("/api/cameras/presets", params={"session": "S1"}).json()["presets"] == saved.json()["presets"]
    # the cameras drift, then the preset brings them back
    tech.post("/api/cameras/cam0/settings", json={"exposure_us": 9000, "gain_db": 3, "pixel_format": "Mono8"})
    tech.post("/api/cameras/cam1/settings", json={"exposure_us": 1000})
    back = tech.post("/api/cameras/presets/apply", json={"session": "S1"})
    assert back.status_code == 200, back.text
    live = client.app.state.station._live_cameras
    for n in ("cam0", "cam1"):
        now = live.cameras[n].settings().as_dict()
        assert {k: now[k] for k in keys} == saved.json()["presets"]["cameras"][n]
        assert back.json()["settings"][n] == now  # the answer is what the camera accepted


def test_a_refused_preset_changes_no_camera(client: TestClient, as_role: Callable[[str], TestClient]) -> None:
    tech = as_role("technician")
    tech.post("/api/sessions", json={"name": "S2"})
    tech.post("/api/control/take", json={})
    a: Archive = client.app.state.archive
    save_camera_presets(
        a,
        "S2",
        {"cameras": {"cam0": {"exposure_us": 3000, "gain_db": 5}, "cam1": {"exposure_us": 4000, "gain_db": 30}}},
    )
    before = {c["name"]: c["settings"] for c in tech.get("/api/cameras").json()["cameras"]}
    r = tech.post("/api/cameras/presets/apply", json={"session": "S2"})
    assert r.status_code == 400 and "cam1: gain_db 30 dB exceeds the maximum 24 dB" in r.json()["detail"]
    after = {c["name"]: c["settings"] for c in tech.get("/api/cameras").json()["cameras"]}
    assert after == before  # cam0 was not touched either
    tech.post("/api/sessions", json={"name": "S3"})
    empty = tech.post("/api/cameras/presets/apply", json={"session": "S3"})
    assert empty.status_code == 409 and "has no camera preset" in empty.json()["detail"]
