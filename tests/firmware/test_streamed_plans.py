"""Plans streamed to the Mega 2560 image under simavr by the host's own flow control
(:func:`tankside.drivers.streaming.stream_segments`, run in simulated time through :class:`avr_link.AvrLink`):
the rig's fastest plan, longer than the board's queue, with heartbeats, STATUS polls, a 100 fps camera trigger and
the LED clock; and plans at the corners of the rig's limits (the Wavemaker page's 100 mm/s, 8000 mm/s², 6 Hz,
±25 mm), each accepted by the host's checks and by the board and played with every step within 10 µs.

Field bug: the station's START after half a second of motion, then APPENDs back to back until the queue was full,
with the firmware decoding COBS and the CRC byte by byte, made steps 3-5 ms late at the 50 kHz peaks (the UART's
bytes took a fifth of the CPU the ramp filling needed).  Needs gcc-avr, avr-libc, simavr, libsimavr-dev
(docker/system-deps.sh); fails under CI=true without them.
"""

from __future__ import annotations

import itertools
import re
import struct

import numpy as np
import pytest
from avr_board import ELF, FIRMWARE, RUNNER, build_avr, build_runner, symbol_address
from avr_link import CYCLES_PER_US, AvrLink
from tankside.drivers import firmware_bench as fb
from tankside.drivers import protocol as p
from tankside.drivers.streaming import segment_ends_us, stream_segments
from tankside.pipeline.wavemaker import step_schedule as ss
from tankside.pipeline.wavemaker import waveforms as wf
from tankside.pipeline.wavemaker.plan_limits import check_plan
from tankside.pipeline.wavemaker.rig import WavemakerRig
from tankside.pipeline.wavemaker.step_segments import expand

QUEUE = 418  # the Mega's segment queue (HELLO's queue_capacity; hal_avr/Makefile)
# Each LED clock update comes at most this long after its millisecond of board time began (Timer5's interrupt:
# measured 13 µs at the 50 kHz peaks; the main loop's software switching it was up to 4.4 ms, 78 % of ms shown).
LED_LAG_US = 100


@pytest.fixture(scope="module")
def board() -> None:
    build_avr()
    build_runner()


def _stream(plan: ss.StepPlan, *, trigger_fps: int = 0, watch_leds: bool = False) -> dict:
    """ARM, (trigger with START), stream_segments as the station calls it, RUN_DONE; what the board did."""
    segs = plan.segments()
    bss_end = symbol_address("__bss_end") & 0xFFFF
    with AvrLink(RUNNER, ELF, watch_leds=watch_leds, bss_end=bss_end) as link:
        assert p.Status.unpack(link.request(p.Cmd.STATUS)).fault == p.Fault.NONE
        assert struct.unpack("<BBBHI", link.request(p.Cmd.HELLO))[3] == QUEUE
        link.request(p.Cmd.SET_CONFIG, p.pack_config(p.ConfigKey.WATCHDOG_MS, 250))  # as SerialLink.open
        link.request(p.Cmd.ARM)
        if trigger_fps:
            link.request(p.Cmd.TRIGGER, struct.pack("<IIBI", trigger_fps * 1000, 2000, 1, 0))
        link.start_heartbeat()
        starts: list[int] = []
        rep = stream_segments(
            link, segs, QUEUE, clock=link.clock, sleep=link.sleep, on_start=lambda us, _t: starts.append(us)
        )
        _cycle, ev = link.wait_event({p.Evt.RUN_DONE, p.Evt.FAULT}, timeout_s=plan.duration_us / 1e6 + 2)
        if trigger_fps:
            link.request(p.Cmd.STOP)  # the trigger train with it (the run is over)
        link.stop_heartbeat()
        link.sleep(0.005)
        seen = link.seen
        stack_peak = 0x2200 - bss_end - link.stack_free()  # bytes below RAMEND (0x21FF) ever used
    want, dirs = expand(segs, start_us=starts[0])
    out: dict = {"report": rep, "event": p.Evt(ev.type).name, "payload": ev.payload, "seen": seen, "want": want}
    out["start_us"] = starts[0]
    out["stack_peak"] = stack_peak
    if len(seen.steps) == want.size:
        late = np.asarray(fb.lateness_us([c for c, _ in seen.steps], [int(t) for t in want]))
        out.update(
            directions_right=[1 if d else -1 for _, d in seen.steps] == dirs.tolist(),
            worst_late_us=float(late.max()),
            steps_late=int((late > fb.LATE_LIMIT_US).sum()),
        )
    return out


