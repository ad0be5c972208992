"""Motion-capture routes (server/routes/tracks.py) on a real station app: roles, refusals, tracking end to end."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from tankside.server.archive_access import open_archive
from tankside.server.cli import build_app
from tankside.sessions.wec.tracks_nc import read_tracks
from track_helpers import prepared_marker_run, recorded_body_run, run_dir, wait_tracked
from typer.testing import CliRunner


def _archive(client: TestClient) -> Any:
    app: Any = client.app
    return open_archive(app, app.state.station)


@pytest.fixture
def body_run(client: TestClient) -> tuple[int, dict[str, Any]]:
    return prepared_marker_run(_archive(client), seconds=8.0, fps=25.0)


def test_roles_and_frames(
    client: TestClient, as_role: Callable[[str], TestClient], body_run: tuple[int, dict[str, Any]]
) -> None:
    rid, _ = body_run
    assert client.get(f"/api/runs/{rid}/markers/first").status_code == 401
    assert client.post(f"/api/runs/{rid}/tracks", json={}).status_code in (401, 403)
    sup = as_role("supervisor")
    first = sup.get(f"/api/runs/{rid}/markers/first")
    assert first.status_code == 200, first.text
    d = first.json()
    assert [len(c) for c in d["cameras"]] == [4, 4] and d["match"] is not None and len(d["match"]) == 4
    assert d["image_size"] == [[320, 240], [320, 240]] and d["body"]["damping_ratio"] == 0.06
    r = sup.post(f"/api/runs/{rid}/tracks", json={})
    assert r.status_code == 403
    assert sup.get(f"/api/runs/{rid}/tracks/status").json()["state"] == "none"
    assert sup.get(f"/api/runs/{rid}/tracks").status_code == 404
    png = sup.get(f"/api/runs/{rid}/frames/{d['frame']}/1.png")
    assert png.status_code == 200 and png.content[:8] == b"\x89PNG\r\n\x1a\n"
    import cv2

    img = np.asarray(cv2.imdecode(np.frombuffer(png.content, np.uint8), cv2.IMREAD_UNCHANGED), dtype=np.float64)
    assert img.shape == (240, 320) and img.max() <= 255
    u, v = (round(x) for x in d["cameras"][1][0])
    assert img[v, u] > np.median(img) + 20  # a detected marker is bright in the served image
    assert sup.get(f"/api/runs/{rid}/frames/0/2.png").status_code == 404
    assert sup.get(f"/api/runs/{rid}/frames/9999/0.png").status_code == 404
    assert sup.get("/api/runs/999/markers/first").status_code == 404


def test_dots_mode_refused(client: TestClient, as_role: Callable[[str], TestClient]) -> None:
    rid, _ = prepared_marker_run(_archive(client), seconds=1.0, mode="dots")
    tech = as_role("technician")
    r = tech.get(f"/api/runs/{rid}/markers/first")
    assert r.status_code == 409 and "dots mode" in r.json()["detail"]
    assert tech.get(f"/api/runs/{rid}/frames/0/0.png").status_code == 200  # a kept raw frame
    r = tech.get(f"/api/runs/{rid}/frames/3/0.png")
    assert r.status_code == 409 and "every 10 frames" in r.json()["detail"]
    assert tech.post(f"/api/runs/{rid}/tracks", json={}).status_code == 409


def test_bad_input_changes_nothing(
    client: TestClient, as_role: Callable[[str], TestClient], body_run: tuple[int, dict[str, Any]]
) -> None:
    rid, _ = body_run
    tech = as_role("technician")
    cands = tech.get(f"/api/runs/{rid}/markers/first").json()["cameras"]
    good = [[*cands[0][0], *cands[1][0]]]
    cases = [
        ({"max_residual_px": 0}, "max_residual_px"),
        ({"markers": 0}, "markers"),
        ({"markers": 3}, "markers 3 expected but the automatic first match pairs 4"),
        ({"first_match": [[*cands[0][0], 5000.0, 10.0]]}, "lies outside the 320×240 px image"),
        ({"first_match": [[1.0, 2.0, 3.0]]}, "at least 4"),
        ({"first_match": [[*good[0], 1.0]]}, "at most 4"),
        ({"first_match": []}, "[uL, vL, uR, vR]"),
        ({"first_match": [[5.0, 5.0, *cands[1][0]]]}, "no marker within 30 px"),
        ({"first_match": good, "markers": 2}, "markers 2 expected but first_match gives 1"),
    ]
    for body, words in cases:
        r = tech.post(f"/api/runs/{rid}/tracks", json=body)
        assert r.status_code == 422, (body, r.text)
        assert words in str(r.json()["detail"]), (body, r.json())
    d = run_dir(_archive(client), rid)
    assert not (d / "tracks.nc").exists() and "tracks" not in _archive(client).get_run(rid).products
    assert tech.get(f"/api/runs/{rid}/tracks/status").json()["state"] == "none"


def test_track_decay_power_end_to_end(client: TestClient, as_role: Callable[[str], TestClient]) -> None:
    """A free-decay run recorded on the simulated rig (SimRigSpec(body="decay"), 6 s at 25 Hz, released after a
    0.5 s pre-roll): tracked through the API, ζ and f_n against the true values in run.json."""
    rid = recorded_body_run(_archive(client), "decay", seconds=6.0, fps=25.0, preroll_s=0.5)
    truth = json.loads((run_dir(_archive(client), rid) / "run.json").read_text())["rig"]["body"]
    tech, sup = as_role("technician"), as_role("supervisor")
    r = tech.post(f"/api/runs/{rid}/tracks", json={"markers": 4})
    assert r.status_code == 202, r.text
    again = tech.post(f"/api/runs/{rid}/tracks", json={})
    assert again.status_code == 409 and "being tracked already" in again.json()["detail"]
    st = wait_tracked(tech, rid)
    assert st["state"] == "done", st
    assert st["done"] == st["total"] == 150 and st["markers"] == 4
    print(f"\ntracking run {rid}: {st['total']} frame pairs (2 × 320×240) in {st['seconds']:.2f} s")
    d = run_dir(_archive(client), rid)
    assert read_tracks(d / "tracks.nc").xyz.shape == (150, 4, 3)
    assert _archive(client).get_run(rid).products["tracks"] == "tracks.nc"
    assert not list(d.glob(".tracks.nc.*"))  # the temporary name is gone

    tr = sup.get(f"/api/runs/{rid}/tracks", params={"max_points": 50}).json()
    assert len(tr["t_s"]) == 50 and tr["step"] == 3 and tr["names"] == ["M0", "M1", "M2", "M3"]
    assert all(m["measured_percent"] == 100.0 and len(m["z"]) == 50 for m in tr["markers"])
    assert tr["median_residual_px"] < 0.1 and tr["distance_mm"] is None
    pitch = np.array(tr["angles_deg"]["pitch"], dtype=float)
    assert np.ptp(pitch) == pytest.approx(2 * truth["pitch0_deg"], abs=2.0)  # held at 8°, first swing to ≈ −6.5°

    dec = sup.get(
        f"/api/runs/{rid}/tracks/decay",
        params={"quantity": "pitch", "inertia": 1.4533, "stiffness": 62.4, "start": truth["release_s"]},
    )
    assert dec.status_code == 200, dec.text
    dd = dec.json()
    print(
        f"free decay: ζ {dd['damping_ratio']:.4f} (true {truth['damping_ratio']}), f_n "
        f"{dd['natural_frequency_hz']:.4f} Hz (true {truth['natural_hz']}), {dd['peaks_used']} extrema"
    )
    assert dd["damping_ratio"] == pytest.approx(truth["damping_ratio"], rel=0.01)  # the 1 % target
    assert dd["natural_frequency_hz"] == pytest.approx(truth["natural_hz"], rel=0.005)
    assert dd["critical_damping"] == pytest.approx(2 * np.sqrt(1.4533 * 62.4))
    assert len(dd["peak_t_s"]) == len(dd["peak_values"]) == dd["peaks_used"] >= 6
    assert dd["unit"] == "deg" and len(dd["t_s"]) == len(dd["values"]) == 150
    bad = sup.get(f"/api/runs/{rid}/tracks/decay", params={"quantity": "heave"})
    assert bad.status_code == 422 and "heave" in bad.json()["detail"]
    bad = sup.get(f"/api/runs/{rid}/tracks/decay", params={"start": 5.9})
    assert bad.status_code == 422 and "start 5.9 s" in bad.json()["detail"]

    pw = sup.get(f"/api/runs/{rid}/tracks/power", params={"damping": 0.876, "window": "0.5:4", "scale": 10})
    assert pw.status_code == 200, pw.text
    pd = pw.json()
    assert pd["mean_power_w"] > 0 and pd["window_s"] == [0.5, 4.0]
    assert pd["mean_power_full_w"] == pytest.approx(pd["mean_power_w"] * 10**3.5)
    assert len(pd["t_s"]) == len(pd["power_w"]) and min(p for p in pd["power_w"] if p is not None) >= 0
    cases: tuple[tuple[dict[str, Any], str], ...] = (
        ({"damping": -1}, "damping -1"),
        ({"damping": 1, "scale": 0}, "scale 0"),
        ({"damping": 1, "window": "4:1"}, "t0 < t1"),
        ({"damping": 1, "window": "a"}, "t0:t1"),
        ({"damping": 1, "window": "0:99"}, "outside the record"),
    )
    for params, words in cases:
        bad = sup.get(f"/api/runs/{rid}/tracks/power", params=params)
        assert bad.status_code == 422 and words in bad.json()["detail"], (params, bad.text)
    bad = sup.get(f"/api/runs/{rid}/tracks/rao")  # a free decay has no regular-wave response
    assert bad.status_code == 422 and "free-decay run" in bad.json()["detail"], bad.text


def test_cli_tracks_an_archived_run(client: TestClient, body_run: tuple[int, dict[str, Any]]) -> None:
    """``tankside wec track RUN_ID`` goes through the same sessions.run_tracks code as the API."""
    rid, _ = body_run
    a = _archive(client)
    out = a.data_dir / "cli-tracks.nc"
    res = CliRunner().invoke(
        build_app(), ["wec", "track", str(rid), "--out", str(out), "--data", str(a.data_dir), "--markers", "4"]
    )
    assert res.exit_code == 0, res.output
    assert "200 frames, 4 markers, 100.0 % measured" in res.output
    assert read_tracks(out).measured.all()
    bad = CliRunner().invoke(
        build_app(),
        ["wec", "track", str(rid), "--out", str(a.data_dir / "x.nc"), "--data", str(a.data_dir), "--markers", "3"],
    )
    assert bad.exit_code == 2 and "expected 3" in bad.output and not (a.data_dir / "x.nc").exists()
