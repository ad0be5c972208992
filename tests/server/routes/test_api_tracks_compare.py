"""``POST /api/runs/{id}/tracks/compare`` on a float run recorded through the simulated rig and tracked through the
API: pitch against a QTM 6D export of the true motion (known lag, the release angle as zero offset), z against a
QTM 3D export in a rotated, shifted lab frame (align_space), roles, refusals, and nothing written anywhere."""

from __future__ import annotations

import json
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from qtm_files import write_qtm_3d, write_qtm_6d
from station_helpers import signed_in
from tankside.pipeline.flume.body import PitchingBody
from tankside.server.archive_access import open_archive
from tankside.sessions.wec.tracks_nc import read_tracks
from track_helpers import recorded_body_run, run_dir, station_app, track_through_api

LEAD_6D_S = 0.137  # QTM's clock leads the stereo trigger by this much (the stereo frame at t is QTM time t + lead)
LEAD_3D_S = 0.08


@pytest.fixture(scope="module")
def tracked(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[TestClient, int, Path, PitchingBody]]:
    """(anonymous client on the app, run id, run directory, the float's true motion) of a tracked decay run."""
    app = station_app(tmp_path_factory.mktemp("compare") / "data")
    with TestClient(app) as anon:
        a = open_archive(app, app.state.station)
        rid = recorded_body_run(a, "decay", seconds=6.0, fps=25.0, preroll_s=0.5)
        track_through_api(signed_in(app, "technician"), rid)
        d = run_dir(a, rid)
        b = json.loads((d / "run.json").read_text())["rig"]["body"]
        body = PitchingBody(**{**b, "hinge_mm": tuple(b["hinge_mm"]), "markers_mm": tuple(map(tuple, b["markers_mm"]))})
        yield anon, rid, d, body


def _qtm_6d(tmp: Path, body: PitchingBody) -> str:
    t_q = np.arange(0.0, 6.2, 0.01)
    pitch = np.degrees(body.pitch_rad(t_q - LEAD_6D_S)) + np.random.default_rng(3).normal(0, 0.005, t_q.size)
    z = np.zeros_like(t_q)
    return write_qtm_6d(
        tmp / "float_6D.tsv", t_q, np.stack([z, z, z + 50], 1), np.stack([z, pitch, z], 1), name="FLOAT"
    ).read_text()


def _snapshot(d: Path) -> dict[str, float]:
    return {str(p.relative_to(d)): p.stat().st_mtime for p in d.rglob("*")}


def _leftovers() -> list[str]:
    return sorted(p.name for p in Path(tempfile.gettempdir()).glob("tankside-compare-*"))


