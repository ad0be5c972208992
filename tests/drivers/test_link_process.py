"""The board link in its own process (drivers/link_process.py) against the real firmware simulator."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from tankside.drivers import protocol as p
from tankside.drivers.errors import BoardFault, CommandRefused
from tankside.drivers.link_process import ProcessLink
from tankside.drivers.sim_board import SimOptions
from tankside.drivers.streaming import PRELOAD_S
from tankside.drivers.wavemaker import Wavemaker
from tankside.pipeline.wavemaker import step_schedule as ss
from tankside.pipeline.wavemaker import waveforms as wf
from tankside.pipeline.wavemaker.rig import WavemakerRig

pytestmark = pytest.mark.usefixtures("simulator")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return not (stat.exists() and stat.read_text().split()[2] == "Z")  # a zombie has ended


def test_a_plan_plays_through_the_link_process(tmp_path) -> None:
    rig = WavemakerRig()
    plan = ss.plan(wf.regular(2.0, 1.5, 3, ramp_cycles=1), rig)
    log = tmp_path / "steps.log"
    link = ProcessLink("sim", sim=SimOptions(speed=1.0, step_log=str(log)))
    link.open()
    try:
        assert link.pid != os.getpid() and link.sim is not None and _alive(link.sim.pid)
        wm = Wavemaker(link, rig)
        report = wm.run(plan)
        assert wm.last_stream is not None and wm.last_stream.segments == len(plan.segments())
    finally:
        link.close()
    t_plan, pos_plan = plan.step_times()
    got = np.loadtxt(log, dtype=np.int64, ndmin=2)
    assert report.executed_steps == plan.total_steps == got.shape[0]
    assert np.abs(got[:, 0] - report.start_us - t_plan).max() <= 10
    assert np.array_equal(got[:, 2], pos_plan)


def test_the_wait_before_a_timed_start_fills_the_queue() -> None:
    """A START on the caller's tick (a recording's pre-roll) spends the wait filling the board's queue, so the motion
    starts with seconds queued, not with APPENDs back to back behind a fast start; START still comes on the tick."""
    rig = WavemakerRig()
    plan = ss.plan(wf.regular(2.0, 1.5, 40, ramp_cycles=1), rig)  # 20 s of motion, more than the preload
    link = ProcessLink("sim", sim=SimOptions(speed=1.0))
    link.open()
    try:
        wm = Wavemaker(link, rig)
        wm.ready(plan)
        start_at = time.monotonic() + 1.0
        started: list[float] = []
        wm.run(plan, start_at=start_at, on_start=lambda _us, at: started.append(at))
        stream = wm.last_stream
        assert stream is not None
        assert stream.queued_at_start_s > 4 * PRELOAD_S, stream  # the preload alone is 0.5 s
        assert started and 0 <= started[0] - start_at < 0.5
    finally:
        link.close()


def test_errors_cross_the_pipe_typed() -> None:
    with ProcessLink("sim") as link:
        with pytest.raises(CommandRefused) as exc:
            link.request(p.Cmd.START)  # not armed
        assert exc.value.result == p.Result.NOT_ARMED
        assert link.get_config(p.ConfigKey.TRAVEL_MAX_STEPS) == 12500


def test_the_e_stop_input_faults_a_streaming_run() -> None:
    rig = WavemakerRig()
    plan = ss.plan(wf.regular(1.0, 1.0, 30), rig)
    with ProcessLink("sim") as link:
        wm = Wavemaker(link, rig)
        assert link.sim is not None
        import threading

        wm.prepare(plan)
        threading.Timer(1.0, link.sim.set_estop, args=(True,)).start()
        with pytest.raises(BoardFault, match="ESTOP"):
            wm.run(plan)
        assert link.status().executed_steps < plan.total_steps
        link.sim.set_estop(False)


CHILD = """
import json, sys, time
from tankside.drivers.link_process import ProcessLink
link = ProcessLink("sim")
link.open()
print(json.dumps({"link": link.pid, "sim": link.sim.pid}), flush=True)
time.sleep(600)
"""


def test_a_killed_owner_leaves_no_link_process_or_simulator() -> None:
    owner = subprocess.Popen([sys.executable, "-c", CHILD], stdout=subprocess.PIPE, text=True)
    try:
        assert owner.stdout is not None
        pids = json.loads(owner.stdout.readline())
        assert _alive(pids["link"]) and _alive(pids["sim"])
        os.kill(owner.pid, signal.SIGKILL)
        owner.wait(10)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and (_alive(pids["link"]) or _alive(pids["sim"])):
            time.sleep(0.05)
        assert not _alive(pids["link"]), "link process outlived its owner"
        assert not _alive(pids["sim"]), "firmware simulator outlived its owner"
    finally:
        if owner.poll() is None:
            owner.kill()
            owner.wait(10)
        if owner.stdout is not None:
            owner.stdout.close()


def test_a_plan_from_off_home_is_refused_until_homed() -> None:
    """A run stopped half-way leaves the plunger off home; the next plan would leave the travel from there, so it
    is refused by name before anything is queued; after homing it plays."""
    import threading

    from tankside.drivers.errors import DeviceStopped, DriverError

    rig = WavemakerRig(travel_max_mm=2.5, travel_min_mm=-6.0)  # the simulator's switch is at -5 mm
    plan = ss.plan(wf.regular(1.0, 1.0, 3), rig)  # 0 .. 2 mm
    with ProcessLink("sim") as link:
        wm = Wavemaker(link, rig)
        wm.prepare(plan)
        stopper = threading.Timer(0.8, wm.halt)
        stopper.start()
        with pytest.raises(DeviceStopped):
            wm.run(plan)
        at = link.status().position_steps
        assert at * rig.step_mm > 0.5, at
        with pytest.raises(DriverError, match=r"plunger is at .* mm.*home it first"):
            wm.run(plan)
        assert link.status().queued == 0 and link.status().position_steps == at  # nothing sent, nothing moved
        wm.arm()
        assert wm.home() == 0
        report = wm.run(plan)
        assert report.executed_steps == plan.total_steps
