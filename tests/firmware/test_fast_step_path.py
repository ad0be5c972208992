"""The Mega 2560's fast step path (firmware/hal_avr/stepper.cpp, ramp_fill.S, src/step_ring.h) under simavr:
the rig's fastest plan (6 Hz at 100 mm/s, 50 kHz) queued before START or streamed in APPENDs during the run, and
constant rates to 55.6 kHz with protocol traffic, play with every step within 10 µs of its time, trigger edges stay
timer-exact during fast motion, and the bench reports the figures.

The bench image has the board ceiling lifted (drivers/firmware_bench.py builds it); the shipped image's ceiling is
50 kHz (test_avr_build.py), the rig's 100 mm/s.  Needs gcc-avr, avr-libc, simavr, libsimavr-dev
(docker/system-deps.sh); fails under CI=true.
"""

from __future__ import annotations

import itertools
import struct

import pytest
from avr_board import CYCLES_PER_US, build_avr, build_runner
from tankside.drivers import firmware_bench as fb
from tankside.drivers.protocol import Cmd, ConfigKey, Evt, Result, pack_config, pack_segments


@pytest.fixture(scope="module")
def images() -> tuple:
    build_avr()
    build_runner()
    return fb.build_mega_images()


def test_the_100_mm_s_plan_plays_within_10_us(images: tuple) -> None:
    """6 Hz at 2.65 mm (the plunger's 100 mm/s at 500 steps/mm: 50 kHz at the peaks), fitted ramp segments
    queued before START: every step and direction as the board's own expansion, none more than 10 µs late."""
    from tankside.pipeline.wavemaker import step_schedule as ss
    from tankside.pipeline.wavemaker import waveforms as wf
    from tankside.pipeline.wavemaker.rig import WavemakerRig

    _shipped, bench_elf, runner = images
    plan = ss.plan(wf.regular(6.0, 2.65, 2), WavemakerRig())
    assert round(1e6 / min(plan.interval_us)) == 50_000
    out = fb.mega_plan_run(runner, bench_elf, plan.segments())
    print(
        f"\n6 Hz / 2.65 mm: {out['steps_played']} steps, worst {out.get('worst_late_us')} µs, "
        f"mean {out.get('mean_late_us')} µs"
    )
    assert set(out["appends"]) == {"OK"} and out["start"] == "OK" and not out["faults"]
    assert out["steps_played"] == out["steps_planned"] == plan.total_steps
    assert out["directions_right"] and out["worst_late_us"] <= fb.LATE_LIMIT_US


def test_the_100_mm_s_plan_streams_on_the_shipped_image_within_10_us(images: tuple) -> None:
    """The same plan, 4 cycles, on the shipped image (ceiling 50 kHz: accepted): 18 segments before START, the
    rest in 18-segment APPENDs every 90 ms during the run with a HEARTBEAT between (about the rate the plan uses
    segments, 208 a second: what the station sends once the queue is full), also at the fastest point (with the
    128-entry step ring this fell 3.5 ms behind): every step within 10 µs.  (APPENDs every 60 or 30 ms keep the
    UART busy and the byte handling starves the ramp filling at 50 kHz: 1.6 / 5 ms late; firmware/README.md.)"""
    from tankside.pipeline.wavemaker import step_schedule as ss
    from tankside.pipeline.wavemaker import waveforms as wf
    from tankside.pipeline.wavemaker.rig import WavemakerRig

    shipped, _bench_elf, runner = images
    plan = ss.plan(wf.regular(6.0, 2.65, 4), WavemakerRig())
    out = fb.mega_plan_run(runner, shipped, plan.segments(), preload=18, append_every_us=90_000)
    print(f"\nstreamed 6 Hz / 2.65 mm: worst {out.get('worst_late_us')} µs, mean {out.get('mean_late_us')} µs")
    assert len(out["appends"]) > 2 and set(out["appends"]) == {"OK"} and out["start"] == "OK" and not out["faults"]
    assert out["steps_played"] == out["steps_planned"] == plan.total_steps
    assert out["directions_right"] and out["worst_late_us"] <= fb.LATE_LIMIT_US


