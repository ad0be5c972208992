"""The Record page's API on a rig of two GenICam cameras (``tankside sim gige``): the station's own cameras, lent by
the Setup page's previews, hardware-triggered by the station's board."""

from __future__ import annotations

import time
import tomllib
from pathlib import Path

from fastapi.testclient import TestClient
from gige_helpers import serials, sim_gige
from station_helpers import PASSWORD, ROLES, login
from tankside.server.app import create_app
from tankside.server.config import parse_config
from tankside.server.security.accounts import add_user


def test_the_record_api_records_through_the_stations_gige_cameras(tmp_path: Path) -> None:
    with sim_gige(tmp_path, serials("S")) as sim:
        rig = tomllib.loads(Path(sim["rig"]).read_text())
        cfg = parse_config({**rig, "station": {"data_dir": str(tmp_path / "data"), "viser": False}}, "test")
        app = create_app(cfg)
        for role in ROLES:
            add_user(app.state.station.db, role, role, PASSWORD)
        with TestClient(app) as tech:
            login(tech, "technician")
            assert tech.post("/api/control/take", json={}).status_code == 200
            r = tech.post("/api/record", json={"session": "G", "duration_s": 1.0, "fps": 40.0, "preroll_s": 0.5})
            assert r.status_code == 202, r.text
            end = time.monotonic() + 240
            while tech.get("/api/record").json()["running"]:
                assert time.monotonic() < end, "the recording did not end"
                time.sleep(0.2)
            run = tech.get(f"/api/runs/{r.json()['run_id']}").json()
            assert run["state"] == "complete", run.get("reason")
            assert run["frames_recorded"] == 40 and run["frames_dropped"] == 0
            settings = run.get("camera_settings") or {}
            assert {s.get("serial") for s in settings.values()} == set(sim["serials"])  # the GigE cameras