def test_pitch_against_qtm_6d(tracked: tuple[TestClient, int, Path, PitchingBody], tmp_path: Path) -> None:
    anon, rid, d, body = tracked
    sup = signed_in(anon.app, "supervisor")  # reading: any signed-in user, no control lease
    before, tmp_before = _snapshot(d), _leftovers()
    req = {
        "name": "float_6D.tsv",
        "content": _qtm_6d(tmp_path, body),
        "quantity": "pitch",
        "remove_offset": True,
        "min_reference": 2,
        "max_points": 100,
    }
    r = sup.post(f"/api/runs/{rid}/tracks/compare", json=req)
    assert r.status_code == 200, r.text
    c = r.json()
    print(
        f"\npitch vs QTM 6D via the API: lag {c['lag_s']:.4f} s (true {-LEAD_6D_S}), offset {c['offset']:.4f}° "
        f"(release {body.pitch0_deg}°), RMSE {c['rmse_deg']:.4f}°, mean difference "
        f"{c['mean_percent_difference']:.3f} % (SD {c['sd_percent_difference']:.3f} %), {c['n_samples']} samples"
    )
    assert c["lag_s"] == pytest.approx(-LEAD_6D_S, abs=0.004)
    assert c["offset"] == pytest.approx(-body.pitch0_deg, abs=0.05)
    assert c["rmse_deg"] < 0.05 and c["rmse"] == c["rmse_deg"] and c["mean_percent_difference"] < 1.0
    assert c["unit"] == "deg" and c["reference_name"] == "FLOAT pitch" and c["measured_name"] == "rigid-body pitch"
    assert c["n_samples"] > 140 and c["step"] == 2 and len(c["t_s"]) == len(c["difference"]) <= 100
    diff = np.array(c["measured"], dtype=float) - np.array(c["reference"], dtype=float)
    assert np.allclose(diff, np.array(c["difference"], dtype=float), atol=1e-4)
    assert np.ptp(np.array(c["reference"], dtype=float)) > 10  # the decay itself, not a flat line
    plain = sup.post(f"/api/runs/{rid}/tracks/compare", json={**req, "remove_offset": False}).json()
    assert plain["rmse_deg"] > 5 and plain["offset"] == 0  # without it the zeros differ by the release angle
    fixed = sup.post(f"/api/runs/{rid}/tracks/compare", json={**req, "lag_s": -LEAD_6D_S}).json()
    assert fixed["lag_s"] == -LEAD_6D_S and fixed["rmse_deg"] < 0.05
    mean = sup.post(f"/api/runs/{rid}/tracks/compare", json={**req, "zero": "mean"}).json()
    assert mean["zero"] == "mean" and abs(mean["offset"]) < 3 and mean["measured_name"].endswith("(zero: mean pose)")
    assert _snapshot(d) == before and _leftovers() == tmp_before


def test_z_against_qtm_3d_in_a_lab_frame(tracked: tuple[TestClient, int, Path, PitchingBody], tmp_path: Path) -> None:
    anon, rid, d, body = tracked
    tr = read_tracks(d / "tracks.nc")
    t_q = np.arange(0.0, 6.1, 0.01)
    world = np.array([body.markers(t - LEAD_3D_S) for t in t_q])  # (T, 4, 3) stereo world
    i0 = round(LEAD_3D_S / 0.01)  # QTM sample of the first stereo frame
    order = np.linalg.norm(tr.xyz[0][:, None] - world[i0][None], axis=2).argmin(axis=1)
    assert sorted(order.tolist()) == [0, 1, 2, 3]
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    lab = (world[:, order] - np.array([300.0, -120.0, 40.0])) @ R + np.random.default_rng(4).normal(
        0, 0.01, world.shape
    )
    text = write_qtm_3d(tmp_path / "float.tsv", t_q, lab, ["M0", "M1", "M2", "M3"]).read_text()
    tech = signed_in(anon.app, "technician")
    req = {"name": "float.tsv", "content": text, "quantity": "z", "pair": [2, 0], "align_space": True}
    r = tech.post(f"/api/runs/{rid}/tracks/compare", json=req)
    assert r.status_code == 200, r.text
    c = r.json()
    print(
        f"\nz of M2 vs QTM 3D after alignment via the API: lag {c['lag_s']:.4f} s (true {-LEAD_3D_S}), frames "
        f"aligned to {c['space_rms_mm']:.4f} mm RMS, RMSE {c['rmse_mm']:.4f} mm, mean difference "
        f"{c['mean_percent_difference']:.4f} %"
    )
    assert c["lag_s"] == pytest.approx(-LEAD_3D_S, abs=0.004)
    assert np.allclose(c["rotation"], R, atol=2e-3)
    assert c["rmse_mm"] < 0.1 and c["space_rms_mm"] < 0.1 and c["unit"] == "mm"
    raw = tech.post(f"/api/runs/{rid}/tracks/compare", json={**req, "align_space": False}).json()
    assert raw["rmse_mm"] > 30 and "rotation" not in raw  # as exported, z differs by the 40 mm shift
    dist = tech.post(
        f"/api/runs/{rid}/tracks/compare", json={**req, "quantity": "distance", "pair": [0, 1], "align_space": False}
    )
    assert dist.status_code == 200 and dist.json()["rmse_mm"] < 0.1  # a distance needs no frame alignment
    csv = "t_s,pitch_deg\n" + "\n".join(f"{t:.3f},{np.degrees(body.pitch_rad(t)):.5f}" for t in np.arange(0, 6, 0.02))
    r = tech.post(
        f"/api/runs/{rid}/tracks/compare",
        json={"name": "truth.csv", "content": csv, "quantity": "pitch", "remove_offset": True},
    )
    assert r.status_code == 200, r.text
    assert abs(r.json()["lag_s"]) < 0.004 and r.json()["reference_name"] == "pitch_deg"


