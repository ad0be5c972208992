"""The station opens GenICam cameras named in the rig config (``driver = "aravis"``): Aravis' fake GigE camera
on loopback is previewed like the simulated ones; a camera that is not there shows as lost, with the reason."""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from station_helpers import PASSWORD, login
from tankside.drivers.cameras.aravis import aravis_available, aravis_devices
from tankside.server.app import create_app
from tankside.server.config import parse_config
from tankside.server.security.accounts import add_user

FAKE = "arv-fake-gv-camera-0.8"


def station(tmp_path: Path, cameras: list[dict[str, object]]) -> TestClient:
    cfg = parse_config({"station": {"data_dir": str(tmp_path / "data"), "viser": False}, "cameras": cameras}, "test")
    app = create_app(cfg)
    add_user(app.state.station.db, "technician", "technician", PASSWORD)
    client = TestClient(app)
    client.__enter__()
    login(client, "technician")
    return client


def test_a_missing_genicam_camera_is_reported_lost_and_the_other_camera_works(tmp_path: Path) -> None:
    ok, _ = aravis_available()
    if not ok and os.environ.get("CI", "").lower() != "true":
        pytest.skip("Aravis bindings not installed (docker/system-deps.sh)")
    c = station(tmp_path, [{"name": "cam0", "driver": "aravis", "device_id": "NoSuchCamera-42"}, {"name": "cam1"}])
    try:
        r = c.get("/api/cameras")
        assert r.status_code == 200, r.text
        body = r.json()
        assert [cam["name"] for cam in body["cameras"]] == ["cam1"]
        assert body["unavailable"][0]["name"] == "cam0" and "NoSuchCamera-42" in body["unavailable"][0]["error"]
        health = c.get("/api/health").json()["devices"]
        assert health["cam0"]["state"] == "lost" and "NoSuchCamera-42" in health["cam0"]["detail"]
        r = c.post("/api/cameras/cam0/settings", json={"exposure_us": 1000})
        assert r.status_code in (409, 503), r.text  # no lease: 409; with it, the camera is unavailable
    finally:
        c.__exit__(None, None, None)


def test_the_fake_gige_camera_is_previewed_by_the_station(tmp_path: Path) -> None:
    ok, why = aravis_available()
    if not ok or shutil.which(FAKE) is None:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(why or f"{FAKE} missing")
        pytest.skip(why or f"{FAKE} missing")
    proc = subprocess.Popen([FAKE, "-i", "lo"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        end = time.monotonic() + 10
        while not any(d.model == "Fake" for d in aravis_devices()):
            assert proc.poll() is None and time.monotonic() < end, "fake camera not discovered on lo"
            time.sleep(0.2)
        c = station(tmp_path, [{"name": "cam0", "driver": "aravis"}, {"name": "cam1"}])
        try:
            cams = {cam["name"]: cam for cam in c.get("/api/cameras").json()["cameras"]}
            assert cams["cam0"]["info"]["backend"] == "aravis" and cams["cam0"]["info"]["model"] == "Fake"
            end = time.monotonic() + 15
            while True:  # the preview worker delivers frames from the fake camera
                st = c.get("/api/cameras").json()["cameras"][0]["statistics"]
                if st.get("delivered", 0) >= 3:
                    break
                assert time.monotonic() < end, st
                time.sleep(0.3)
        finally:
            c.__exit__(None, None, None)
    finally:
        proc.terminate()
        proc.wait(5)
