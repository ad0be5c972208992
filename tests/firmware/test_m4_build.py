"""The rig firmware built for a Cortex-M4 (firmware/hal_m4, arm-none-eabi-gcc) fits the nRF52840 class, has its
vector table, and — run under QEMU's mps2-an386 machine — answers the shared protocol vectors on its UART, plays
a schedule on its step pin at the planned times (the pin log, stamped with the board clock) and reports its bench
figures.

Times are QEMU's instruction-counted board time (-icount shift=5, 32 ns an instruction), not wall-clock time:
QEMU is not cycle-accurate, so these check what the code does per instruction, not a real chip's timing.
Needs Debian's gcc-arm-none-eabi, libnewlib-arm-none-eabi, libstdc++-arm-none-eabi-newlib and qemu-system-arm
(docker/system-deps.sh); fails rather than skips without them when CI=true.
"""

from __future__ import annotations

import itertools
import json
import re
import socket
import struct
import subprocess
import time
from pathlib import Path

import pytest
from system_tools import require_tools
from tankside.drivers import firmware_bench as fb
from tankside.drivers import firmware_qemu as q
from tankside.drivers.errors import CommandRefused
from tankside.drivers.protocol import (
    PROTOCOL_VERSION,
    BadFrame,
    Cmd,
    ConfigKey,
    Evt,
    Fault,
    Frame,
    FrameReader,
    Result,
    encode_frame,
    pack_segments,
)
from tankside.drivers.serial_link import SerialLink

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"
VECTORS = json.loads((FIRMWARE / "vectors" / "frames.json").read_text())["vectors"]
INSTALL = "docker/system-deps.sh installs gcc-arm-none-eabi, newlib, libstdc++ headers and qemu-system-arm"


@pytest.fixture(scope="module")
def size_report() -> str:
    require_tools(*q.TOOLS, install=INSTALL)
    elf, out = q.build_m4_image()
    assert elf.exists()
    return out


def _make_var(name: str) -> int:
    text = (FIRMWARE / "hal_m4" / "Makefile").read_text()
    return int(re.search(rf"^{name}\s*\?=\s*(\d+)", text, re.M).group(1))  # type: ignore[union-attr]


def _symbols() -> dict[str, int]:
    out = subprocess.run(["arm-none-eabi-nm", str(q.ELF)], capture_output=True, text=True, check=True).stdout
    return {p[2]: int(p[0], 16) for p in (ln.split() for ln in out.splitlines()) if len(p) == 3}


def test_image_fits_the_nrf52840_with_stack_room(size_report: str) -> None:
    flash, ram = q.m4_size(q.ELF)
    assert 8192 < flash <= _make_var("FLASH_BYTES") == 1024 * 1024, f"flash {flash} bytes"
    assert ram + _make_var("STACK_RESERVE") <= _make_var("RAM_BYTES") == 256 * 1024, f"static RAM {ram} bytes"
    assert f"flash {flash} /" in size_report and f"static RAM {ram} /" in size_report