def _without_dips(edges: list[tuple[int, int]], shorter_than: int) -> tuple[list[tuple[int, int]], int]:
    """Level changes without the dips: an edge and the one undoing it, both within ``shorter_than`` cycles of
    the edge before; and how many there were."""
    out: list[tuple[int, int]] = []
    dips, i = 0, 0
    while i < len(edges):
        c, lvl = edges[i]
        if out and i + 1 < len(edges) and c - out[-1][0] < shorter_than and edges[i + 1][0] - c < shorter_than:
            dips += 1
            i += 2
            continue
        out.append((c, lvl))
        i += 1
    return out, dips


def _fastest_plan(cycles: int) -> ss.StepPlan:
    plan = ss.plan(wf.regular(6.0, 2.65, cycles), WavemakerRig())  # 100 mm/s at 500 steps/mm: 50 kHz peaks
    assert round(1e6 / min(plan.interval_us)) == 50_000
    return plan


def test_the_100_mm_s_plan_streamed_by_the_host_keeps_every_step_trigger_edge_and_led_on_time(board: None) -> None:
    """6 Hz at 2.65 mm for 20 cycles (680 segments, the queue holds 418): START with the queue full, APPENDs as it
    frees during the 50 kHz peaks, HEARTBEAT every 50 ms, watchdog 250 ms, a 100 fps trigger started with the motion:
    every step and direction as planned, none more than 10 µs late, RUN_DONE with the count; trigger periods exact;
    the LED clock shows every millisecond of board time, each from at most LED_LAG_US after it began."""
    plan = _fastest_plan(20)
    segs = plan.segments()
    out = _stream(plan, trigger_fps=100, watch_leds=True)
    rep = out["report"]
    reserve_line = re.search(r"^STACK_RESERVE\s*\?=\s*(\d+)", (FIRMWARE / "hal_avr" / "Makefile").read_text(), re.M)
    assert reserve_line is not None
    reserve = int(reserve_line[1])
    print(f"\n100 mm/s streamed: {rep}, worst {out.get('worst_late_us')} µs, stack high-water {out['stack_peak']} B")
    # The stack's deepest run (measured 511 B; 519 B before the LED clock moved to Timer5: the Makefile's 310 B came
    # from runs without 50 kHz streaming).  128 B on top cover every interrupt frame nested at once, which a run
    # cannot be sure to hit: LED 20 + overflow 10 + trigger 10 + RX 8 (the handlers that let others in) + e-stop 29
    # (the deepest of those that do not) = 77 B, counted from the handlers' pushes and 3-byte return addresses.
    assert out["stack_peak"] + 128 <= reserve, (out["stack_peak"], reserve)
    assert out["event"] == "RUN_DONE" and struct.unpack("<IiQ", out["payload"])[0] == plan.total_steps
    assert len(out["seen"].steps) == plan.total_steps and out["directions_right"]
    # the queue was full at START (the old code: 0.5 s of motion), and most of the plan followed during the run
    assert rep.queued_at_start_s >= segment_ends_us(segs)[QUEUE - p.SEGMENTS_PER_APPEND - 1] / 1e6
    assert rep.appends > QUEUE // p.SEGMENTS_PER_APPEND + 5
    assert out["worst_late_us"] <= fb.LATE_LIMIT_US, (out["worst_late_us"], out["steps_late"])

    # camera trigger: 100 fps from START's time base, every rise 10 ms after the last and every fall 2 ms after its
    # rise (Timer1 compare hardware, both edges handed over ahead).  simavr 1.6 clears a "set on match" output at a
    # Timer1 overflow in every mode (the chip, and upstream simavr, only in PWM modes): a dip of a few µs when an
    # overflow falls between an edge and its interrupt.  Dips under 20 µs are counted, not taken as edges.
    edges, dips = _without_dips(out["seen"].trigger, 20 * CYCLES_PER_US)
    rises = [c for c, lvl in edges if lvl == 1]
    falls = [c for c, lvl in edges if lvl == 0 and c > rises[0]]
    assert len(rises) >= int(plan.duration_us / 10_000) - 1 and dips <= 2, (len(rises), dips)
    periods = [b - a for a, b in itertools.pairwise(rises)]
    assert all(abs(t - 10_000 * CYCLES_PER_US) <= 4 for t in periods), sorted(set(periods))[:5]
    widths = [f - r for r, f in zip(rises, falls, strict=False)]
    assert all(abs(w - 2_000 * CYCLES_PER_US) <= 4 for w in widths), sorted(set(widths))[:5]

    # LED clock: the last PORTC/PORTL write of each update; board µs = cycle / 16 - offset, from the first step.
    # Every millisecond of the run is shown, in order, each from at most LED_LAG_US after it began (never before:
    # a millisecond to come), so at every moment the LEDs show the current millisecond, or for those µs the one
    # before.  The LEDs are switched by Timer5's interrupt at each millisecond; the main loop, which at the 50 kHz
    # peaks spends ms on end refilling the step ring, switched them up to 4.4 ms late and skipped 22 % of them.
    offset_us = out["seen"].steps[0][0] / CYCLES_PER_US - float(out["want"][0])
    writes = out["seen"].leds
    updates = [w for w, nxt in itertools.pairwise(writes) if nxt[0] - w[0] > 100 * CYCLES_PER_US] + writes[-1:]
    during = [(c, m) for c, m in updates if out["seen"].steps[0][0] <= c <= out["seen"].steps[-1][0]]
    lags, shown_ms = [], []
    for c, mask in during:
        board_us = c / CYCLES_PER_US - offset_us
        assert (mask & 0x3FF) < 1000, mask
        shown = (mask & 0x3FF) + 1000 * (mask >> 10)  # ms of the board's minute-ish (s mod 64)
        lag_us = (board_us - 1000 * shown) % 64_000_000  # since the millisecond shown began
        assert lag_us <= LED_LAG_US, (c, mask, board_us, lag_us)
        lags.append(lag_us)
        shown_ms.append(shown)
    print(
        f"LED updates {len(during)}, ms shown {len(set(shown_ms))} of {plan.duration_us // 1000}, "
        f"lag max {max(lags):.1f} µs"
    )
    assert all((b - a) % 64_000 == 1 for a, b in itertools.pairwise(shown_ms)), "a millisecond skipped or repeated"
    assert len(shown_ms) >= plan.duration_us // 1000 - 1


