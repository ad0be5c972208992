"""The rig firmware built for the Arduino Mega 2560 (avr-gcc) fits the chip, has its interrupt
vectors, and — run under simavr — answers the real protocol and drives its pins as specified.

Needs Debian's gcc-avr, avr-libc, binutils-avr, simavr, libsimavr-dev and libelf-dev
(docker/system-deps.sh); fails rather than skips without them when CI=true.
"""

from __future__ import annotations

import itertools
import json
import re
import struct
import subprocess
from pathlib import Path

import pytest
from avr_board import BUILD, CYCLES_PER_US, ELF, FIRMWARE, AvrScript, build_avr, build_runner
from tankside.drivers.protocol import (
    PROTOCOL_VERSION,
    BadFrame,
    Cmd,
    ConfigKey,
    Evt,
    Fault,
    Result,
    Status,
    pack_config,
    pack_segments,
)

VECTORS = json.loads((FIRMWARE / "vectors" / "frames.json").read_text())["vectors"]
IOM2560 = Path("/usr/lib/avr/include/avr/iom2560.h")


@pytest.fixture(scope="module")
def size_report() -> str:
    return build_avr()


@pytest.fixture(scope="module")
def runner(size_report: str) -> Path:
    return build_runner()


def _make_var(name: str) -> int:
    text = (FIRMWARE / "hal_avr" / "Makefile").read_text()
    return int(re.search(rf"^{name}\s*\?=\s*(\d+)", text, re.M).group(1))  # type: ignore[union-attr]


def test_image_fits_flash_and_ram_with_stack_room(size_report: str) -> None:
    out = subprocess.run(["avr-size", "-A", str(ELF)], capture_output=True, text=True, check=True).stdout
    sizes = {p[0]: int(p[1]) for p in (ln.split() for ln in out.splitlines()) if len(p) >= 2 and p[1].isdigit()}
    flash = sizes[".text"] + sizes[".data"]
    ram = sizes[".data"] + sizes[".bss"]
    assert 4096 < flash <= _make_var("FLASH_BYTES"), f"flash {flash} bytes"
    assert ram + _make_var("STACK_RESERVE") <= _make_var("RAM_BYTES"), f"static RAM {ram} bytes"
    assert f"flash {flash} /" in size_report and f"static RAM {ram} /" in size_report
    hex_lines = (BUILD / "rig_mega2560.hex").read_text().split()
    data = 0
    for line in hex_lines:  # Intel HEX: every record's checksum is right, data bytes = flash image
        rec = bytes.fromhex(line[1:])
        assert line[0] == ":" and sum(rec) & 0xFF == 0, line
        data += rec[0] if rec[3] == 0 else 0
    assert hex_lines[-1] == ":00000001FF" and data == flash