def test_build_refuses_an_image_that_does_not_fit(size_report: str) -> None:
    proc = subprocess.run(
        ["make", "-C", str(FIRMWARE / "hal_m4"), "size", "STACK_RESERVE=250000"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode != 0 and "leaves less than 250000 bytes for the stack" in proc.stdout


def test_vector_table_points_at_the_handlers(size_report: str, tmp_path: Path) -> None:
    """Word 0 = initial stack (top of the 256 KB RAM), 1 = Reset_Handler, 16 + n = external interrupt n
    (AN386: UART0 RX 0, Timer0 8, Timer1 9), Thumb bit set; the table sits at address 0 (QEMU boots from it)."""
    syms = _symbols()
    image = tmp_path / "flash.bin"
    subprocess.run(["arm-none-eabi-objcopy", "-O", "binary", str(q.ELF), str(image)], check=True)
    words = struct.unpack_from("<48I", image.read_bytes())
    assert syms["g_vectors"] == 0 and words[0] == 0x20000000 + 256 * 1024
    for index, name in ((1, "Reset_Handler"), (16, "UART0RX_IRQHandler"), (24, "TIMER0_IRQHandler")):
        assert words[index] == syms[name] | 1, name
    assert words[25] == syms["TIMER1_IRQHandler"] | 1


def _raw_session(board: q.QemuBoard, wires: list[bytes], settle_s: float = 0.5) -> list[Frame | BadFrame]:
    """Sends each wire frame on UART0 (the raw Unix socket) and returns every frame the board sent back."""
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.connect(board.port.removeprefix("unix:"))
    s.settimeout(0.2)
    reader, frames = FrameReader(), []

    def read_for(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                data = s.recv(4096)
            except TimeoutError:
                continue
            frames.extend(reader.feed(data))

    try:
        for w in wires:
            s.sendall(w)
            read_for(0.05)
        deadline = time.monotonic() + 60  # QEMU may run slower than real time on a loaded PC
        want = sum(1 for w in wires if w)  # every frame is answered (a response or a BAD_FRAME event)
        while len(frames) < want and time.monotonic() < deadline:
            read_for(0.1)
        read_for(settle_s)
    finally:
        s.close()
    return frames


def test_shared_vectors_hello_heartbeat_and_bad_frames(size_report: str) -> None:
    """The same vectors as the C++ host tests, the Python driver and the Mega image (firmware/vectors)."""
    sent = [v for v in VECTORS if v["kind"] == "frame" and v["name"] in ("HELLO", "HEARTBEAT seq 255")]
    bad = [v for v in VECTORS if v["kind"] == "bad"]
    assert len(sent) == 2 and bad
    status = encode_frame(Cmd.STATUS, 7)
    with q.QemuBoard() as board:
        frames = _raw_session(board, [bytes.fromhex(v["wire"]) for v in sent + bad] + [status])
    assert not any(isinstance(f, BadFrame) for f in frames), frames  # the board's own frames are all valid
    good = [f for f in frames if isinstance(f, Frame)]
    (hello,) = [f for f in good if f.type == Cmd.HELLO | 0x80 and f.seq == 1]
    res, proto, major, minor, capacity, scale = struct.unpack("<BBBBHI", hello.payload)
    assert (res, proto, scale) == (Result.OK, PROTOCOL_VERSION, 1000) and (major, minor) >= (2, 0)
    assert capacity == _make_var("QUEUE_CAPACITY")
    (hb,) = [f for f in good if f.type == Cmd.HEARTBEAT | 0x80 and f.seq == 255]
    assert hb.payload == bytes([Result.OK, 0, Fault.NONE])
    reports = [f for f in good if f.type == Evt.BAD_FRAME]
    assert [f.payload[0] for f in reports] == [int(v["error"]) for v in bad]
    assert [struct.unpack("<I", f.payload[1:])[0] for f in reports] == list(range(1, len(bad) + 1))
    (st,) = [f for f in good if f.type == Cmd.STATUS | 0x80 and f.seq == 7]
    assert st.payload[0] == Result.OK


def test_the_link_opens_it_on_a_pty_too(size_report: str) -> None:
    """``-serial pty``: SerialLink (pyserial) says HELLO on the pseudo-terminal as on a board's serial port."""
    with q.QemuBoard(pty=True) as board:
        assert board.port.startswith("/dev/pts/")
        link = SerialLink(board.port, timeout_s=30)
        try:
            info = link.open()
            assert info.protocol == PROTOCOL_VERSION and info.queue_capacity == _make_var("QUEUE_CAPACITY")
            # The port's measured ceiling (board.h, 100 kHz) caps MAX_STEP_RATE_HZ: a faster segment is refused.
            assert link.get_config(ConfigKey.BOARD_MAX_STEP_RATE_HZ) == _board_ceiling() == 100_000
            link.set_config(ConfigKey.MAX_STEP_RATE_HZ, 100_000)
            link.request(Cmd.ARM)
            with pytest.raises(CommandRefused) as refused:
                link.request(Cmd.APPEND, pack_segments([(10, 1, 9)]))  # 111 kHz
            assert refused.value.result == Result.RATE_LIMIT and link.status().queued == 0
            with pytest.raises(CommandRefused) as over:
                link.set_config(ConfigKey.MAX_STEP_RATE_HZ, 110_000)
            assert over.value.result == Result.RATE_LIMIT
        finally:
            link.close()


def test_the_probe_stream_runs_on_board_time(size_report: str) -> None:
    """PROBE_STREAM (the GenICam issue's probe sampling on board time) on the Cortex-M4 build through the driver's
    probe_stream: 0.3 s at 100 Hz, every sample 10 ms of board time after the last, from the time base the board
    answered, no frame lost; the stream stops when asked.  The MPS2 has no ADC: the port reads mid-scale (2048) on
    its one channel (m4_hal.cpp), which the counts show."""
    with q.QemuBoard() as board:
        link = SerialLink(board.port, timeout_s=30)
        try:
            link.open()
            times, counts = link.probe_stream(0.3, rate_hz=100, timeout_s=60)
            assert len(times) == 30 and counts.shape == (30, 1)
            assert all(round((b - a) * 1e6) == 10_000 for a, b in itertools.pairwise(times))
            assert set(counts[:, 0].tolist()) == {2048}
            with pytest.raises(CommandRefused) as refused:  # a channel the board does not have
                link.probe_stream(0.1, rate_hz=100, channels=(1,), timeout_s=60)
            assert refused.value.result == Result.BAD_VALUE
            assert link.status().fault == Fault.NONE
        finally:
            link.close()


def _board_ceiling() -> int:
    text = (FIRMWARE / "hal_m4" / "board.h").read_text()
    return int(re.search(r"kMaxStepRateHz = (\d+);", text).group(1))  # type: ignore[union-attr]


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


def test_a_schedule_plays_on_the_step_pin_at_its_planned_times(size_report: str) -> None:
    """Through the real SerialLink: ARM (ENABLE on in the pin log), APPEND, END, START; the pin log has every
    step with its direction, each within 10 µs of START's time base + its planned offset (board time), and
    RUN_DONE counts them; DISARM turns ENABLE off; the LED clock shows the board time throughout."""
    with q.QemuBoard() as board:
        link = SerialLink(board.port, timeout_s=30)
        try:
            link.open()
            link.request(Cmd.ARM)
            link.request(Cmd.APPEND, pack_segments(SEGMENTS))
            link.request(Cmd.END)
            start_us = struct.unpack("<Q", link.request(Cmd.START))[0]
            link.start_heartbeat()
            done = link.wait_event({Evt.RUN_DONE, Evt.FAULT}, timeout_s=120)
            link.request(Cmd.DISARM)
        finally:
            link.close()
        pins = board.close()
    assert done.type == Evt.RUN_DONE, done
    executed, position, last_us = struct.unpack("<IiQ", done.payload)
    plan = _plan_us(SEGMENTS)
    assert (executed, position, last_us) == (35, 15, start_us + plan[-1])
    steps = [e for e in pins if e.kind == "S"]
    assert len(steps) == len(plan) == 35
    assert [e.level for e in steps] == [1] * 20 + [0] * 10 + [1] * 5
    late = [e.us - (start_us + p) for e, p in zip(steps, plan, strict=True)]
    print(f"\n35 steps: {min(late):.2f} .. {max(late):.2f} µs late")
    assert all(0 <= x <= fb.LATE_LIMIT_US for x in late), late
    enable = [(e.tick, e.level) for e in pins if e.kind == "E"]
    assert [lv for _, lv in enable] == [1, 0]  # on by ARM, off by DISARM
    assert enable[0][0] < steps[0].tick and enable[1][0] > steps[-1].tick
    # LED binary clock (10 ms bits, 6 s bits): every change shows the board time it was made at, once a ms, each
    # within 10 µs of its millisecond's start (SysTick's interrupt, measured 0.9 µs; switched by the main loop
    # when due it was up to 45 µs late, 13 µs on average).
    leds = [e for e in pins if e.kind == "L"]
    assert len(leds) > 50
    assert all(e.value == (int(e.us // 1000) % 1000) | (int(e.us // 1_000_000) % 64) << 10 for e in leds)
    assert all(round((b.us - a.us) / 1000) == 1 for a, b in itertools.pairwise(leds))
    lags = [e.us - 1000 * (e.us // 1000) for e in leds]
    print(f"LED clock: {len(leds)} changes, {max(lags):.2f} µs after their millisecond began at most")
    assert max(lags) <= 10, max(lags)


def test_the_100_mm_s_plan_streams_and_plays_within_10_us(size_report: str) -> None:
    """6 Hz at 2.65 mm (100 mm/s at 500 steps/mm: 50 kHz at the peaks), fitted ramp segments streamed as the
    station does (SerialLink.play: preload, START, APPENDs as the queue frees, heartbeats), a 100 fps trigger with
    START: every step and direction as the board's own expansion, none more than 10 µs late, RUN_DONE counting them
    all; the LED clock and the trigger's edges on time through the peaks."""
    from tankside.pipeline.wavemaker import step_schedule as ss
    from tankside.pipeline.wavemaker import waveforms as wf
    from tankside.pipeline.wavemaker.rig import WavemakerRig

    plan = ss.plan(wf.regular(6.0, 2.65, 2), WavemakerRig())
    assert round(1e6 / min(plan.interval_us)) == 50_000
    elf, _ = q.build_m4_image()
    out = fb.m4_plan_run(elf, plan.segments(), trigger_fps=100)
    print(f"\n6 Hz / 2.65 mm on the M4: {out}")
    assert out["event"] == "RUN_DONE" and out["run_done_executed"] == plan.total_steps
    assert out["steps_played"] == out["steps_planned"] == plan.total_steps
    assert out["directions_right"] and 0 <= out["worst_late_us"] <= fb.LATE_LIMIT_US
    # the LED clock through the 50 kHz peaks: every millisecond, each within 10 µs of its start (SysTick); a 100 fps
    # trigger started with the motion: every period 10 ms and every width 2 ms within 10 µs (the dual timer's
    # interrupt: measured 2.9 µs, the step interrupt alone comes first; switched by the main loop: 50 and 60 µs off)
    assert out["led_every_ms"] and out["led_lag_max_us"] <= 10, out
    assert out["trigger_pulses"] >= plan.duration_us // 10_000 - 1, out
    assert out["trigger_period_err_max_us"] <= 10 and out["trigger_width_err_max_us"] <= 10, out


def test_bench_reports_the_m4_figures(size_report: str) -> None:
    """Two rates of the bench ramp (10 and 50 kHz): every step played within 10 µs, the report names QEMU's
    instruction clock and that it is not cycle-accurate, flash/RAM of the shipped image."""
    report = fb.bench("cortex-m4", rates_hz=(10_000.0, 50_000.0))
    print(f"\n{report.to_json()}")
    assert report.board == "cortex-m4" and report.max_step_rate_hz == 50_000.0
    assert [r.steps_played for r in report.rates] == [r.steps_planned for r in report.rates]
    assert all(r.worst_late_us <= fb.LATE_LIMIT_US and not r.problems for r in report.rates)
    assert 0 < report.mean_late_us <= report.worst_late_us <= fb.LATE_LIMIT_US
    assert (report.flash_bytes, report.ram_bytes) == q.m4_size(q.ELF)
    assert report.queue_capacity_segments == _make_var("QUEUE_CAPACITY") == 4096
    assert report.queue_seconds_at_max_rate == pytest.approx(4.0, abs=0.05)  # the whole 4 s fastest plan fits
    assert "NOT cycle-accurate" in report.note and "32 ns" in report.note
    assert json.loads(report.to_json())["board"] == "cortex-m4"
