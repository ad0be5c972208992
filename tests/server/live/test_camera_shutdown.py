"""Station shutdown stops every thread the Setup previews started (workers, warm-up, camera and trigger threads)."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

from fastapi.testclient import TestClient
from station_helpers import PASSWORD, login, make_config
from tankside.server.app import create_app
from tankside.server.security.accounts import add_user

NAMES = ("preview-", "software-trigger", "board-trigger", "flume-warm", "cam0-sim", "cam1-sim")


def _ours() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.is_alive() and t.name.startswith(NAMES)]


def test_station_close_stops_the_preview_threads(tmp_path: Path) -> None:
    before = _ours()
    app = create_app(make_config(tmp_path / "data"))
    add_user(app.state.station.db, "technician", "technician", PASSWORD)
    with TestClient(app) as c:
        login(c, "technician")
        with c.websocket_connect("/api/cameras/cam0/live") as ws:
            json.loads(ws.receive_text())
            ws.receive_bytes()
        live = app.state.station._live_cameras
        started = live.threads()
        names = {t.name for t in started}
        assert {"preview-cam0", "preview-cam1", "software-trigger", "cam0-sim", "cam1-sim"} <= names, names
    end = time.monotonic() + 5
    while any(t.is_alive() for t in started) and time.monotonic() < end:
        time.sleep(0.05)
    assert [t.name for t in started if t.is_alive()] == []
    assert app.state.station._live_cameras is None
    assert all(cam.state.value == "closed" for cam in live.cameras.values())
    assert [t.name for t in _ours() if t not in before] == []


def test_a_preview_worker_survives_acquisition_stopped_under_it() -> None:
    """A GenICam camera's grab raises once its acquisition is stopped (close, e-stop, a run taking it); the preview
    worker must wait for re-arm, not die with an exception in its thread."""
    from tankside.drivers.errors import CameraError
    from tankside.server.live.cameras import LiveCameras

    live = LiveCameras(["cam0", "cam1"])
    try:
        cam = live.cameras["cam0"]
        plain = cam.grab
        raised = served = 0

        def strict_grab(timeout_s: float = 1.0):  # type: ignore[no-untyped-def]
            nonlocal raised, served
            if not cam.acquiring:  # as AravisCamera.grab does
                raised += 1
                raise CameraError("cam0: not acquiring; call start() first")
            f = plain(timeout_s)
            if f is not None:
                served += 1
                if served % 3 == 0:  # stopped right after a frame came: the worker's next grab finds it stopped
                    cam.stop_acquisition()
            return f

        cam.grab = strict_grab  # type: ignore[method-assign]
        p = live.previews["cam0"]
        end = time.monotonic() + 20
        while raised < 5:  # stopped under the worker five times
            assert time.monotonic() < end, (raised, served)
            time.sleep(0.05)
        worker = next(t for t in live.threads() if t.name == "preview-cam0")
        seq = p.latest()[0]
        got, _, _ = p.wait_newer(seq, timeout_s=10)
        assert worker.is_alive() and got > seq, (worker.is_alive(), seq, got, raised)
    finally:
        live.close()