def _series_plan(t_s: np.ndarray, x_mm: np.ndarray) -> ss.StepPlan:
    return ss.plan(wf.from_samples("csv", t_s, x_mm, {}), WavemakerRig())


def _moves(*moves: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """A series of half-cosine moves (to position mm, taking s) from 0 mm, sampled every ms: at rest between them."""
    ts, xs, t0, x0 = [np.zeros(1)], [np.zeros(1)], 0.0, 0.0
    for to_mm, dur_s in moves:
        u = np.arange(1, round(dur_s * 1000) + 1) / (dur_s * 1000)
        ts.append(t0 + u * dur_s)
        xs.append(x0 + (to_mm - x0) * (1 - np.cos(np.pi * u)) / 2)
        t0, x0 = t0 + dur_s, to_mm
    return np.concatenate(ts), np.concatenate(xs)


def _corner_plans() -> dict[str, ss.StepPlan]:
    rig = WavemakerRig()
    t = np.linspace(0.0, 0.48, 481)
    w = 2 * np.pi * 12.5  # 1.24 mm at 79 rad/s: 97 mm/s and 7 650 mm/s² (a series has no frequency limit)
    return {
        # 6 Hz at the speed limit (with a start ramp: the acceleration limit seen at 6 Hz)
        "6 Hz, 100 mm/s, ramped": ss.plan(wf.regular(6.0, 2.65, 6, ramp_cycles=1), rig),
        # the stroke's + end at the speed limit: 0 .. 24.9 mm at 1.27 Hz, 98 mm/s
        "+25 mm at 100 mm/s": ss.plan(wf.regular(1.27, 12.45, 1), rig),
        # the acceleration limit at the speed limit
        "8000 mm/s²": _series_plan(t, 1.24 * (1 - np.cos(w * t))),
        # the whole travel, - end to + end at 93 mm/s: 0 → -24.9 → +24.9 → 0 mm
        "±25 mm": _series_plan(*_moves((-24.9, 0.42), (24.9, 0.84), (0.0, 0.42))),
    }


def test_plans_at_the_rig_limits_are_accepted_and_played_by_the_mega(board: None) -> None:
    """Plans at the corners of the Wavemaker page's limits (100 mm/s, 8000 mm/s², 6 Hz, ±25 mm): the host's limit
    check passes them, the board accepts every APPEND (rate ceiling 50 kHz, travel ±12 500 steps) and plays every
    step within 10 µs, directions right, RUN_DONE with the count."""
    rig = WavemakerRig()
    for name, plan in _corner_plans().items():
        check_plan(plan, rig)
        out = _stream(plan)
        print(
            f"\n{name}: {plan.total_steps} steps, {len(plan.segments())} segments, peak "
            f"{1e6 / min(plan.interval_us):.0f} Hz, worst {out.get('worst_late_us')} µs, {out['report']}"
        )
        assert out["event"] == "RUN_DONE", (name, out["event"], out["payload"].hex())
        assert len(out["seen"].steps) == plan.total_steps and out["directions_right"], name
        assert out["worst_late_us"] <= fb.LATE_LIMIT_US, (name, out["worst_late_us"])
