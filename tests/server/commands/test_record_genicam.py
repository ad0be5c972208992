"""``tankside record --config`` through GenICam cameras: two virtual-flume GigE Vision cameras (``tankside sim gige``,
Aravis' own fake camera on loopback) triggered by the firmware simulator over the trigger cable.

Everything between camera and recorder is real: Aravis' GVCP/GVSP code, the board's pulse train, the driver's
pairing by trigger count.  320×240 frames, a 2 Hz plan; runs of 1–4 s.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
import xarray as xr
from gige_helpers import serials, sim_gige
from rec_helpers import TANKSIDE, record_cmd, wait_frames, write_plan
from tankside.sessions.archive.journal import Journal


@pytest.fixture(scope="module")
def plan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_plan(tmp_path_factory.mktemp("plan") / "PLAN.csv", freq_hz=2.0, amp_mm=1.0, cycles=2)


def _record(data: Path, plan: Path, rig: str, duration: float, fps: float) -> tuple[int, dict]:
    p = subprocess.run(
        record_cmd(data, plan, duration, "G", "--config", rig, "--fps", str(fps)),
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "COLUMNS": "200"},
    )
    assert p.stdout.strip(), f"tankside record printed nothing (exit {p.returncode}): {p.stderr[-3000:]}"
    return p.returncode, json.loads(p.stdout.strip().splitlines()[-1])


def _run_dir(data: Path, rec: dict) -> Path:
    return data / rec["directory"]


def test_a_run_through_two_gige_cameras_on_the_board_trigger(tmp_path: Path, plan: Path) -> None:
    with sim_gige(tmp_path, serials("R")) as sim:
        code, rec = _record(tmp_path / "data", plan, sim["rig"], 1.5, 50.0)
    assert code == 0 and rec["state"] == "complete", rec["reason"]
    assert rec["frames_recorded"] == 75 and rec["frames_dropped"] == 0 and rec["pairs_lost"] == 0
    for name in ("cam0", "cam1"):
        st = rec["cameras"][name]
        assert (st["delivered"], st["incomplete"], st["dropped"], st["last_trigger"]) == (75, 0, 0, 75)
    run = _run_dir(tmp_path / "data", rec)
    events = {e["name"]: e for e in Journal.read(run / "journal.jsonl") if e.get("k") == "event"}
    assert events["trigger_start"]["detail"]["rate_hz"] == pytest.approx(50.0, rel=1e-3)
    assert events["trigger_board_time"]["detail"]["board_s"] > 0  # frames carry the board's clock
    assert "motor_start" in events and events["motor_start"]["t"] == pytest.approx(0.5, abs=0.1)
    meta = json.loads((run / "run.json").read_text())
    assert meta["camera_stats"]["cam1"]["delivered"] == 75
    armed = meta["camera_settings"].values()
    assert all(s["trigger_source"] == "Software" and s["trigger_mode"] == "on" for s in armed)
    with xr.open_dataset(run / rec["products"]["surface"]) as ds:
        assert ds.sizes["time"] == 75  # every pair reconstructed


def test_lost_packets_are_counted_per_camera_and_never_stored(tmp_path: Path, plan: Path) -> None:
    n = 40
    with sim_gige(tmp_path, serials("L"), "--lost-ratio", "0.01") as sim:
        code, rec = _record(tmp_path / "data", plan, sim["rig"], 1.0, 40.0)
    assert code == 0 and rec["state"] == "complete"
    assert rec["pairs_lost"] > 0 and rec["frames_dropped"] == rec["pairs_lost"]
    assert rec["frames_recorded"] + rec["frames_dropped"] == n
    assert "pairs lost by the cameras" in rec["reason"]
    for st in rec["cameras"].values():  # each trigger once: good, incomplete or never delivered
        assert st["delivered"] + st["incomplete"] + st["dropped"] == n
        assert st["incomplete"] > 0
    run = _run_dir(tmp_path / "data", rec)
    drops = [e for e in Journal.read(run / "journal.jsonl") if e.get("k") == "drop"]
    assert len(drops) == rec["pairs_lost"]
    assert all(e["cameras"] and set(e["cameras"].values()) <= {"incomplete", "dropped"} for e in drops)
    stored = sorted(e["id"] for e in Journal.read(run / "journal.jsonl") if e.get("k") == "frame")
    assert not set(stored) & {e["id"] for e in drops}  # a lost pair is never stored or reconstructed
    with xr.open_dataset(run / rec["products"]["surface"]) as ds:
        assert ds.sizes["time"] == rec["frames_recorded"]


def test_a_camera_that_stops_delivering_ends_the_run_with_the_reason(tmp_path: Path, plan: Path) -> None:
    data = tmp_path / "data"
    with sim_gige(tmp_path, serials("K")) as sim:
        proc = subprocess.Popen(
            [*record_cmd(data, plan, 4.0, "G", "--config", sim["rig"], "--fps", "40")],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            run = None
            end = time.monotonic() + 120
            while run is None and time.monotonic() < end:
                found = sorted(data.glob("runs/*/*/journal.jsonl"))
                run = found[0].parent if found else None
                time.sleep(0.1)
            assert run is not None, "the run never started"
            wait_frames(run, 20, timeout_s=120)
            os.kill(sim["simulator_pid"], signal.SIGKILL)  # the cameras vanish mid-run
            out, _ = proc.communicate(timeout=300)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(5)
    assert out.strip(), f"tankside record printed nothing (exit {proc.returncode}): {_[-3000:]}"
    rec = json.loads(out.strip().splitlines()[-1])
    assert proc.returncode == 1 and rec["state"] == "aborted"
    assert "camera" in rec["reason"] and "delivered no frame" in rec["reason"]
    assert 20 <= rec["frames_recorded"] < 160  # what came before is kept
    assert Journal.summarize(run / "journal.jsonl").frames == rec["frames_recorded"]
    assert (run / rec["products"]["raw"]).exists()


def test_record_refuses_a_rig_with_one_genicam_camera(tmp_path: Path, plan: Path) -> None:
    rig = tmp_path / "rig.toml"
    rig.write_text(
        '[[cameras]]\nname = "cam0"\ndriver = "aravis"\ndevice_id = "X"\n\n[[cameras]]\nname = "cam1"\ndriver = "sim"\n'
    )
    p = subprocess.run(
        [
            *TANKSIDE,
            "record",
            "--session",
            "S",
            "--plan",
            str(plan),
            "--duration",
            "1",
            "--json",
            "--data-dir",
            str(tmp_path / "data"),
            "--config",
            str(rig),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2 and 'driver = "aravis"' in p.stderr and "['aravis', 'sim']" in p.stderr