def test_build_refuses_an_image_that_does_not_fit(size_report: str) -> None:
    proc = subprocess.run(
        ["make", "-C", str(FIRMWARE / "hal_avr"), "size", "STACK_RESERVE=7000"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode != 0 and "leaves less than 7000 bytes for the stack" in proc.stdout


def test_interrupt_vectors_are_linked(size_report: str) -> None:
    header = IOM2560.read_text()
    syms = subprocess.run(["avr-nm", str(ELF)], capture_output=True, text=True, check=True).stdout.split()
    for vect in (
        "TIMER1_COMPA_vect",
        "TIMER1_OVF_vect",
        "USART0_RX_vect",
        "USART0_UDRE_vect",
        "INT4_vect",
        "TIMER5_COMPA_vect",  # the LED clock
    ):
        num = re.search(rf"#define {vect}\s+_VECTOR\((\d+)\)", header).group(1)  # type: ignore[union-attr]
        assert f"__vector_{num}" in syms, f"{vect} (__vector_{num}) missing from the image"


def _boot(s: AvrScript) -> None:
    s.run(20_000)  # reset, .data/.bss init and stack painting take about 4 ms


def test_shared_vectors_hello_heartbeat_and_bad_frames(runner: Path) -> None:
    s = AvrScript()
    _boot(s)
    sent = [v for v in VECTORS if v["kind"] == "frame" and v["name"] in ("HELLO", "HEARTBEAT seq 255")]
    bad = [v for v in VECTORS if v["kind"] == "bad"]
    assert len(sent) == 2 and bad
    for v in sent + bad:
        wire = bytes.fromhex(v["wire"])
        s.send_wire(wire)
        s.run(20_000 + 100 * len(wire))  # 115200 baud: 87 µs a byte
    st = s.cmd(Cmd.STATUS, wait_us=100_000)
    run = s.execute()
    _, hello = run.response(0x01, Cmd.HELLO)
    res, proto, major, minor, capacity, scale = struct.unpack("<BBBBHI", hello.payload)
    assert (res, proto, scale) == (Result.OK, PROTOCOL_VERSION, 1000) and (major, minor) >= (2, 0)
    assert capacity == _make_var("QUEUE_CAPACITY")
    _, hb = run.response(0xFF, Cmd.HEARTBEAT)
    assert hb.payload == bytes([Result.OK, 0, Fault.NONE])
    reports = run.events(Evt.BAD_FRAME)
    assert [f.payload[0] for _, f in reports] == [int(v["error"]) for v in bad]
    assert [struct.unpack("<I", f.payload[1:])[0] for _, f in reports] == list(range(1, len(bad) + 1))
    status = Status.unpack(run.response(st, Cmd.STATUS)[1].payload[1:])
    assert status.bad_frames == len(bad) and status.executed_steps == 0 and not run.steps
    assert not any(isinstance(f, BadFrame) for _, f in run.frames)  # the board's own frames are all valid
    assert run.stack_free is not None and _stack_bytes() - run.stack_free + 256 <= _make_var("STACK_RESERVE"), (
        f"stack high-water leaves {run.stack_free} B"
    )


SEGMENTS = [(20, 1, 1000), (0, 1, 5000), (10, 0, 400), (5, 1, 2500)]


def _plan_us(segments: list[tuple[int, int, int]]) -> list[int]:
    t, out = 0, []
    for steps, _d, interval in segments:
        if steps == 0:
            t += interval
        for _ in range(steps):
            t += interval
            out.append(t)
    return out


def test_schedule_runs_on_the_step_pins_at_planned_times(runner: Path) -> None:
    s = AvrScript()
    _boot(s)
    s.cmd(Cmd.ARM)
    ap = s.cmd(Cmd.APPEND, pack_segments(SEGMENTS))
    s.cmd(Cmd.END)
    st = s.cmd(Cmd.START, wait_us=60_000)
    s.cmd(Cmd.DISARM)
    run = s.execute()
    assert run.response(ap, Cmd.APPEND)[1].payload[0] == Result.OK
    assert run.response(st, Cmd.START)[1].payload[0] == Result.OK
    plan = _plan_us(SEGMENTS)
    assert len(run.steps) == len(plan) == 35
    assert [d for _, d in run.steps] == [1] * 20 + [0] * 10 + [1] * 5
    ((_, done),) = run.events(Evt.RUN_DONE)
    executed, position = struct.unpack("<Ii", done.payload[:8])
    assert (executed, position) == (35, 15)
    # Step times relative to the first step: the ISR latency varies by tens of µs on the 16 MHz AVR.
    c0 = run.steps[0][0]
    err_us = [(c - c0) / CYCLES_PER_US - (p - plan[0]) for (c, _), p in zip(run.steps, plan, strict=True)]
    assert max(abs(e) for e in err_us) < 200, err_us
    levels = [lv for _, lv in run.enable]
    assert levels[-2:] == [0, 1]  # driver enabled by ARM, disabled by DISARM


def _cfg_value(run: object, seq: int) -> tuple[int, int]:
    payload = run.response(seq, Cmd.GET_CONFIG)[1].payload  # type: ignore[attr-defined]
    return payload[0], (struct.unpack("<i", payload[1:5])[0] if len(payload) == 5 else -1)


def test_the_board_reports_its_step_ceiling_and_keeps_up_at_it(runner: Path) -> None:
    """BOARD_MAX_STEP_RATE_HZ is 50 kHz on this port (the fast step path, hal_avr/board.h) and caps
    MAX_STEP_RATE_HZ; a 2 000-step schedule at the shortest interval it allows (20 µs) is stepped with every
    step within 10 µs of its time (simulated CPU cycles, not wall-clock time; the first port: 15 kHz, 300 µs;
    the 128-entry step ring: 37 kHz)."""
    s = AvrScript()
    _boot(s)
    ceiling = s.cmd(Cmd.GET_CONFIG, bytes([ConfigKey.BOARD_MAX_STEP_RATE_HZ]))
    default = s.cmd(Cmd.GET_CONFIG, bytes([ConfigKey.MAX_STEP_RATE_HZ]))
    over = s.cmd(Cmd.SET_CONFIG, pack_config(ConfigKey.MAX_STEP_RATE_HZ, 60_000))
    after = s.cmd(Cmd.GET_CONFIG, bytes([ConfigKey.MAX_STEP_RATE_HZ]))
    readonly = s.cmd(Cmd.SET_CONFIG, pack_config(ConfigKey.BOARD_MAX_STEP_RATE_HZ, 50_000))
    s.cmd(Cmd.ARM)
    fast = s.cmd(Cmd.APPEND, pack_segments([(10, 1, 19)]))  # 52.6 kHz: over the ceiling
    segments = [(500, 1, 20)] * 4
    ap = s.cmd(Cmd.APPEND, pack_segments(segments))
    s.cmd(Cmd.END)
    s.cmd(Cmd.START, wait_us=200_000)
    run = s.execute()
    assert _cfg_value(run, ceiling) == (Result.OK, 50_000)
    assert _cfg_value(run, default) == (Result.OK, 50_000)  # the protocol's 50 kHz default: the rig's 100 mm/s
    assert run.response(over, Cmd.SET_CONFIG)[1].payload[0] == Result.RATE_LIMIT
    assert _cfg_value(run, after) == (Result.OK, 50_000)
    assert run.response(readonly, Cmd.SET_CONFIG)[1].payload[0] == Result.BAD_VALUE
    assert run.response(fast, Cmd.APPEND)[1].payload[0] == Result.RATE_LIMIT
    assert run.response(ap, Cmd.APPEND)[1].payload[0] == Result.OK
    plan = _plan_us(segments)
    assert len(run.steps) == len(plan) == 2000
    c0 = run.steps[0][0]
    rel = [(c - c0) / CYCLES_PER_US - (p - plan[0]) for (c, _), p in zip(run.steps, plan, strict=True)]
    late = [e - min(rel) for e in rel]  # no step comes before its due time: the earliest one was on time
    print(f"\n2000 steps at 20 µs: worst {max(late):.2f} µs late, mean {sum(late) / len(late):.3f} µs")
    assert max(late) <= 10, max(late)


def test_estop_pin_cuts_the_driver_at_once_and_latches(runner: Path) -> None:
    s = AvrScript()
    _boot(s)
    s.cmd(Cmd.ARM)
    s.cmd(Cmd.APPEND, pack_segments([(1000, 1, 1000)]))
    s.cmd(Cmd.START, wait_us=30_000)
    s.mark("press")
    s.pin("E", 4, 1)  # NC contact opens
    s.run(5_000)
    arm = s.cmd(Cmd.ARM)
    s.pin("E", 4, 0)
    s.run(1_000)
    arm2 = s.cmd(Cmd.ARM)
    run = s.execute()
    press = run.marks["press"]
    cut = [c for c, lv in run.enable if lv == 1 and c >= press]
    assert cut and cut[0] - press < 20 * CYCLES_PER_US, "ENABLE not released within 20 µs of the e-stop"
    assert 20 <= len(run.steps) and all(c < press for c, _ in run.steps)
    ((_, fault),) = run.events(Evt.FAULT)
    assert fault.payload[0] == Fault.ESTOP
    assert run.response(arm, Cmd.ARM)[1].payload[0] == Result.ESTOP_ACTIVE
    assert run.response(arm2, Cmd.ARM)[1].payload[0] == Result.OK


def test_led_clock_is_switched_by_its_timer_every_millisecond(runner: Path) -> None:
    """The LED binary clock at rest, through a SET_CONFIG of its bit split and STATUS polls: an update (PORTC then
    PORTL) every 16 000 cycles, each showing the millisecond of board time it starts, none skipped, in the 10 / 6
    split and then in the 7 / 6 one from the millisecond after the change; STATUS's leds are the value shown."""
    s = AvrScript()
    s.watch_leds()
    _boot(s)
    st = s.cmd(Cmd.STATUS)
    s.mark("config")
    cfg = s.cmd(Cmd.SET_CONFIG, pack_config(ConfigKey.LED_MS_BITS, 7))
    st2 = s.cmd(Cmd.STATUS)
    run = s.execute()
    assert run.response(cfg, Cmd.SET_CONFIG)[1].payload[0] == Result.OK
    w = run.led_writes
    updates = [a for a, b in itertools.pairwise(w) if b[0] - a[0] > 100 * CYCLES_PER_US] + w[-1:]
    updates = updates[1:]  # the first: AvrHal::init's power-on 0, before the board clock starts
    assert len(updates) > 50
    # board ms of each update, counted from the first (10 / 6 split: ms within the second, seconds mod 64); each
    # a millisecond after the one before (k = its index: none skipped) and on the millisecond grid within 100 µs
    c_first, v_first = updates[0]
    ms_first = (v_first & 0x3FF) + 1000 * (v_first >> 10)
    ks = [round((c - c_first) / (1000 * CYCLES_PER_US)) for c, _ in updates]
    assert ks == list(range(len(updates))), "a millisecond skipped or repeated"
    offsets = [c - c_first - k * 1000 * CYCLES_PER_US for (c, _), k in zip(updates, ks, strict=True)]
    print(f"\nLED clock at rest: {len(updates)} updates, spread {(max(offsets) - min(offsets)) / CYCLES_PER_US} µs")
    assert max(offsets) - min(offsets) <= 100 * CYCLES_PER_US, offsets
    config_cycle, config_done = run.marks["config"], run.response(cfg, Cmd.SET_CONFIG)[0]
    for (c, v), k in zip(updates, ks, strict=True):
        if c < config_cycle:
            assert v == led_mask(ms_first + k, 10), (c, v)
        elif c > config_done:
            assert v == led_mask(ms_first + k, 7), (c, v)
    # updates come within µs of their millisecond's start: the first one's offset from the boot cycle is the
    # board clock's start plus the handler's latency; STATUS reads what is shown (now_us's ms, or the next)
    for seq, bits in ((st, 10), (st2, 7)):
        status = Status.unpack(run.response(seq, Cmd.STATUS)[1].payload[1:])
        ms_now = status.now_us // 1000
        assert status.leds in (led_mask(ms_now, bits), led_mask(ms_now + 1, bits)), (status.leds, status.now_us)


def led_mask(ms_total: int, ms_bits: int, s_bits: int = 6) -> int:
    """The LED clock's value for a board millisecond (firmware/PROTOCOL.md, "LED binary clock")."""
    return ((ms_total % 1000) & ((1 << ms_bits) - 1)) | ((ms_total // 1000) % (1 << s_bits)) << ms_bits


def test_camera_trigger_pulses_are_timer_exact(runner: Path) -> None:
    s = AvrScript()
    _boot(s)
    s.cmd(Cmd.ARM)
    tr = s.cmd(Cmd.TRIGGER, struct.pack("<IIBI", 100_000, 2000, 2, 5), wait_us=80_000)
    st = s.cmd(Cmd.STATUS)
    run = s.execute()
    res, psc, arr, _mhz, width_ticks = struct.unpack("<BHHII", run.response(tr, Cmd.TRIGGER)[1].payload)
    assert res == Result.OK
    period = (psc + 1) * (arr + 1)  # CPU cycles: TIMER_CLK_HZ is the 16 MHz CPU clock (eq. 2.12)
    width = (psc + 1) * width_ticks
    rises = [c for c, lv in run.trigger if lv == 1]
    falls = [c for c, lv in run.trigger if lv == 0][1:]  # the first is the power-on level
    assert len(rises) == len(falls) == 5
    assert Status.unpack(run.response(st, Cmd.STATUS)[1].payload[1:]).trigger_pulses == 5
    # Every edge after the first comes from the Timer1 compare-B hardware at the exact tick.
    # The first rise is set by software once the TRIGGER command has been handled (late).
    # simavr reports a timer's pin change when the instruction running at that tick ends (AVR instructions take
    # 1-5 cycles; a sleeping CPU is stepped 2 cycles at a time), so a reported edge can be a cycle or two off the
    # hardware's exact tick: seen 31 999, 32 000 and 32 001 for a 32 000 width as only the RAM layout changed, and
    # periods of 160 001 / 159 999 when the LED clock moved to Timer5 (the sleep's phase changed).  No error adds up.
    periods = [b - a for a, b in itertools.pairwise(rises[1:])]
    assert all(abs(t - period) <= 4 for t in periods) and abs(rises[4] - rises[1] - 3 * period) <= 4, periods
    widths = [f - r for r, f in zip(rises[1:], falls[1:], strict=True)]
    assert all(abs(w - width) <= 4 for w in widths), (widths, width)
    # the first pulse ends on time though it began late (within one 0.5 µs timer tick since the wake-up
    # margin of hal_avr/clock.cpp grew to 32 µs, which changed when the controller hands the edge over)
    assert abs(falls[0] - (rises[1] - period) - width) <= 8


@pytest.mark.parametrize("fps_millihz", [30_000, 29_970, 60_000, 59_940, 1_000])
def test_trigger_rate_search_answers_within_a_heartbeat(runner: Path, fps_millihz: int) -> None:
    """Rates that are not exactly reachable (30, 29.97, 60, 59.94 fps) and a slow one: TRIGGER is answered
    within 50 ms of simulated time (the first, brute-force search took 4.99 s at 30 fps on this core), with a
    period within ±1 CPU cycle of the ideal (the closest product of two 16-bit registers)."""
    s = AvrScript()
    _boot(s)
    s.mark("sent")
    tr = s.cmd(Cmd.TRIGGER, struct.pack("<IIBI", fps_millihz, 2000, 1, 0), wait_us=300_000)  # with the next START
    run = s.execute()
    cycle, frame = run.response(tr, Cmd.TRIGGER)
    res, psc, arr, mhz, _width = struct.unpack("<BHHII", frame.payload)
    assert res == Result.OK
    took_ms = (cycle - run.marks["sent"]) / CYCLES_PER_US / 1000
    print(f"\n{fps_millihz / 1000:g} fps: answered in {took_ms:.2f} ms, PSC {psc}, ARR {arr}, {mhz} mHz")
    assert took_ms < 50
    ideal = 16e6 * 1000 / fps_millihz
    assert abs((psc + 1) * (arr + 1) - ideal) <= 1.0


def test_ramp_segments_play_on_the_board_as_expanded(runner: Path) -> None:
    """A 2 Hz / 1.5 mm regular wave (9.4 kHz peak, under this board's ceiling) as protocol v2 ramp segments,
    played by the Mega image: every step and direction as the expansion says, each within the board's
    interrupt latency of its expanded time (64-bit fixed-point arithmetic on the 8-bit core)."""
    import numpy as np
    from tankside.drivers.protocol import SEGMENTS_PER_APPEND
    from tankside.pipeline.wavemaker import step_schedule as ss
    from tankside.pipeline.wavemaker import step_segments as sg
    from tankside.pipeline.wavemaker import waveforms as wf
    from tankside.pipeline.wavemaker.rig import WavemakerRig

    plan = ss.plan(wf.regular(2.0, 1.5, 1), WavemakerRig())
    segs = plan.segments()
    assert len(segs) <= _make_var("QUEUE_CAPACITY")
    s = AvrScript()
    _boot(s)
    s.cmd(Cmd.SET_CONFIG, pack_config(ConfigKey.WATCHDOG_MS, 0))
    s.cmd(Cmd.ARM)
    appends = [
        s.cmd(Cmd.APPEND, pack_segments(segs[i : i + SEGMENTS_PER_APPEND]))
        for i in range(0, len(segs), SEGMENTS_PER_APPEND)
    ]
    s.cmd(Cmd.END)
    st = s.cmd(Cmd.START, wait_us=plan.duration_us + 50_000)
    run = s.execute(timeout_s=120)
    assert all(run.response(a, Cmd.APPEND)[1].payload[0] == Result.OK for a in appends)
    _, start = run.response(st, Cmd.START)
    start_us = struct.unpack("<Q", start.payload[1:9])[0]
    want, dirs = sg.expand(segs, start_us=start_us)
    assert len(run.steps) == want.size == plan.total_steps
    assert [1 if d else -1 for _, d in run.steps] == dirs.tolist()
    got_us = np.array([c for c, _ in run.steps]) / CYCLES_PER_US
    rel = got_us - got_us[0] - (want - want[0])
    late = rel - rel.min()  # no step comes before its due time: the earliest one was on time
    print(
        f"\n{len(segs)} segments, {want.size} steps: lateness vs the expansion median {np.median(late):.1f}, "
        f"max {late.max():.1f} µs"
    )
    # Interrupt latency and ramp arithmetic: 0.3 ms median, 0.7 ms worst measured; a missed wake-up (the
    # race fixed in hal_avr/clock.cpp) was a whole timer period, 32.8 ms.
    assert late.max() < 1500 and np.median(late) < 600
    assert run.stack_free is not None and _stack_bytes() - run.stack_free + 256 <= _make_var("STACK_RESERVE"), (
        f"stack high-water leaves {run.stack_free} B"
    )


def _stack_bytes() -> int:
    """Bytes between the end of static RAM (__bss_end) and the top of the ATmega2560's SRAM (RAMEND 0x21FF)."""
    from avr_board import symbol_address

    return 0x2200 - (symbol_address("__bss_end") & 0xFFFF)


def test_stack_high_water_is_inside_the_reserve(runner: Path) -> None:
    """The stack is painted at reset (main.cpp, .init3) and the untouched paint read after a session with
    every deep path: bad frames, HELLO/STATUS/config, a camera trigger train, a ramp schedule with STATUS and
    HEARTBEAT during the run, and a probe calibration whose 50-sample CAL_SAMPLES events are the largest
    frames the board sends.  The peak must stay inside STACK_RESERVE (the build's guarantee) with 256 B
    to spare for the interrupt nesting a simulation does not hit (each nested ISR frame is < 40 B)."""
    from tankside.drivers.protocol import SEGMENTS_PER_APPEND
    from tankside.pipeline.wavemaker import step_schedule as ss
    from tankside.pipeline.wavemaker import waveforms as wf
    from tankside.pipeline.wavemaker.rig import WavemakerRig

    segs = ss.plan(wf.regular(2.0, 1.5, 1), WavemakerRig()).segments()
    s = AvrScript()
    _boot(s)
    for v in [v for v in VECTORS if v["kind"] == "bad"]:
        s.send_wire(bytes.fromhex(v["wire"]))
        s.run(30_000)
    s.cmd(Cmd.HELLO)
    s.cmd(Cmd.STATUS)
    s.cmd(Cmd.GET_CONFIG, bytes([ConfigKey.BOARD_MAX_STEP_RATE_HZ]))
    s.cmd(Cmd.SET_CONFIG, pack_config(ConfigKey.WATCHDOG_MS, 0))
    s.cmd(Cmd.ARM)
    s.cmd(Cmd.TRIGGER, struct.pack("<IIBI", 100_000, 2000, 2, 20), wait_us=50_000)
    appends = [
        s.cmd(Cmd.APPEND, pack_segments(segs[i : i + SEGMENTS_PER_APPEND]))
        for i in range(0, len(segs), SEGMENTS_PER_APPEND)
    ]
    s.cmd(Cmd.END)
    s.cmd(Cmd.START, wait_us=5_000)
    for _ in range(20):  # traffic while the ramp plays
        s.cmd(Cmd.STATUS, wait_us=20_000)
        s.cmd(Cmd.HEARTBEAT, wait_us=20_000)
    s.run(200_000)
    for key, value in (
        (ConfigKey.CAL_STEP_UM, 100),
        (ConfigKey.CAL_N_UP, 1),
        (ConfigKey.CAL_N_DOWN, 1),
        (ConfigKey.CAL_N_UP2, 0),
        (ConfigKey.CAL_MOVE_MS, 50),
        (ConfigKey.CAL_DWELL_MS, 1000),
        (ConfigKey.CAL_SAMPLE_HZ, 50),
    ):
        s.cmd(Cmd.SET_CONFIG, pack_config(key, value))
    cal = s.cmd(Cmd.CAL_START, wait_us=3_400_000)
    run = s.execute(timeout_s=120)
    assert all(run.response(a, Cmd.APPEND)[1].payload[0] == Result.OK for a in appends)
    assert len(run.events(Evt.RUN_DONE)) == 1
    assert run.response(cal, Cmd.CAL_START)[1].payload[0] == Result.OK
    samples = run.events(Evt.CAL_SAMPLES)
    assert len(samples) == 3 and all(len(f.payload) == 8 + 4 * 50 for _, f in samples)
    assert len(run.events(Evt.CAL_DONE)) == 1
    assert run.stack_free is not None
    peak = _stack_bytes() - run.stack_free
    reserve = _make_var("STACK_RESERVE")
    print(
        f"\nstack high-water {peak} B of {_stack_bytes()} B between .bss and RAMEND "
        f"({run.stack_free} B never touched); STACK_RESERVE {reserve} B"
    )
    assert peak + 256 <= reserve, (peak, reserve)


def test_a_full_queue_is_accepted_and_played(runner: Path) -> None:
    """QUEUE_CAPACITY segments fit the board's RAM: APPENDs fill the queue to exactly that (the next is
    QUEUE_FULL, nothing queued from it), STATUS says so, and the whole queue plays step for step while the
    stack stays inside its reserve."""
    from tankside.drivers.protocol import SEGMENTS_PER_APPEND

    cap = _make_var("QUEUE_CAPACITY")
    segs = [(1, i % 2, 150 + (i % 7)) for i in range(cap)]  # alternating direction: stays in travel
    s = AvrScript()
    _boot(s)
    s.cmd(Cmd.SET_CONFIG, pack_config(ConfigKey.WATCHDOG_MS, 0))
    s.cmd(Cmd.ARM)
    # simavr's UART takes ~45 ms of simulated time for a full APPEND frame (it ignores U2X: half the baud)
    appends = [
        s.cmd(Cmd.APPEND, pack_segments(segs[i : i + SEGMENTS_PER_APPEND]), wait_us=60_000)
        for i in range(0, cap, SEGMENTS_PER_APPEND)
    ]
    over = s.cmd(Cmd.APPEND, pack_segments([(1, 1, 200)]))
    full = s.cmd(Cmd.STATUS)
    s.cmd(Cmd.END)
    s.cmd(Cmd.START, wait_us=sum(i for _, _, i in segs) + 50_000)
    run = s.execute(timeout_s=120)
    assert all(run.response(a, Cmd.APPEND)[1].payload[0] == Result.OK for a in appends)
    res = run.response(over, Cmd.APPEND)[1].payload
    assert res[0] == Result.QUEUE_FULL and struct.unpack("<H", res[1:3])[0] == 0
    status = Status.unpack(run.response(full, Cmd.STATUS)[1].payload[1:])
    assert (status.queued, status.queue_free) == (cap, 0)
    assert [d for _, d in run.steps] == [d for _, d, _ in segs]
    ((_, done),) = run.events(Evt.RUN_DONE)
    assert struct.unpack("<I", done.payload[:4])[0] == cap
    assert run.stack_free is not None and _stack_bytes() - run.stack_free + 256 <= _make_var("STACK_RESERVE")


@pytest.mark.parametrize("interval_us", [200, 67])
def test_heartbeats_are_answered_while_stepping_continuously(runner: Path, interval_us: int) -> None:
    """At 5 kHz and at the board's 15 kHz ceiling the controller has no time to sleep between steps; its loop
    read received bytes only when entered, so a frame sent during the motion waited for the motion to end (a
    HEARTBEAT sent 30 ms into a 5 kHz run was answered after the run, 200 ms later: with the default 250 ms
    watchdog a longer run faulted WATCHDOG).  Now the host's heartbeats every 50 ms keep a 0.6 s run alive
    with the watchdog on, each answered within 30 ms (simavr's UART takes ~2 ms for a short frame)."""
    steps = 600_000 // interval_us
    s = AvrScript()
    _boot(s)
    s.cmd(Cmd.ARM)
    s.cmd(Cmd.APPEND, pack_segments([(steps // 2, 1, interval_us), (steps - steps // 2, 0, interval_us)]))
    s.cmd(Cmd.END)
    s.cmd(Cmd.START, wait_us=0)
    beats = []
    for i in range(14):
        s.mark(f"hb{i}")
        beats.append(s.cmd(Cmd.HEARTBEAT, wait_us=50_000))
    s.run(50_000)
    run = s.execute(timeout_s=120)
    assert not run.events(Evt.FAULT), run.events(Evt.FAULT)
    ((_, done),) = run.events(Evt.RUN_DONE)
    assert struct.unpack("<I", done.payload[:4])[0] == steps == len(run.steps)
    waits_ms = [
        (run.response(seq, Cmd.HEARTBEAT)[0] - run.marks[f"hb{i}"]) / CYCLES_PER_US / 1000
        for i, seq in enumerate(beats)
    ]
    print(f"\n{1e6 / interval_us:.0f} Hz: heartbeats answered after {min(waits_ms):.1f}..{max(waits_ms):.1f} ms")
    assert max(waits_ms) < 30, waits_ms


@pytest.mark.parametrize("interval_us", [350, 800])
def test_no_step_falls_a_timer_period_behind(runner: Path, interval_us: int) -> None:
    """Runs spanning many Timer1 periods (32.8 ms) with a heartbeat during them: no step is a whole period late.
    simavr clears every Timer1 flag on a TIFR1 write, so an overflow pending when a compare flag was cleared
    was lost and the board clock fell 32.8 ms behind (800 µs lost one on the first port, 350 µs once frames were
    read on every pass of the loop; hal_avr/clock.cpp clear_flags)."""
    import numpy as np

    s = AvrScript()
    _boot(s)
    s.cmd(Cmd.SET_CONFIG, pack_config(ConfigKey.WATCHDOG_MS, 0))
    s.cmd(Cmd.ARM)
    s.cmd(Cmd.APPEND, pack_segments([(800, 1, interval_us)]))
    s.cmd(Cmd.END)
    s.cmd(Cmd.START, wait_us=30_000)
    s.cmd(Cmd.HEARTBEAT, wait_us=20_000)
    s.run(interval_us * 800)
    run = s.execute(timeout_s=120)
    c = np.array([c for c, _ in run.steps]) / CYCLES_PER_US
    assert c.size == 800
    rel = (c - c[0]) - interval_us * np.arange(c.size)
    late = rel - rel.min()
    print(f"\n800 steps {interval_us} µs apart: worst {late.max():.0f} µs late")
    assert late.max() < 1000
