"""Comments, config snapshot, archive files and path escapes."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import pytest
from fastapi import HTTPException
from fastapi.testclient import TestClient
from tankside.server.routes.record import plan_file
from tankside.server.security.paths import PathEscape, safe_join


def test_comments_and_effective_config(as_role: Callable[[str], TestClient]) -> None:
    sup = as_role("supervisor")
    assert sup.post("/api/comments", json={"subject": "run/1", "text": "phase looks off"}).status_code == 201
    got = sup.get("/api/comments", params={"subject": "run/1"}).json()["comments"]
    assert [(c["user"], c["text"]) for c in got] == [("supervisor", "phase looks off")]
    cfg = sup.get("/api/config").json()
    assert cfg["id"] >= 1 and len(cfg["digest"]) == 64
    # the simulated rig is the thesis' desktop flume (§2.3), with one still-water depth for tank and plunger
    tank, wm = cfg["config"]["tank"], cfg["config"]["wavemaker"]
    assert (tank["length_mm"], tank["width_mm"], tank["water_depth_mm"]) == (1530.0, 600.0, 50.0), tank
    assert wm["depth_mm"] == tank["water_depth_mm"]


def test_one_still_water_depth() -> None:
    from tankside.server.config import ConfigError, parse_config

    with pytest.raises(ConfigError, match=r"tank\.water_depth_mm 80 mm differs from wavemaker\.depth_mm 50 mm"):
        parse_config({"tank": {"water_depth_mm": 80}}, "t")
    cfg = parse_config({"tank": {"water_depth_mm": 80}, "wavemaker": {"depth_mm": 80}}, "t")
    assert cfg.tank.water_depth_mm == cfg.wavemaker.depth_mm == 80


@pytest.mark.parametrize("bad", ["../x", "a/../../x", "/etc/passwd", "a\\..\\x", "a\x00b", "..", "./../.."])
def test_safe_join_rejects_escapes(tmp_path: Path, bad: str) -> None:
    with pytest.raises(PathEscape):
        safe_join(tmp_path / "root", bad)


def test_safe_join_rejects_symlink_out(tmp_path: Path) -> None:
    root = tmp_path / "root"
    root.mkdir()
    (root / "link").symlink_to(tmp_path)
    with pytest.raises(PathEscape):
        safe_join(root, "link/secret")
    assert safe_join(root, "a/b.nc") == (root / "a" / "b.nc").resolve()


def test_files_route_serves_archive_only(as_role: Callable[[str], TestClient]) -> None:
    c = as_role("supervisor")
    st = c.app.state.station  # type: ignore[attr-defined]
    (st.runs_dir / "r1").mkdir()
    (st.runs_dir / "r1" / "eta.csv").write_text("t,eta\n0,1\n")
    assert c.get("/api/files/r1/eta.csv").text == "t,eta\n0,1\n"
    for bad in ("../tankside.sqlite", "..%2ftankside.sqlite", "%2e%2e/tankside.sqlite", "r1/../../tankside.sqlite"):
        r = c.get("/api/files/" + bad)
        assert r.status_code == 404, bad
        assert b"SQLite" not in r.content


# --- the Record page's plan: relative, or absolute inside the data directory (issue 15) ------------------------
def _plan(path: Path) -> Path:
    from rec_helpers import write_plan

    path.parent.mkdir(parents=True, exist_ok=True)
    return write_plan(path)


def test_plan_file_takes_absolute_paths_inside_the_data_dir_only(tmp_path: Path) -> None:
    data = tmp_path / "data"
    plan = _plan(data / "wavemaker" / "plans" / "PLAN-1.csv")
    assert plan_file(data, str(plan)) == plan.resolve()  # as the Wavemaker page shows it
    assert plan_file(data, "wavemaker/plans/PLAN-1.csv") == plan.resolve()
    outside = _plan(tmp_path / "elsewhere" / "PLAN.csv")
    with pytest.raises(HTTPException) as e:
        plan_file(data, str(outside))
    assert e.value.status_code == 422 and str(data.resolve()) in str(e.value.detail)
    assert "outside the data directory" in str(e.value.detail)
    (data / "out").symlink_to(tmp_path / "elsewhere")  # inside by name, outside once resolved
    with pytest.raises(HTTPException) as e:
        plan_file(data, str(data / "out" / "PLAN.csv"))
    assert e.value.status_code == 422 and str(data.resolve()) in str(e.value.detail)
    with pytest.raises(HTTPException) as e:
        plan_file(data, str(data / "wavemaker" / "plans" / "missing.csv"))
    assert e.value.status_code == 422 and "not found" in str(e.value.detail)
    with pytest.raises(HTTPException) as e:
        plan_file(data, "../elsewhere/PLAN.csv")
    assert e.value.status_code == 422 and str(data.resolve()) in str(e.value.detail)


def test_record_route_accepts_the_wavemaker_pages_absolute_plan_path(as_role: Callable[[str], TestClient]) -> None:
    tech = as_role("technician")
    st = tech.app.state.station  # type: ignore[attr-defined]
    assert tech.post("/api/control/take", json={}).status_code == 200
    plan = _plan(st.data_dir / "wavemaker" / "plans" / "PLAN-20260101T000000_000000Z.csv")
    # a dots-mode float is refused after the plan is resolved: the answer tells which check stopped it
    base = {"session": "S", "duration_s": 1.0, "mode": "dots", "body": "decay"}
    r = tech.post("/api/record", json={**base, "plan_path": str(plan)})
    assert r.status_code == 422 and "raw mode" in r.json()["detail"], r.text
    r = tech.post("/api/record", json={**base, "plan_path": "/etc/passwd"})
    assert r.status_code == 422, r.text
    assert "outside the data directory" in r.json()["detail"] and str(st.data_dir.resolve()) in r.json()["detail"]


def test_record_plans_lists_kept_plans_newest_first(as_role: Callable[[str], TestClient]) -> None:
    sup = as_role("supervisor")
    st = sup.app.state.station  # type: ignore[attr-defined]
    old = _plan(st.data_dir / "plans" / "PLAN.csv")
    os.utime(old, (1_000_000, 1_000_000))
    new = _plan(st.data_dir / "wavemaker" / "plans" / "PLAN-2.csv")
    got = sup.get("/api/record/plans").json()
    assert [p["path"] for p in got["plans"]] == ["wavemaker/plans/PLAN-2.csv", "plans/PLAN.csv"]
    first = got["plans"][0]
    assert first["abs_path"] == str(new.resolve()) and first["waveform"] == "regular"
    assert first["duration_s"] == pytest.approx(1.0, abs=0.01) and first["total_steps"] > 0
    assert first["armed"] is False and got["armed"] is None and got["data_dir"] == str(st.data_dir.resolve())