@pytest.mark.parametrize("interval_us", [25, 20, 18])
def test_constant_rates_to_55_khz_with_traffic(images: tuple, interval_us: int) -> None:
    """40, 50 and 55.6 kHz, back and forth, with a HEARTBEAT every 20 ms and an 18-segment APPEND checked while
    the first 18 segments play: every step played, none more than 10 µs late, no fault.  (With the former
    128-entry step ring 50 kHz fell 2.8 ms behind once heartbeats arrived during the run.)"""
    _shipped, bench_elf, runner = images
    r = fb.mega_rate_run(runner, bench_elf, interval_us)
    print(f"\n{r.rate_hz:.0f} Hz: worst {r.worst_late_us:.2f} µs, mean {r.mean_late_us:.3f} µs {r.problems}")
    assert r.steps_played == r.steps_planned and not r.problems
    assert r.worst_late_us <= fb.LATE_LIMIT_US


def test_trigger_edges_stay_exact_while_stepping_fast(images: tuple) -> None:
    """A 100 fps trigger train started with a 50 kHz run: the periods between rises are exact (Timer1 compare
    hardware, handed over by the main loop while the step ring is being filled) and the steps are on time."""
    _shipped, bench_elf, runner = images
    s = fb.AvrSession(runner, bench_elf)
    s.cmd(Cmd.SET_CONFIG, pack_config(ConfigKey.WATCHDOG_MS, 0))
    s.cmd(Cmd.SET_CONFIG, pack_config(ConfigKey.MAX_STEP_RATE_HZ, 200_000))
    s.cmd(Cmd.ARM)
    tr = s.cmd(Cmd.TRIGGER, struct.pack("<IIBI", 100_000, 2000, 1, 8), wait_us=50_000)  # with START
    s.cmd(Cmd.APPEND, pack_segments([(2000, 1, 20), (2000, 0, 20)]))
    s.cmd(Cmd.END)
    s.cmd(Cmd.START, wait_us=150_000)
    # the runner's trigger lines are not parsed by AvrSession: read them from a plain run
    import subprocess

    proc = subprocess.run(
        [str(runner), str(bench_elf)],
        input="\n".join([*s.lines, "quit"]) + "\n",
        capture_output=True,
        text=True,
        timeout=300,
    )
    rises = [int(ln.split()[1]) for ln in proc.stdout.splitlines() if ln.startswith("trig ") and ln.endswith(" 1")]
    steps = [int(ln.split()[1]) for ln in proc.stdout.splitlines() if ln.startswith("step ")]
    assert len(rises) == 8 and len(steps) == 4000
    # every rise after the first is switched by the Timer1 compare hardware; simavr reports a pin change when
    # the instruction running at that tick ends (1-5 cycles): within 4 cycles of 10 ms
    periods = [b - a for a, b in itertools.pairwise(rises[1:])]
    assert all(abs(p - 16_000_000 // 100) <= 4 for p in periods), periods
    late = fb.lateness_us(steps, [20 * (k + 1) for k in range(4000)])
    assert max(late) <= fb.LATE_LIMIT_US, max(late)
    assert tr


def test_bench_reports_the_mega_figures(images: tuple) -> None:
    """The bench's constant-rate ramp with traffic finds the ceiling at 58.8 kHz (whole-µs intervals 20 and 17
    pass, 16 falls behind; 55.6 kHz until the UART interrupts were cut to what they must do with interrupts off),
    with flash/RAM of the shipped image and the queue's seconds of the rig's fastest plan."""
    report = fb.bench("mega2560", rates_hz=(1e6 / 20, 1e6 / 17, 1e6 / 16))
    print("\n" + report.to_json())
    assert report.max_step_rate_hz == pytest.approx(1e6 / 17) and report.worst_late_us <= fb.LATE_LIMIT_US
    assert report.rates[0].worst_late_us <= fb.LATE_LIMIT_US  # 50 kHz
    assert report.rates[-1].worst_late_us > fb.LATE_LIMIT_US  # 62.5 kHz: the ramp does find a limit
    assert report.queue_capacity_segments == 418 and report.queue_seconds_at_max_rate >= 2.0
    assert report.flash_bytes and 4096 < report.flash_bytes < 253_952
    assert report.ram_bytes and report.ram_bytes + 768 <= 8192
    assert CYCLES_PER_US == 16 and Evt.FAULT and Result.OK == 0
