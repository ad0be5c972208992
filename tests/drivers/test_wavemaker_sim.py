"""Plans executed by the firmware simulator through a real pty: step times, limits, probe calibration."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from tankside.drivers import protocol as p
from tankside.drivers.errors import BoardFault, BoardNotFound, BoardTimeout, CommandRefused, DeviceStopped
from tankside.drivers.probe import CalibrationSettings, ProbeCalibrator
from tankside.drivers.serial_link import SerialLink
from tankside.drivers.sim_board import SimOptions
from tankside.drivers.wavemaker import TriggerSettings, Wavemaker
from tankside.pipeline.errors import PlanLimitError
from tankside.pipeline.probes import calibration as pc
from tankside.pipeline.wavemaker import step_schedule as ss
from tankside.pipeline.wavemaker import waveforms as wf
from tankside.pipeline.wavemaker.rig import WavemakerRig

pytestmark = pytest.mark.usefixtures("simulator")


def _read_log(path) -> np.ndarray:
    return np.loadtxt(path, dtype=np.int64, ndmin=2)


@pytest.mark.parametrize("method", ["step-time", "pulse-rate"])
def test_executed_step_times_match_plan(tmp_path, method) -> None:
    rig = WavemakerRig()
    plan = ss.plan(wf.regular(2.0, 1.5, 3, ramp_cycles=1), rig, method=method)
    log = tmp_path / "steps.log"
    link = SerialLink("sim", sim=SimOptions(speed=1.0, step_log=str(log)))
    link.open()
    try:
        report = Wavemaker(link, rig).run(plan, trigger=TriggerSettings(fps_hz=125.0, width_us=1000))
    finally:
        link.close()  # ends the simulator, which flushes its step log
    t_plan, pos_plan = plan.step_times()
    got = _read_log(log)
    assert report.executed_steps == plan.total_steps == got.shape[0]
    err = np.abs(got[:, 0] - report.start_us - t_plan)
    assert err.max() <= 10, f"step time error up to {err.max()} µs"
    assert np.array_equal(got[:, 2], pos_plan)  # physical position after every step
    assert report.final_position_steps == 0
    # the trigger started on the same tick: 125 fps over the run (+1 for the pulse at t = 0)
    assert report.trigger is not None and report.trigger.actual_hz == 125.0
    assert report.trigger_pulses >= int(plan.duration_us / 8000)


def test_plan_refused_before_sending_when_rig_is_stricter(tmp_path) -> None:
    plan = ss.plan(wf.regular(2.0, 1.5, 1), WavemakerRig())
    strict = WavemakerRig(travel_max_mm=2.0, travel_min_mm=-2.0)
    with SerialLink("sim") as link:
        wm = Wavemaker(link, strict)
        t_first = np.arccos(1 - 2 * 1002 / 1500) / (2 * np.pi * 2.0)  # eq. 2.22: step 1002 = 2.004 mm
        msg = rf"2\.004 mm exceeds the limit travel_max_mm = 2 mm, first at t = {t_first:.6f} s"
        with pytest.raises(PlanLimitError, match=msg):
            wm.run(plan)
        st = link.status()
        assert st.executed_steps == 0 and st.queued == 0 and st.position_steps == 0


def test_a_board_step_ceiling_lowers_the_rate_limit_and_refuses_faster_plans() -> None:
    """A board that steps at most 15 kHz (the AVR port's BOARD_MAX_STEP_RATE_HZ, here the simulator's option):
    the rig's 50 kHz limit is lowered to it, a plan needing 18.8 kHz is refused by name before anything is sent,
    and a 9.4 kHz plan runs."""
    rig = WavemakerRig()
    fast = ss.plan(wf.regular(2.0, 3.0, 1), rig)  # 2π · 2 Hz · 3 mm = 37.7 mm/s = 18.8 kHz at 500 steps/mm
    slow = ss.plan(wf.regular(2.0, 1.5, 1), rig)
    assert 15_000 < 1e6 / fast.interval_us[fast.steps > 0].min() < rig.max_step_rate_hz
    with SerialLink("sim") as link:  # the PC build has no ceiling
        wm = Wavemaker(link, rig)
        assert wm.board_max_step_rate_hz() == 0 and wm.limits() is rig
        wm.configure()
        assert link.get_config(p.ConfigKey.MAX_STEP_RATE_HZ) == 50_000
    with SerialLink("sim", sim=SimOptions(speed=5.0, board_max_step_rate_hz=15_000)) as link:
        assert link.get_config(p.ConfigKey.MAX_STEP_RATE_HZ) == 15_000  # lowered on the board at power-on
        with pytest.raises(CommandRefused, match="MAX_STEP_RATE_HZ = 50000: RATE_LIMIT"):
            link.set_config(p.ConfigKey.MAX_STEP_RATE_HZ, 50_000)
        wm = Wavemaker(link, rig)
        assert wm.board_max_step_rate_hz() == 15_000 and wm.limits().max_step_rate_hz == 15_000
        with pytest.raises(
            PlanLimitError,
            match=r"step rate \(this board steps at most 15000 Hz\) 15151\.5 Hz exceeds "
            r"the limit max_step_rate_hz = 15000 Hz, first at t = 0\.0731",
        ):
            wm.run(fast)
        st = link.status()
        assert st.executed_steps == 0 and st.queued == 0 and st.position_steps == 0
        wm.configure()  # the rig's 50 kHz is sent as the board's 15 kHz, not refused
        assert link.get_config(p.ConfigKey.MAX_STEP_RATE_HZ) == 15_000
        rep = wm.run(slow)
        assert rep.executed_steps == slow.total_steps and rep.final_position_steps == 0


def test_estop_input_stops_the_run() -> None:
    rig = WavemakerRig()
    plan = ss.plan(wf.regular(1.0, 2.0, 5), rig)
    with SerialLink("sim") as link:
        wm = Wavemaker(link, rig)
        wm.prepare(plan)
        errors: list[Exception] = []
        started = threading.Event()

        def run() -> None:
            try:
                wm.run(plan, on_start=lambda _t, _m: started.set())
            except Exception as exc:
                errors.append(exc)

        th = threading.Thread(target=run)
        th.start()
        assert started.wait(10)  # the board has started: the e-stop input comes during the motion
        time.sleep(0.5)
        link.sim.set_estop(True)  # type: ignore[union-attr]
        th.join(timeout=10)
        assert errors and isinstance(errors[0], BoardFault) and "ESTOP" in str(errors[0])
        a = link.status()
        time.sleep(0.2)
        b = link.status()
        assert 0 < a.executed_steps == b.executed_steps < plan.total_steps
        assert a.estop_input and not a.armed
        with pytest.raises(DeviceStopped, match="e-stop input is active"):
            wm.arm()
        link.sim.set_estop(False)  # type: ignore[union-attr]
        time.sleep(0.1)
        wm.arm()
        assert link.status().armed


def test_probe_calibration_recovers_known_gain(tmp_path) -> None:
    gain, offset = 187.3, 30211.0
    opts = SimOptions(speed=250.0, probe_gain=gain, probe_offset=offset, probe_noise=4.0, seed=7)
    with SerialLink("sim", sim=opts) as link:
        settings = CalibrationSettings()
        points = ProbeCalibrator(link, settings).run()
    assert len(points) == 53
    pos = np.array([pt.position_mm for pt in points])
    assert pos.max() == 52.0 and pos.min() == -52.0 and pos[-1] == 0.0
    cal = pc.fit("P1", pos, pc.point_means([pt.samples for pt in points]), settings.passes())
    assert abs(cal.gain - gain) / gain < 1e-3
    assert abs(cal.offset - offset) < 2.0
    assert cal.r2 > 0.9999 and cal.points == 53
    path = pc.store(cal, tmp_path)
    current, history = pc.load(tmp_path, "P1")
    assert path.exists() and current.gain == cal.gain and len(history) == 1


def test_probe_routine_refused_by_firmware_travel_limits() -> None:
    with SerialLink("sim") as link:
        cal = ProbeCalibrator(link, CalibrationSettings())
        cal.configure()
        link.set_config(p.ConfigKey.TRAVEL_MAX_STEPS, 20_000)  # 40 mm: the routine needs 52 mm up
        link.request(p.Cmd.ARM)
        with pytest.raises(CommandRefused, match="TRAVEL_LIMIT"):
            link.request(p.Cmd.CAL_START)
        st = link.status()
        assert st.executed_steps == 0 and not st.calibrating and st.mode == 0


def test_homing_against_the_simulated_switch() -> None:
    rig = WavemakerRig(homing_speed_mm_s=20.0)
    with SerialLink("sim", sim=SimOptions(speed=5.0, switch_mm=-3.0)) as link:
        wm = Wavemaker(link, rig)
        wm.configure()
        wm.arm()
        assert wm.home() == 0
        st = link.status()
        assert st.homed and st.position_steps == 0 and not st.limit_switch
        # home = backoff (500 steps) above the switch at -3 mm: 1500 steps down, then 500 up
        assert st.executed_steps == 1500 + 500


def test_board_gone_mid_session_is_a_clear_error() -> None:
    link = SerialLink("sim", timeout_s=0.5)
    link.open()
    try:
        assert link.sim is not None
        link.sim.close()  # the board is unplugged
        with pytest.raises((BoardNotFound, BoardTimeout)):
            link.status()
    finally:
        link.close()
