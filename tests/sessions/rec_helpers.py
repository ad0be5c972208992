"""Helpers for the archive/recording tests: a real PLAN.csv, the CLI in a subprocess, waiting for the journal."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from tankside.pipeline.wavemaker import step_schedule as ss
from tankside.pipeline.wavemaker import waveforms as wf
from tankside.pipeline.wavemaker.rig import WavemakerRig
from tankside.sessions.archive.journal import Journal
from tankside.sessions.recording.runner import RunDevices

TANKSIDE = [str(Path(sys.executable).parent / "tankside")]


def write_plan(path: Path, freq_hz: float = 2.0, amp_mm: float = 1.0, cycles: int = 2) -> Path:
    result = ss.plan(wf.regular(freq_hz, amp_mm, cycles, 0), WavemakerRig.from_toml(None))
    result.write_csv(path)
    return path


@contextmanager
def sim_wavemaker(speed: float = 1.0) -> Iterator[RunDevices]:
    """A recording's devices with a real wavemaker: the firmware simulator behind a board-link process."""
    from tankside.drivers.link_process import ProcessLink
    from tankside.drivers.sim_board import SimOptions
    from tankside.drivers.wavemaker import Wavemaker

    link = ProcessLink("sim", sim=SimOptions(speed=speed))
    link.open()
    try:
        yield RunDevices(
            wavemaker=Wavemaker(link, WavemakerRig.from_toml(None)), board_pid=link.sim.pid if link.sim else None
        )
    finally:
        link.close()


def record_cmd(data: Path, plan: Path, duration: float, session: str = "S", *extra: str) -> list[str]:
    return [
        *TANKSIDE,
        "record",
        "--session",
        session,
        "--plan",
        str(plan),
        "--duration",
        str(duration),
        "--json",
        "--data-dir",
        str(data),
        *extra,
    ]


def run_cli(*args: str, check: bool = True, stdin: str | None = None) -> subprocess.CompletedProcess[str]:
    p = subprocess.run(
        [*TANKSIDE, *args],
        capture_output=True,
        text=True,
        timeout=120,
        input=stdin,
        env={**os.environ, "COLUMNS": "200"},
    )
    if check and p.returncode != 0:
        raise AssertionError(f"tankside {' '.join(args)} exited {p.returncode}:\n{p.stdout}\n{p.stderr}")
    return p


def wait_frames(run_dir: Path, n: int, timeout_s: float = 30.0) -> int:
    """Wait until the run's journal holds ``n`` frames; returns the count."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        got = Journal.summarize(run_dir / "journal.jsonl").frames
        if got >= n:
            return got
        time.sleep(0.05)
    raise AssertionError(f"{run_dir}: fewer than {n} frames journaled after {timeout_s} s")


def run_json(run_dir: Path, timeout_s: float = 30.0) -> dict[str, Any]:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        p = run_dir / "run.json"
        if p.exists():
            return json.loads(p.read_text())
        time.sleep(0.05)
    raise AssertionError(f"{run_dir}/run.json never appeared")


def calibrate_sim_probes(data: Path, probes: tuple[str, ...] = ("probe0", "probe1", "probe2")) -> None:
    """The simulator's probe line (SimOptions' gain and offset: 200 counts/mm, 32768 counts at level 0), what the
    Probes page's routine fits on it, as the current calibration of ``probes`` (the board's three inputs by
    default): a recording on the simulated board then stores its probes in mm (uncalibrated: counts)."""
    from tankside.drivers.sim_board import SimOptions
    from tankside.pipeline.probes import calibration as pc

    sim = SimOptions()
    levels = [-4.0, 0.0, 4.0]
    for name in probes:
        cal = pc.ProbeCalibration(
            probe=name,
            gain=sim.probe_gain,
            offset=sim.probe_offset,
            r2=1.0,
            points=len(levels),
            level_mm=levels,
            reading=[sim.probe_offset + sim.probe_gain * v for v in levels],
            residual_mm=[0.0] * len(levels),
            passes=["up"] * len(levels),
            hysteresis_mm=0.0,
            residual_rms_mm=0.0,
            meta={"accepted_by": "test fixture"},
        )
        pc.store(cal, data)