def test_roles_and_refusals(tracked: tuple[TestClient, int, Path, PitchingBody], tmp_path: Path) -> None:
    anon, rid, d, body = tracked
    six = _qtm_6d(tmp_path, body)
    ok = {"name": "float_6D.tsv", "content": six, "quantity": "pitch"}
    assert anon.post(f"/api/runs/{rid}/tracks/compare", json=ok).status_code == 401
    sup = signed_in(anon.app, "supervisor")
    no_csrf = signed_in(anon.app, "supervisor")
    del no_csrf.headers["X-CSRF-Token"]
    assert no_csrf.post(f"/api/runs/{rid}/tracks/compare", json=ok).status_code == 403
    before, tmp_before = _snapshot(d), _leftovers()
    big = "x" * (20 * 1024 * 1024 + 1)
    cases: tuple[tuple[int, dict[str, Any], str], ...] = (
        (422, {"quantity": "heave"}, "quantity 'heave' must be one of"),
        (422, {"quantity": "distance"}, "not in a 6D export"),
        (422, {"quantity": "pitch", "pair": [0, 7]}, "marker 7 must be in 0…3"),
        (422, {"quantity": "distance", "pair": [1, 1]}, "two different markers"),
        (422, {"name": "float.txt"}, "suffix '.txt' unknown"),
        (422, {"content": "   \n"}, "empty"),
        (422, {"content": "hello\tworld\n1\t2\n"}, "reference 'float_6D.tsv'"),
        (422, {"name": "ref.csv", "content": "t_s,pitch\n0,1\n0.1,2\n"}, "does not name its unit"),
        (422, {"min_reference": -1}, "min_reference -1.0 (mm or deg) must be finite and ≥ 0"),
        (422, {"quantity": "pitch", "align_space": True}, "x, y or z positions"),
        (422, {"zero": "middle"}, "zero 'middle' must be one of first, last, mean"),
        (422, {"lag_s": 50.0}, "after a lag of 50 s the traces share 0 samples; need ≥ 8"),
        (413, {"content": big}, "is 20.0 MiB; the limit is 20 MiB"),
    )
    for status, change, words in cases:
        r = sup.post(f"/api/runs/{rid}/tracks/compare", json={**ok, **change})
        assert r.status_code == status, (change.keys(), r.text[:300])
        assert words in r.json()["detail"], (change.keys(), r.json()["detail"][:300])
        assert str(tempfile.gettempdir()) not in r.json()["detail"]  # the temporary file's name is not leaked
    assert sup.post("/api/runs/999/tracks/compare", json=ok).status_code == 404
    assert _snapshot(d) == before and _leftovers() == tmp_before


def test_no_tracks_yet(tracked: tuple[TestClient, int, Path, PitchingBody], tmp_path: Path) -> None:
    from track_helpers import prepared_marker_run

    anon, _rid, _d, body = tracked
    app: Any = anon.app
    other, _ = prepared_marker_run(open_archive(app, app.state.station), seconds=1.0)
    r = signed_in(anon.app, "supervisor").post(
        f"/api/runs/{other}/tracks/compare",
        json={"name": "f_6D.tsv", "content": _qtm_6d(tmp_path, body), "quantity": "pitch"},
    )
    assert r.status_code == 404 and "no marker tracks yet" in r.json()["detail"]
