"""Faults that really happen during a recording: kill -9, a full filesystem, the camera process killed,
the firmware simulator's pty closed.  Each ends with a readable, correctly marked run and a clear reason."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from disk_limits import LimitedDisk
from live_server import free_port
from rec_helpers import TANKSIDE, record_cmd, run_cli, run_json, wait_frames, write_plan
from tankside.sessions.archive.journal import Journal, complete_frames
from tankside.sessions.archive.rawstore import RawReader
from tankside.sessions.reconstruct.reprocess import process_run_dir

PASSWORD = "correct horse battery"


@pytest.fixture(scope="module")
def long_plan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_plan(tmp_path_factory.mktemp("plan") / "PLAN.csv", cycles=10)  # 5 s of motion


def _run_dir(data: Path) -> Path:
    end = time.monotonic() + 30
    while time.monotonic() < end:
        dirs = list((data / "runs").glob("*/*"))
        if dirs:
            return dirs[0]
        time.sleep(0.05)
    raise AssertionError("no run directory appeared")


def _kill_quietly(pid: int | None) -> None:
    if pid:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def _frames_readable(run_dir: Path) -> list[int]:
    ids = complete_frames(run_dir)
    raw = RawReader(run_dir / "raw.zarr")
    for i in (ids[0], ids[len(ids) // 2], ids[-1]):
        assert all(img.max() > 100 for img in raw.frame(i)), f"frame {i} journaled but not readable"
    return ids


def _finish(proc: subprocess.Popen[str]) -> tuple[int, dict]:
    out, err = proc.communicate(timeout=60)
    return proc.returncode, (json.loads(out) if out.strip() else {"stderr": err})


def _serve(data: Path, cfg: Path, port: int) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [*TANKSIDE, "serve", "--config", str(cfg), "--data", str(data), "--port", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_health(base: str, proc: subprocess.Popen[str], timeout_s: float = 90.0) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise AssertionError(f"station exited {proc.returncode}: {proc.stderr.read() if proc.stderr else ''}")
        try:
            if httpx.get(f"{base}/api/health", timeout=1.0).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    raise AssertionError(f"station at {base} not healthy after {timeout_s} s")


def _signed_in(base: str) -> httpx.Client:
    c = httpx.Client(base_url=base, timeout=10.0)
    csrf = c.get("/api/login").json()["csrf"]
    r = c.post("/api/login", json={"name": "tech", "password": PASSWORD}, headers={"X-CSRF-Token": csrf})
    assert r.status_code == 200, r.text
    c.headers["X-CSRF-Token"] = str(r.json()["csrf"])
    return c


def test_kill_9_of_the_station_then_restart_marks_interrupted(tmp_path: Path) -> None:
    """``tankside serve`` records through its API and is killed with SIGKILL; the restarted station marks the
    run interrupted at start, every journaled frame reads back, and the index and files are intact.  No
    wavemaker plan: the run must still be recording when it is killed, whatever the machine's load."""
    data = tmp_path / "data"
    data.mkdir()
    cfg = tmp_path / "rig.toml"
    cfg.write_text("[station]\nviser = false\n")
    run_cli(
        "user",
        "add",
        "tech",
        "--role",
        "technician",
        "--password-stdin",
        "--data",
        str(data),
        "--config",
        str(cfg),
        stdin=PASSWORD + "\n",
    )
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    station = _serve(data, cfg, port)
    try:
        _wait_health(base, station)
        c = _signed_in(base)
        assert c.post("/api/control/take", json={}).status_code == 200
        r = c.post("/api/record", json={"session": "K", "duration_s": 30.0})
        assert r.status_code == 202, r.text
        run_id = r.json()["run_id"]
        d = _run_dir(data)
        wait_frames(d, 60, timeout_s=60)
        station.send_signal(signal.SIGKILL)
        station.wait(timeout=10)
        c.close()
    finally:
        station.kill()
        station.communicate()
    db = data / "tankside.sqlite"
    with sqlite3.connect(db) as con:  # the kill left the run "recording"
        assert con.execute("SELECT state FROM archive_runs WHERE id = ?", (run_id,)).fetchone() == ("recording",)
    station = _serve(data, cfg, port)
    try:
        _wait_health(base, station)
        with sqlite3.connect(db) as con:  # marked at start, before any archive request
            state, frames, reason = con.execute(
                "SELECT state, frames_recorded, reason FROM archive_runs WHERE id = ?", (run_id,)
            ).fetchone()
            assert con.execute("PRAGMA integrity_check").fetchone() == ("ok",)
        assert state == "interrupted" and frames >= 60 and "ended without closing" in reason, reason
        c = _signed_in(base)
        rec = c.get(f"/api/runs/{run_id}").json()
        assert rec["state"] == "interrupted" and rec["frames_recorded"] == frames
        end = time.monotonic() + 120  # the restarted station makes the interrupted run's products by itself
        # surface.nc is written before the run's reason is updated: wait for both
        while (
            not ("surface.nc" in rec["files"] and "products made at restart" in rec["reason"])
            and time.monotonic() < end
        ):
            time.sleep(0.5)
            rec = c.get(f"/api/runs/{run_id}").json()
        c.close()
        assert "surface.nc" in rec["files"] and "products made at restart" in rec["reason"], rec
    finally:
        station.terminate()
        station.communicate(timeout=30)
    summary = Journal.summarize(d / "journal.jsonl")
    assert summary.torn_lines <= 1 and summary.frames == frames and summary.state is None  # no stop record
    ids = _frames_readable(d)
    assert len(ids) == frames
    raw = RawReader(d / "raw.zarr")
    assert all(raw.frame(i)[0].shape == (240, 320) for i in ids)  # every journaled frame decodes
    assert json.loads((d / "run.json").read_text())["settings"]["duration_s"] == 30.0
    products = process_run_dir(d)  # what was flushed reconstructs
    assert products["surface"] == "surface.nc"


