"""Recording on the simulated rig: CLI contract, Zarr frames, live + final reconstruction, pre-checks."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from rec_helpers import calibrate_sim_probes, record_cmd, run_cli, write_plan
from tankside.sessions.archive.index import Archive
from tankside.sessions.archive.journal import Journal
from tankside.sessions.archive.rawstore import RawReader


@pytest.fixture(scope="module")
def plan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_plan(tmp_path_factory.mktemp("plan") / "PLAN.csv")


def test_record_raw_two_seconds(tmp_path: Path, plan: Path) -> None:
    calibrate_sim_probes(tmp_path)  # the board streams the probes; uncalibrated they would be stored as counts
    p = subprocess.run(record_cmd(tmp_path, plan, 2.0), capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    rec = json.loads(p.stdout)
    assert rec["state"] == "complete" and rec["frames_recorded"] == 200 and rec["frames_dropped"] == 0
    assert {"raw", "surface", "probes", "journal"} <= set(rec["products"])
    d = tmp_path / rec["directory"]
    raw = RawReader(d / "raw.zarr")
    assert raw.shape == (200, 240, 320)
    for i in (0, 123, 199):
        imgs = raw.frame(i)
        assert len(imgs) == 2 and imgs[0].dtype == np.uint8 and imgs[0].max() > 100  # dots, not fill
    ev = {r["name"]: r["t"] for r in Journal.read(d / "journal.jsonl") if r["k"] == "event"}
    assert ev["trigger_start"] == 0.0 and 0.45 < ev["motor_start"] < 0.65  # one clock, 0.5 s pre-roll
    assert "motor_done" in ev
    ds = xr.open_dataset(d / "surface.nc")
    z = ds["z"].values
    assert z.shape == (200, 9, 14) and np.isfinite(z).mean() > 0.95
    assert np.nanstd(z[:40]) < 0.2  # still water during the pre-roll
    amp = np.nanpercentile(np.abs(z[120:]), 99)
    assert 0.3 < amp < 0.8  # the plan's wave: 1.0 mm of plunger × H/S 0.5 (the default transfer table)
    ds.close()
    probes = np.loadtxt(d / "probes.csv", delimiter=",", skiprows=1)
    assert probes.shape[1] == 4 and 1.95 < probes[-1, 0] < 2.0
    source = next(r["detail"] for r in Journal.read(d / "journal.jsonl") if r.get("name") == "probe_source")
    assert source["source"] == "board" and source["simulated"], source  # `record` streams them from the board
    meta = json.loads((d / "run.json").read_text())
    assert meta["camera_settings"]["cam0"]["trigger"] == "hardware"


def test_record_dots_mode(tmp_path: Path, plan: Path) -> None:
    p = subprocess.run(
        record_cmd(tmp_path, plan, 1.0, "S", "--mode", "dots", "--decimate", "10"),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr
    rec = json.loads(p.stdout)
    d = tmp_path / rec["directory"]
    raw = RawReader(d / "raw.zarr")
    assert raw.shape[0] == 10  # every 10th frame kept raw
    with pytest.raises(IndexError, match="raw kept every 10"):
        raw.frame(5)
    dots = raw.dots_of(57)
    assert dots.shape == (2, 9, 14, 2) and np.isfinite(dots).mean() > 0.95
    z = xr.open_dataset(d / "surface.nc")["z"].values
    assert z.shape[0] == 100 and np.isfinite(z).mean() > 0.95


def test_refuses_a_run_the_disk_cannot_hold(tmp_path: Path, plan: Path, small_fs: Path) -> None:
    db = f"sqlite:///{tmp_path / 'idx.sqlite'}"
    p = subprocess.run(
        record_cmd(small_fs, plan, 30.0, "S", "--database-url", db), capture_output=True, text=True, timeout=60
    )
    assert p.returncode == 2
    assert "raw recording needs about" in p.stderr and "MB is free" in p.stderr
    a = Archive(small_fs, db)
    [(run, _)] = a.runs()
    assert run.state == "aborted" and run.frames_recorded == 0 and "MB is free" in run.reason
    a.close()


def test_enforces_the_measured_rate(tmp_path: Path, plan: Path) -> None:
    (tmp_path / "recording_limits.json").write_text(json.dumps({"raw:320x240": {"sustainable_fps": 50.0}}))
    p = subprocess.run(record_cmd(tmp_path, plan, 1.0), capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert "100 Hz exceeds the measured sustainable rate 50 Hz" in p.stderr
    ok = subprocess.run(record_cmd(tmp_path, plan, 0.8, "S", "--fps", "40"), capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0, ok.stderr


def test_bad_input_changes_nothing(tmp_path: Path, plan: Path) -> None:
    p = run_cli(
        "record", "--session", "S", "--plan", str(plan), "--duration", "-1", "--data-dir", str(tmp_path), check=False
    )
    assert p.returncode == 2 and "duration -1.0 s must be in (0, 3600] s" in p.stderr
    assert json.loads(run_cli("runs", "list", "--json", "--data-dir", str(tmp_path)).stdout) == []


def test_record_through_the_camera_drivers(tmp_path: Path, plan: Path) -> None:
    p = subprocess.run(
        record_cmd(tmp_path, plan, 1.0, "S", "--cameras", "drivers"), capture_output=True, text=True, timeout=120
    )
    assert p.returncode == 0, p.stderr
    rec = json.loads(p.stdout)
    assert rec["state"] == "complete" and rec["frames_recorded"] == 100 and rec["frames_dropped"] == 0
    d = tmp_path / rec["directory"]
    meta = json.loads((d / "run.json").read_text())
    assert meta["camera_settings"]["cam1"]["trigger_mode"] == "on"  # read back from the driver
    z = xr.open_dataset(d / "surface.nc")["z"].values
    assert np.isfinite(z).mean() > 0.95 and 0.6 < np.nanpercentile(np.abs(z), 99) < 1.5
