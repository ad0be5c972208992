"""The wavemaker's state tells the truth after a run that the host's side ended (issue 15: "the wavemaker chip
stays ok after a host-side failure"): a board that stops answering mid-run leaves it DEGRADED, a board that is
gone leaves it LOST or DEGRADED (never OK, never BUSY), with the failure in its detail, until the next ARM
succeeds; a STOP on purpose leaves it OK. On the firmware simulator through a real pty."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import pytest
from tankside.drivers import protocol as p
from tankside.drivers.base import DeviceState
from tankside.drivers.errors import BoardNotFound, BoardTimeout, DeviceStopped, DriverError
from tankside.drivers.serial_link import SerialLink
from tankside.drivers.wavemaker import Wavemaker
from tankside.pipeline.wavemaker import step_schedule as ss
from tankside.pipeline.wavemaker import waveforms as wf
from tankside.pipeline.wavemaker.rig import WavemakerRig

pytestmark = pytest.mark.usefixtures("simulator")


def _run_then(wm: Wavemaker, plan: ss.StepPlan, during: Callable[[], None]) -> Exception | None:
    """Run ``plan``; once the board has started and a second has passed, do ``during()``; the run's error."""
    errors: list[Exception] = []
    started = threading.Event()

    def run() -> None:
        try:
            wm.run(plan, on_start=lambda _t, _m: started.set())
        except Exception as exc:
            errors.append(exc)

    th = threading.Thread(target=run)
    th.start()
    assert started.wait(30), "the run never started"
    time.sleep(1.0)
    assert wm.state == DeviceState.BUSY
    during()
    th.join(timeout=60)
    assert not th.is_alive(), "the run did not end"
    return errors[0] if errors else None


def _plan(rig: WavemakerRig) -> ss.StepPlan:
    return ss.plan(wf.regular(1.0, 2.0, 12), rig)  # 12 s: streamed while it plays


def test_no_end_of_run_heard_leaves_the_wavemaker_degraded_until_armed() -> None:
    rig = WavemakerRig()
    plan = _plan(rig)
    with SerialLink("sim", timeout_s=0.5) as link:
        wm = Wavemaker(link, rig)
        wm.prepare(plan)
        with pytest.raises(BoardTimeout, match=r"no end of the run from the board within 1\.0 s"):
            wm.run(plan, timeout_s=1.0)  # the host stops waiting for the 12 s plan's end after 1 s
        h = wm.health()
        assert h["state"] == "degraded", h  # the old code left it "busy" (and the station's settle() made it "ok")
        assert h["detail"] == "last run failed: no end of the run from the board within 1.0 s", h
        link.request(p.Cmd.STOP)  # as the next run's ready() does: the board may still be playing the plan
        wm.arm()
        assert wm.state == DeviceState.OK and wm.health()["detail"] == ""


def test_a_board_gone_mid_run_is_not_ok() -> None:
    rig = WavemakerRig()
    plan = _plan(rig)
    link = SerialLink("sim", timeout_s=0.5)
    link.open()
    try:
        wm = Wavemaker(link, rig)
        wm.prepare(plan)
        assert link.sim is not None
        sim = link.sim
        err = _run_then(wm, plan, sim.close)  # the board is unplugged
        assert isinstance(err, (BoardNotFound, BoardTimeout)), repr(err)
        h = wm.health()
        assert h["state"] in ("lost", "degraded") and h["detail"].startswith("last run failed: "), h
        with pytest.raises(DriverError):
            wm.arm()  # nothing answers: still not ok
        assert wm.state != DeviceState.OK
    finally:
        link.close()


def test_a_stop_on_purpose_leaves_it_ok() -> None:
    rig = WavemakerRig()
    plan = _plan(rig)
    with SerialLink("sim") as link:
        wm = Wavemaker(link, rig)
        wm.prepare(plan)
        err = _run_then(wm, plan, wm.halt)
        assert isinstance(err, DeviceStopped), repr(err)
        assert wm.state == DeviceState.OK and wm.health()["detail"] == ""