def test_full_filesystem_stops_cleanly(long_plan: Path, limited_disk: LimitedDisk) -> None:
    limited_disk.prepare(72)
    fs = limited_disk.data
    proc = subprocess.Popen(
        record_cmd(fs, long_plan, 4.0, "S", "--database-url", limited_disk.db_url),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    d = _run_dir(fs)
    wait_frames(d, 40)
    limited_disk.fill(proc)
    code, rec = _finish(proc)  # a hang fails here (60 s)
    assert code == 1, rec
    assert rec["state"] == "aborted" and "disk full" in rec["reason"], rec
    assert 40 <= rec["frames_recorded"] < 400  # stopped at the fault, not at the planned 400 frames
    limited_disk.release()
    ids = _frames_readable(d)
    assert len(ids) >= 40


def test_camera_process_killed(tmp_path: Path, long_plan: Path) -> None:
    proc = subprocess.Popen(
        record_cmd(tmp_path, long_plan, 4.0, "S", "--camera-process"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    d = _run_dir(tmp_path)
    cam = run_json(d)["rig"]["camera_pid"]
    wait_frames(d, 50)
    os.kill(cam, signal.SIGKILL)
    code, rec = _finish(proc)
    assert code == 1 and rec["state"] == "aborted", rec
    assert "camera lost" in rec["reason"] and f"camera process {cam} is gone" in rec["reason"]
    assert 50 <= rec["frames_recorded"] < 400
    _frames_readable(d)
    ev = [r["name"] for r in Journal.read(d / "journal.jsonl") if r["k"] == "event"]
    assert "motor_done" not in ev  # the wavemaker was stopped, not left to finish its plan


def test_firmware_pty_closed(tmp_path: Path, long_plan: Path) -> None:
    proc = subprocess.Popen(
        record_cmd(tmp_path, long_plan, 4.0), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    d = _run_dir(tmp_path)
    board = run_json(d)["rig"]["board_pid"]
    wait_frames(d, 90)  # the wavemaker starts at 0.5 s
    os.kill(board, signal.SIGKILL)  # the simulator and its pty go away
    code, rec = _finish(proc)
    assert code == 1 and rec["state"] == "aborted", rec
    assert "wavemaker or serial link failed" in rec["reason"], rec
    assert rec["frames_recorded"] >= 90
    ids = _frames_readable(d)
    assert np.all(np.diff(ids) >= 1)


def test_full_disk_holding_the_index_too(long_plan: Path, limited_disk: LimitedDisk) -> None:
    """The station's default set-up: the index (SQLite) in the data directory on the disk that fills.  The run
    still ends ``aborted`` naming the full disk, with exactly the frames its journal holds; after a restart the
    row says the same as the journal (tmpfs: the space reserve let the stop line and the row be written)."""
    limited_disk.prepare(72)
    fs = limited_disk.data
    proc = subprocess.Popen(
        record_cmd(fs, long_plan, 4.0, "S"), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    d = _run_dir(fs)
    wait_frames(d, 40)
    limited_disk.fill(proc)
    code, rec = _finish(proc)
    assert code == 1, rec
    assert rec["state"] == "aborted" and "disk full" in rec["reason"], rec
    journaled = Journal.summarize(d / "journal.jsonl").frames
    assert rec["frames_recorded"] == journaled and 40 <= journaled < 400, (rec, journaled)
    limited_disk.release()
    from tankside.sessions.archive.index import Archive

    a = Archive(fs)  # a restart: recovery reads the journal where the row could not be written
    try:
        row = a.get_run(rec["id"])
        assert row.frames_recorded == journaled
        assert not (d / ".space_reserve").exists()
        if limited_disk.kind == "tmpfs":  # a full disk: the reserve made room for the end
            assert row.state == "aborted" and "disk full" in row.reason, (row.state, row.reason)
        else:  # every file of the child was capped: the journal has no stop line, the row says so
            assert row.state in ("aborted", "interrupted"), row.state
    finally:
        a.close()
