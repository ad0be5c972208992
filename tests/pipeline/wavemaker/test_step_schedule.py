"""Step schedules: exact amplitude and timing, both thesis methods, limits, PLAN.csv."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tankside.pipeline.errors import PlanLimitError, WaveformError
from tankside.pipeline.wavemaker import step_schedule as ss
from tankside.pipeline.wavemaker import waveforms as wf
from tankside.pipeline.wavemaker.rig import WavemakerRig

RIG = WavemakerRig()


def _position_at(plan: ss.StepPlan, t_us: np.ndarray) -> np.ndarray:
    ts, pos = plan.step_times()
    i = np.searchsorted(ts, t_us, side="right") - 1
    return np.where(i >= 0, pos[np.maximum(i, 0)], 0)


def test_regular_closed_form_eq_2_22() -> None:
    f, a, cycles = 2.0, 1.5, 3
    plan = ss.plan(wf.regular(f, a, cycles), RIG)
    n = round(2 * a / RIG.step_mm)
    ts, pos = plan.step_times()
    assert plan.total_steps == 2 * n * cycles and pos.max() == n and pos[-1] == 0
    i = np.arange(1, n + 1)
    expect = np.arccos(1 - 2 * i / n) / (2 * math.pi * f) * 1e6
    assert np.abs(ts[:n] - expect).max() <= 0.5  # rounded to the microsecond, no drift
    returns = ts[(pos == 0)]
    period_us = 1e6 / f
    assert np.abs(returns - period_us * np.arange(1, cycles + 1)).max() <= 0.5
    assert abs(float(plan.header["period_error_max"].split()[0])) < 0.01
    assert "eq. 2.22" in plan.header["method"]


def test_amplitude_rounded_to_one_microstep() -> None:
    for amp in (0.0761, 1.5003, 2.34567):
        plan = ss.plan(wf.regular(1.0, amp, 1), RIG)
        planned = plan.header["amplitude_mm"]["planned"]
        assert abs(planned - amp) <= RIG.step_mm / 2
        assert plan.position_steps.max() * RIG.step_mm == pytest.approx(2 * planned)


@pytest.mark.parametrize("method", ["step-time", "pulse-rate"])
def test_ramped_plans_follow_the_trajectory(method: str) -> None:
    traj = wf.regular(2.0, 1.5, 3, ramp_cycles=1)
    plan = ss.plan(traj, RIG, method=method, pieces=400)
    t = np.linspace(0, traj.duration_s, 200001)
    dev = np.abs(_position_at(plan, np.rint(t * 1e6)) * RIG.step_mm - traj.position(t))
    if method == "step-time":  # position is the nearest micro-step (plus the 1 µs rounding)
        assert dev.max() <= RIG.step_mm / 2 + np.abs(traj.velocity(t)).max() * 1e-6 + 1e-12
    else:  # exact at slice boundaries, within one slice of motion in between
        tau = np.arange(0, 5 * 400 + 1) * (0.5 / 400)
        exact = np.floor(traj.position(tau) / RIG.step_mm + 0.5)
        assert np.array_equal(_position_at(plan, np.rint(tau * 1e6)), exact)
        assert dev.max() <= np.abs(traj.velocity(t)).max() * 0.5 / 400
    assert plan.position_steps[-1] == 0


def test_microstepping_range_and_fine_steps(tmp_path) -> None:
    with pytest.raises(WaveformError, match=r"micro-stepping 33 is outside the driver range 1\.\.32"):
        WavemakerRig(microstepping=33)
    rig = WavemakerRig(microstepping=32, max_step_rate_hz=200000)
    plan = ss.plan(wf.regular(1.0, 1.0, 1), rig)
    assert rig.step_mm == 4 / 6400 and plan.position_steps.max() == 3200
    plan.write_csv(tmp_path / "p.csv")
    back = ss.StepPlan.read_csv(tmp_path / "p.csv")
    assert np.array_equal(back.t_us, plan.t_us) and np.array_equal(back.interval_us, plan.interval_us)
    assert back.step_mm == rig.step_mm


def test_plan_csv_contract(tmp_path) -> None:
    plan = ss.plan(wf.regular(2.0, 1.5, 3), RIG)
    path = tmp_path / "PLAN.csv"
    plan.write_csv(path)
    lines = path.read_text().splitlines()
    comments = [ln for ln in lines if ln.startswith("#")]
    body = [ln for ln in lines if not ln.startswith("#")]
    assert lines[: len(comments)] == comments  # comment lines first
    text = "\n".join(comments)
    for key in ("waveform: regular", "parameters:", "microstepping: 10", "lead_mm_per_rev: 4.0", "method:"):
        assert key in text
    assert body[0] == "t_us,steps,direction,position_um"
    rows = np.array([r.split(",") for r in body[1:]], dtype=float)
    assert rows[-1, 0] == plan.duration_us == 1_500_000  # t_us is the time at the end of the segment
    assert np.allclose(np.cumsum(rows[:, 1] * rows[:, 2]) * 2.0, rows[:, 3])  # position_um after it
    back = ss.StepPlan.read_csv(path)
    assert back.header["waveform"] == "regular"


def test_limits_name_limit_value_and_first_time() -> None:
    with pytest.raises(PlanLimitError, match="max_frequency_hz = 6 Hz") as e:
        ss.plan(wf.regular(7.0, 0.5, 2), RIG)
    assert e.value.value == 7.0 and e.value.t_s == 0.0
    # 4 Hz, a = 5 mm: v = aω sin ωt first exceeds 100 mm/s at arcsin(100 / (aω)) / ω
    w = 2 * math.pi * 4.0
    with pytest.raises(PlanLimitError, match="max_speed_mm_s = 100 mm/s") as e:
        ss.plan(wf.regular(4.0, 5.0, 2), WavemakerRig(max_accel_mm_s2=1e6))
    assert e.value.t_s == pytest.approx(math.asin(100 / (5 * w)) / w, abs=1e-9)
    assert e.value.value > 100
    with pytest.raises(PlanLimitError, match="max_accel_mm_s2"):
        ss.plan(wf.regular(6.0, 6.0, 1), WavemakerRig(max_speed_mm_s=1000, max_step_rate_hz=1e6))
    with pytest.raises(PlanLimitError, match="travel_max_mm = 25 mm") as e:
        ss.plan(wf.regular(0.5, 13.0, 1), RIG)
    assert e.value.t_s == pytest.approx(math.acos(1 - 25 / 13) / (2 * math.pi * 0.5), abs=1e-9)
    with pytest.raises(PlanLimitError, match="max_step_rate_hz"):  # 32 µsteps: 100 mm/s is 160 kHz
        ss.plan(wf.regular(2.0, 6.0, 1), WavemakerRig(microstepping=32, max_speed_mm_s=1000))


def test_thesis_capability_6hz_at_4mm_stroke_fits() -> None:
    plan = ss.plan(wf.regular(6.0, 2.0, 3, ramp_cycles=1), RIG)  # 4 mm stroke at 6 Hz: 75 mm/s peak
    assert plan.position_steps.max() * RIG.step_mm <= 4.0 + 1e-9


def test_jonswap_plan_deterministic_and_exact() -> None:
    from tankside.pipeline.wavemaker.plunger_transfer import TransferTable

    t1 = wf.jonswap(5.0, 1.1, 20.0, 3, TransferTable(), 50.0)
    t2 = wf.jonswap(5.0, 1.1, 20.0, 3, TransferTable(), 50.0)
    t3 = wf.jonswap(5.0, 1.1, 20.0, 4, TransferTable(), 50.0)
    p1, p2, p3 = (ss.plan(t, RIG) for t in (t1, t2, t3))
    assert np.array_equal(p1.t_us, p2.t_us) and not np.array_equal(p1.t_us, p3.t_us)
    t = np.linspace(0, t1.duration_s, 100001)
    dev = np.abs(_position_at(p1, np.rint(t * 1e6)) * RIG.step_mm - t1.position(t))
    assert dev.max() <= RIG.step_mm / 2 + 100 * 1e-6 + 1e-12
    x = t1.position(np.arange(0, 20, 0.01))
    # plunger Hm0 = wave Hm0 / (H/S) = 5 / 0.5 mm, less the tapers
    assert 7.0 < 4 * x.std() < 10.5
