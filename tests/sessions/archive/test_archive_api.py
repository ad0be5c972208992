"""Record/Archive/Review routes in-process: roles and the control lease, a recording, filters, comments,
exports, comparison, campaigns, and the refusal of a recording the disk cannot hold."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from rec_helpers import calibrate_sim_probes, write_plan
from station_helpers import PASSWORD, ROLES, login, make_config
from tankside.pipeline.wavemaker.plunger_transfer import TransferTable
from tankside.server.app import create_app
from tankside.server.security.accounts import add_user


@pytest.fixture
def clients(tmp_path: Path) -> Iterator[Callable[..., dict[str, TestClient]]]:
    made: list[TestClient] = []

    def make(data: Path | None = None) -> dict[str, TestClient]:
        data = data or tmp_path / "data"
        (data / "plans").mkdir(parents=True, exist_ok=True)
        write_plan(data / "plans" / "PLAN.csv")
        calibrate_sim_probes(data)  # a plan's recording streams the simulated board's probes: stored in mm
        app = create_app(make_config(data))
        for role in ROLES:
            add_user(app.state.station.db, role, role, PASSWORD)
        out = {}
        for role in ("technician", "supervisor"):
            c = TestClient(app)
            if role == "technician":  # one client runs the app's lifespan; the other only sends requests
                c.__enter__()
                made.append(c)
            login(c, role)
            out[role] = c
        return out

    yield make
    for c in made:
        c.__exit__(None, None, None)


def _wait_done(c: TestClient, timeout_s: float = 240.0) -> dict:  # type: ignore[type-arg]
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        st = c.get("/api/record").json()
        if not st["running"] and st["run"] and st["run"]["state"] not in ("planned", "recording"):
            return st
        time.sleep(0.1)
    raise AssertionError("recording did not finish")


def test_record_review_flow(clients: Callable[..., dict[str, TestClient]], tmp_path: Path) -> None:
    cs = clients()
    tech, sup = cs["technician"], cs["supervisor"]
    # 12 cycles (6 s) of a 1 mm plunger motion at 2 Hz, 5 s recorded: the simulated water follows the plan, so
    # the wave arrives from the wavemaker after the pre-roll and is then steady at 1 mm × H/S
    write_plan(tmp_path / "data" / "plans" / "LONG.csv", cycles=12)
    steady_mm = 1.0 * TransferTable().ratio(2.0, 50.0)
    body = {"session": "A", "plan_path": "plans/LONG.csv", "duration_s": 5.0}
    assert sup.post("/api/record", json=body).status_code == 403
    r = tech.post("/api/record", json=body)
    assert r.status_code == 409 and "take control first" in r.json()["detail"]
    assert tech.post("/api/control/take", json={}).status_code == 200
    assert tech.post("/api/record", json={**body, "plan_path": "../etc/passwd"}).status_code == 422
    r = tech.post("/api/record", json=body)
    assert r.status_code == 202
    rid = r.json()["run_id"]
    st = _wait_done(tech)
    assert st["run"]["state"] == "complete" and st["run"]["frames_recorded"] == 500
    assert [x["id"] for x in sup.get("/api/runs", params={"session": "A", "state": "complete"}).json()["runs"]] == [rid]
    assert sup.get("/api/runs", params={"state": "aborted"}).json()["runs"] == []
    assert sup.get("/api/runs", params={"waveform": "regular"}).json()["runs"][0]["id"] == rid
    run = sup.get(f"/api/runs/{rid}").json()
    assert "surface.nc" in run["files"] and run["camera_settings"]["cam0"]["trigger"] == "hardware"
    series = sup.get(f"/api/runs/{rid}/series").json()
    assert len(series["t"]) == 500 and set(series["probes"]) == {"probe0", "probe1", "probe2"}
    maps = sup.get(f"/api/runs/{rid}/maps").json()
    assert maps["freq_hz"] == 2.0 and len(maps["amplitude_mm"]) == 9 and len(maps["amplitude_mm"][0]) == 14
    amps = [v for row in maps["amplitude_mm"] for v in row if v is not None]
    median = sorted(amps)[len(amps) // 2]
    assert len(amps) > 100 and 0.6 * steady_mm < median < 1.2 * steady_mm  # the steady wave fills most of it
    assert maps["rao"] is None  # not a campaign run: no reference
    premade = {p.name.split("-")[0]: p for p in (tmp_path / "data" / run["directory"] / "maps").glob("*.png")}
    assert sorted(premade) == ["amplitude", "phase", "xtz"]  # drawn with the products, before any view
    for kind in ("amplitude", "phase", "xtz"):  # matplotlib figures of the same products
        png = sup.get(f"/api/runs/{rid}/maps/{kind}.png")
        assert png.status_code == 200 and png.headers["content-type"] == "image/png", (kind, png.text[:200])
        assert png.content[:8] == b"\x89PNG\r\n\x1a\n" and len(png.content) > 5000
        assert png.content == premade[kind].read_bytes()  # served from the cache: the Review page's first view
    no_rao = sup.get(f"/api/runs/{rid}/maps/rao.png")
    assert no_rao.status_code == 404 and "no reference run" in no_rao.json()["detail"]
    for bad in ("..%2F..%2Fetc%2Fpasswd", "surface", "amplitude.nc"):
        assert sup.get(f"/api/runs/{rid}/maps/{bad}.png").status_code == 404
    assert sup.get("/api/runs/..%2F1/maps/amplitude.png").status_code in (404, 422)
    assert TestClient(sup.app).get(f"/api/runs/{rid}/maps/amplitude.png").status_code == 401
    assert sup.post(f"/api/runs/{rid}/view", params={"frame": 150}).json()["frame"] == 150
    assert sup.post(f"/api/runs/{rid}/view", params={"frame": 500}).status_code == 422
    assert sup.post(f"/api/runs/{rid}/comments", json={"text": "clean run"}).status_code == 201
    assert [c["text"] for c in tech.get(f"/api/runs/{rid}/comments").json()["comments"]] == ["clean run"]
    csv = sup.get(f"/api/runs/{rid}/export/csv")
    assert csv.status_code == 200 and "eta_centre_mm" in csv.text
    assert sup.get(f"/api/runs/{rid}/export/mat").status_code == 404
    cmp = sup.get("/api/compare", params={"a": rid, "b": rid}).json()
    assert cmp["amplitude_ratio"] == pytest.approx(1.0)
    assert sup.post("/api/record/stop").status_code == 403
    assert tech.post("/api/record/stop").status_code == 409  # nothing recording


def test_campaign_routes(clients: Callable[..., dict[str, TestClient]]) -> None:
    cs = clients()
    tech, sup = cs["technician"], cs["supervisor"]
    matrix = {"wave": {"frequency_hz": [1, 2]}, "structure": {"shape": ["cyl", "box"]}, "repeats": 1}
    assert sup.post("/api/campaigns", json={"session": "C", "name": "m", "matrix": matrix}).status_code == 403
    r = tech.post("/api/campaigns", json={"session": "C", "name": "m", "matrix": matrix})
    assert r.status_code == 201 and r.json()["total"] == 6
    cid = r.json()["id"]
    got = sup.get(f"/api/campaigns/{cid}").json()
    assert got["next"]["role"] == "reference" and got["by_state"] == {"planned": 6}
    bad = tech.post("/api/campaigns", json={"session": "C", "name": "m", "matrix": {"wave": {}}})
    assert bad.status_code == 422 and "at least one wave factor" in bad.json()["detail"]


def test_campaign_walkthrough_gives_an_rao(clients: Callable[..., dict[str, TestClient]]) -> None:
    tech = clients()["technician"]
    tech.post("/api/control/take", json={})
    matrix = {"wave": {"frequency_hz": [2.0]}, "structure": {"shape": ["cyl"]}}
    camp = tech.post("/api/campaigns", json={"session": "W", "name": "one", "matrix": matrix}).json()
    for _ in range(2):  # the reference first, then the structure run
        nxt = tech.get(f"/api/campaigns/{camp['id']}").json()["next"]
        r = tech.post(
            "/api/record",
            json={"session": "ignored", "plan_path": "plans/PLAN.csv", "duration_s": 2.0, "run_id": nxt["run_id"]},
        )
        assert r.status_code == 202 and r.json()["run_id"] == nxt["run_id"]
        assert _wait_done(tech)["run"]["state"] == "complete"
        again = tech.post("/api/record", json={"session": "W", "duration_s": 1.0, "run_id": nxt["run_id"]})
        assert again.status_code == 409 and "not planned" in again.json()["detail"]
    done = tech.get(f"/api/campaigns/{camp['id']}").json()
    assert done["done"] == 2 and done["next"] is None
    structure = next(it for it in done["items"] if it["role"] == "structure")
    rao = tech.get(f"/api/runs/{structure['run_id']}/maps").json()["rao"]
    vals = sorted(v for row in rao for v in row if v is not None)
    assert len(vals) > 100 and 0.7 < vals[len(vals) // 2] < 1.3  # same simulated wave: RAO ≈ 1
    png = tech.get(f"/api/runs/{structure['run_id']}/maps/rao.png")
    assert png.status_code == 200 and png.content[:8] == b"\x89PNG\r\n\x1a\n"


def test_refuses_a_recording_the_disk_cannot_hold(
    clients: Callable[..., dict[str, TestClient]], mount_fs: Callable[[int], Path]
) -> None:
    cs = clients(mount_fs(16))
    tech = cs["technician"]
    tech.post("/api/control/take", json={})
    r = tech.post("/api/record", json={"session": "D", "duration_s": 120.0})
    assert r.status_code == 422 and "MB is free" in r.json()["detail"]
    assert tech.get("/api/runs").json()["runs"] == []  # nothing was created


def test_record_until_the_reflection_from_the_page_fields(clients: Callable[..., dict[str, TestClient]]) -> None:
    """stop = reflection: the duration comes from the session's flume (fields sent with the request are stored)."""
    import json as _json

    from tankside.sessions.recording.reflection_stop import reflection_stop

    cs = clients()
    tech = cs["technician"]
    assert tech.post("/api/control/take", json={}).status_code == 200
    base = {"session": "R", "plan_path": "plans/PLAN.csv", "stop": "reflection", "preroll_s": 0.5}
    bad = tech.post("/api/record", json={**base, "flume_length_mm": 300.0, "roi_x_mm": [150.0, 50.0], "depth_mm": 50})
    assert bad.status_code == 422 and "need 0 <= X0 < X1 mm" in bad.json()["detail"]
    missing = tech.post("/api/record", json=base)  # a new session without a flume: nothing to compute from
    assert missing.status_code == 422 and "flume" in missing.json()["detail"]
    assert tech.get("/api/sessions").json()["sessions"] == []  # refusals stored nothing
    no_plan = tech.post("/api/record", json={**base, "plan_path": None, "flume_length_mm": 300.0})
    assert no_plan.status_code == 422 and "needs a wavemaker plan" in no_plan.json()["detail"]
    assert tech.post("/api/record", json={"session": "R"}).status_code == 422  # duration stop without duration_s
    r = tech.post("/api/record", json={**base, "flume_length_mm": 300.0, "roi_x_mm": [50.0, 150.0], "depth_mm": 50})
    assert r.status_code == 202, r.text
    header = {"waveform": "regular", "parameters": _json.dumps({"freq_hz": 2.0, "amp_mm": 1.0, "cycles": 2})}
    expected = reflection_stop({"flume_length_mm": 300.0, "roi_x_mm": [50.0, 150.0]}, 50.0, header, 0.5).duration_s
    assert r.json()["stop"] == "reflection" and r.json()["duration_s"] == pytest.approx(expected, abs=1e-3)
    st = _wait_done(tech)
    assert st["run"]["state"] == "complete"
    assert st["run"]["frames_recorded"] == round(r.json()["duration_s"] * 100)
    sess = next(s for s in tech.get("/api/sessions").json()["sessions"] if s["name"] == "R")
    assert sess["water_depth_mm"] == 50.0
