"""Seconds of motion the board's queue holds with protocol v2's ramp segments (issue 12 item 3), and a
plan played end to end on the PC simulator whose step log matches the segments' expansion exactly
and the plan within the 2 µs tolerance.

Capacities are the build parameters: ``RIG_QUEUE_CAPACITY`` (firmware/src/executor.h, the PC build
and simulator) and ``QUEUE_CAPACITY`` (firmware/hal_avr/Makefile, the Mega 2560 image).
"""

from __future__ import annotations

import math
import re
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from tankside.pipeline.wavemaker import step_schedule as ss
from tankside.pipeline.wavemaker import step_segments as sg
from tankside.pipeline.wavemaker import waveforms as wf
from tankside.pipeline.wavemaker.plunger_transfer import TransferTable
from tankside.pipeline.wavemaker.rig import WavemakerRig

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"
RIG = WavemakerRig()


def pc_capacity() -> int:
    text = (FIRMWARE / "src" / "executor.h").read_text()
    return int(re.search(r"#define RIG_QUEUE_CAPACITY (\d+)", text).group(1))  # type: ignore[union-attr]


def mega_capacity() -> int:
    text = (FIRMWARE / "hal_avr" / "Makefile").read_text()
    return int(re.search(r"^QUEUE_CAPACITY\s*\?=\s*(\d+)", text, re.M).group(1))  # type: ignore[union-attr]


@cache
def plan_of(name: str) -> ss.StepPlan:
    """The rig's fastest plan (6 Hz at 100 mm/s peak: 50 kHz), the thesis' 2 Hz / 3 mm regular wave and a
    60 s JONSWAP sea, each made as the station makes them (pipeline.step_schedule.plan)."""
    if name == "fastest":
        a = 0.999 * RIG.max_speed_mm_s / (2 * math.pi * RIG.max_frequency_hz)  # 2.65 mm: speed-limited
        return ss.plan(wf.regular(RIG.max_frequency_hz, a, 150, ramp_cycles=1), RIG)  # 25 s
    if name == "thesis":
        return ss.plan(wf.regular(2.0, 3.0, 16, ramp_cycles=1), RIG)
    from tankside.pipeline.wavemaker.request import make_trajectory

    traj, params = make_trajectory("jonswap", RIG, TransferTable(), hs=5.0, tp=1.1, duration=60.0)
    return ss.plan(traj, RIG, waveform_params=params)


def _report(name: str) -> tuple[float, float, int]:
    p = plan_of(name)
    segs = p.segments()
    v1 = [sg.Segment(int(n), 1, int(i)) for n, i in zip(p.steps, p.interval_us, strict=True)]
    pc, mega = sg.queue_seconds(segs, pc_capacity()), sg.queue_seconds(segs, mega_capacity())
    print(
        f"\n{name}: {p.total_steps} steps in {p.duration_us / 1e6:.2f} s, {len(segs)} segments "
        f"({len(segs) / (p.duration_us / 1e6):.0f}/s; protocol v1: {len(v1)}); queue holds {pc:.2f} s on the PC "
        f"({pc_capacity()}), {mega:.2f} s on the Mega ({mega_capacity()}); v1 with 512: "
        f"{sg.queue_seconds(v1, 512):.3f} s"
    )
    return pc, mega, len(segs)


@pytest.mark.parametrize("name", ["fastest", "thesis", "jonswap"])
def test_segments_follow_the_plan_within_the_tolerance(name: str) -> None:
    p = plan_of(name)
    segs = p.segments()
    t, pos = p.step_times()
    bt, bd = sg.expand(segs)
    assert np.abs(bt - t).max() <= sg.TOLERANCE_US
    assert np.array_equal(np.cumsum(bd), pos)  # same steps, same directions: same positions and travel
    plan_min = int(np.diff(np.concatenate([[0], t])).min())
    assert all(sg.validate(s) is None for s in segs)
    assert min(sg.min_interval_us(s) for s in segs) >= plan_min  # never faster than the plan's fastest step
    assert int(np.diff(np.concatenate([[0], bt])).min()) >= plan_min
    assert len(segs) * 40 < p.steps.size  # protocol v1 needed 40x more segments (~1.9 steps each)


@pytest.mark.parametrize("name", ["fastest", "thesis", "jonswap"])
def test_pc_simulator_queue_holds_ten_seconds(name: str) -> None:
    pc, _, _ = _report(name)
    assert pc >= min(10.0, plan_of(name).duration_us / 1e6)  # or the whole plan


@pytest.mark.parametrize("name", ["fastest", "thesis", "jonswap"])
def test_mega_queue_holds_two_seconds(name: str) -> None:
    """Issue 12's target on the Mega 2560, at the rig's fastest plan too: 6 Hz needs ~208 segments a second
    (17 a stroke, most near the turning points), so 2 s takes 416; the port holds 418 (13 B each) since frames
    are decoded in place, streamed out without frame buffers and the TX ring is 256 B (firmware/hal_avr)."""
    _, mega, _ = _report(name)
    assert mega >= 2.0


@pytest.mark.usefixtures("simulator")
def test_played_plan_matches_the_expansion_step_for_step(tmp_path) -> None:
    """The thesis' 2 Hz / 3 mm wave played on the PC simulator through the driver: the board's step log is
    the segments' expansion exactly, and every step within 2 µs of the plan (v1 played it exactly, but
    its 512 segments held 0.06 s)."""
    from tankside.drivers.serial_link import SerialLink
    from tankside.drivers.sim_board import SimOptions
    from tankside.drivers.wavemaker import Wavemaker

    p = ss.plan(wf.regular(2.0, 3.0, 4, ramp_cycles=1), RIG)
    log = tmp_path / "steps.log"
    link = SerialLink("sim", sim=SimOptions(speed=5.0, step_log=str(log)))
    link.open()
    try:
        assert link.info is not None and link.info.queue_capacity == pc_capacity()
        report = Wavemaker(link, RIG).run(p)
    finally:
        link.close()
    got = np.loadtxt(log, dtype=np.int64, ndmin=2)
    want, dirs = sg.expand(p.segments(), start_us=report.start_us)
    t, pos = p.step_times()
    assert got.shape[0] == report.executed_steps == p.total_steps
    assert np.array_equal(got[:, 0], want) and np.array_equal(got[:, 1], dirs)
    assert np.abs(got[:, 0] - report.start_us - t).max() <= sg.TOLERANCE_US
    assert np.array_equal(got[:, 2], pos)
