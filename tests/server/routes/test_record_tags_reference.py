"""The Record page's tags, note and reference choice (issue 15 item 2): stored with the run (the note as its
first comment); a reference that does not exist or did not complete is refused before anything is recorded;
the live progress carries the newest surface as a small grid for the page's map."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from fastapi.testclient import TestClient
from tankside.server.routes.record import LiveFigures


def _until_done(c: TestClient, timeout_s: float = 60.0) -> None:
    end = time.monotonic() + timeout_s
    while c.get("/api/record").json()["running"]:
        assert time.monotonic() < end, "the recording did not end"
        time.sleep(0.05)


def test_tags_note_and_reference_are_kept(as_role: Callable[[str], TestClient]) -> None:
    tech = as_role("technician")
    assert tech.post("/api/control/take", json={}).status_code == 200
    base = {"session": "T", "duration_s": 0.3, "fps": 20.0, "preroll_s": 0.0}
    first = tech.post("/api/record", json=base)
    assert first.status_code == 202, first.text
    _until_done(tech)
    ref = first.json()["run_id"]
    runs_before = len(tech.get("/api/runs").json()["runs"])
    missing = tech.post("/api/record", json={**base, "reference_run_id": 999})
    assert missing.status_code == 404 and "reference run 999 does not exist" in missing.json()["detail"]
    comma = tech.post("/api/record", json={**base, "tags": ["a,b"]})
    assert comma.status_code == 422 and "'a,b'" in comma.json()["detail"]
    assert len(tech.get("/api/runs").json()["runs"]) == runs_before  # refused: nothing was added
    r = tech.post(
        "/api/record", json={**base, "tags": ["calm", " repeat "], "note": "lid closed", "reference_run_id": ref}
    )
    assert r.status_code == 202, r.text
    _until_done(tech)
    run = tech.get(f"/api/runs/{r.json()['run_id']}").json()
    assert run["state"] == "complete" and run["tags"] == ["calm", "repeat"] and run["reference_run_id"] == ref, run
    comments = tech.get(f"/api/runs/{run['id']}/comments").json()["comments"]
    assert [(c["user"], c["text"]) for c in comments] == [("technician", "lid closed")]
    assert tech.get("/api/runs", params={"tag": "calm"}).json()["runs"][0]["id"] == run["id"]


def test_live_figures_carry_a_small_grid_for_the_map() -> None:
    live = LiveFigures(50.0)
    z = np.linspace(-1, 1, 27 * 50).reshape(27, 50)
    z[3, 4] = np.nan
    live.surface(np.stack([z, z, z], axis=-1))
    grid = live.take({"frames_planned": 10, "frames_recorded": 5})["surface"]["eta_grid_mm"]
    assert len(grid) == 27 and len(grid[0]) == 50 and grid[3][4] is None and grid[-1][-1] == 1.0
    big = np.zeros((100, 200))
    live.surface(np.stack([big, big, big], axis=-1))
    grid = live.take({})["surface"]["eta_grid_mm"]
    assert len(grid) <= 30 and len(grid[0]) <= 60
    for v in (1.0, 2.0, 3.0):  # surfaces come at the frame rate; a progress event shows the newest of them
        live.surface(np.full((27, 50, 3), v))
    surf = live.take({})["surface"]
    assert surf["eta_max_mm"] == 3.0 and surf["surfaces"] == 5
    assert live.take({})["surface"] == surf  # no newer one: the same figures again
