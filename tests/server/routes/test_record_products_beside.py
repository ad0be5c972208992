"""A station recording's products are made in a child process, beside the next recording.

In a soak the products of a 60 s run took 9 min inside the station's process (its GIL shared with the pages'
requests) and the next recording was refused with 409 "making its products" all that time.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from station_helpers import PASSWORD, login, make_config
from tankside.server import products_process
from tankside.server.app import create_app
from tankside.server.routes import record as record_routes
from tankside.server.security.accounts import add_user
from tankside.sessions.errors import RecordingError


def _wait(c: TestClient, what: str, cond: Any, timeout_s: float = 180.0) -> dict[str, Any]:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        st = c.get("/api/record").json()
        if cond(st):
            return dict(st)
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what} (last: {st})")


def test_the_next_run_starts_while_the_last_ones_products_are_made(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    gate = threading.Event()
    made: list[Path] = []

    def held(run_dir: Path, recon: Any, reference: Path | None = None) -> dict[str, str]:  # the real child process,
        assert gate.wait(120), "the test never let the products start"  # started once the test says
        made.append(run_dir)
        return products_process.products_in_child(run_dir, recon, reference)

    monkeypatch.setattr(record_routes, "products_in_child", held)
    app = create_app(make_config(tmp_path / "data"))
    add_user(app.state.station.db, "technician", "technician", PASSWORD)
    with TestClient(app) as c:
        login(c, "technician")
        assert c.post("/api/control/take", json={}).status_code == 200
        first = c.post("/api/record", json={"session": "P", "duration_s": 1.0, "fps": 20.0})
        assert first.status_code == 202, first.text
        a = first.json()["run_id"]
        st = _wait(c, f"run {a} over", lambda s: s["run"] and s["run"]["state"] not in ("planned", "recording"))
        assert st["run"]["state"] == "complete", st
        assert st["running"] and st["products_pending"] == [a], st  # over, its products not made yet
        assert "surface" not in st["run"]["products"]
        hub = app.state.station.hub  # what every page is told: the run's end, before its products are made
        assert hub is not None and hub.run["state"] == "complete" and hub.run["run"] == a, hub.run
        second = c.post("/api/record", json={"session": "P", "duration_s": 1.0, "fps": 20.0})
        assert second.status_code == 202, second.text  # was 409 "run … is complete and making its products"
        b = second.json()["run_id"]
        st = c.get("/api/record").json()
        assert st["run_id"] == b and a in st["products_pending"], st
        with c.websocket_connect("/api/events") as ws:  # as a page listens (the Review page reloads its run)
            gate.set()
            told: dict[int, dict[str, Any]] = {}
            for _ in range(20_000):
                ev = ws.receive_json()
                if ev["type"] == "run.products":
                    told[ev["run"]] = ev
                if len(told) == 2:
                    break
        assert sorted(told) == [a, b], told
        assert all({"surface", "probes", "raw"} <= set(ev["products"]) for ev in told.values()), told
        _wait(c, "both runs' products", lambda s: not s["running"] and not s["products_pending"])
        assert hub.run["run"] == b, hub.run  # a's products did not make it the station's run again
        for rid in (a, b):
            run = c.get(f"/api/runs/{rid}").json()
            assert run["state"] == "complete", run
            assert {"surface", "probes", "raw"} <= set(run["products"]), run
            surface = tmp_path / "data" / run["directory"] / run["products"]["surface"]
            assert surface.stat().st_size > 0
    assert len(made) == 2


def test_the_products_process_runs_below_the_station_and_names_its_failure(tmp_path: Path) -> None:
    probe = subprocess.run(
        [sys.executable, "-c", "import os; print(os.nice(0))"],
        capture_output=True,
        text=True,
        preexec_fn=products_process._child,
        check=True,
    )
    assert int(probe.stdout) == min(19, os.nice(0) + products_process.PRODUCTS_NICE)
    (tmp_path / "run.json").write_text('{"grid": [9, 14], "settings": {"fps": 20.0, "mode": "raw"}}')
    from tankside.pipeline.stereo.reconstruction import ReconstructionConfig

    with pytest.raises(RecordingError, match=r"exit status 2: .*no complete frames"):
        products_process.products_in_child(tmp_path, ReconstructionConfig(rows=9, cols=14))


def test_recon_settings_cross_to_the_child_unchanged() -> None:
    from tankside.pipeline.stereo.detection import DetectorConfig
    from tankside.pipeline.stereo.reconstruction import ReconstructionConfig
    from tankside.sessions.reconstruct.run_products import recon_from_json, recon_to_json

    cfg = ReconstructionConfig(rows=9, cols=14, threads=1, detector=DetectorConfig(flux_range=(0.5, 2.0), window=7))
    assert recon_from_json(recon_to_json(cfg)) == cfg
    with pytest.raises(ValueError, match="no setting 'colz'"):
        recon_from_json('{"rows": 9, "colz": 14}')
