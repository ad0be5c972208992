"""How fast a rig-controller build steps: ``tankside firmware bench --board mega2560|pc|cortex-m4``.

The Mega 2560 image runs under simavr (``firmware/hal_avr/simavr/rig_avr_sim``, simulated CPU cycles, so the
figures do not depend on this PC's load).  A ramp of constant step rates is played, each run with protocol
traffic during it (a HEARTBEAT every 20 ms and an 18-segment APPEND checked while the steps play, the longest
thing the main loop does), and every step's rising edge is compared with its planned time.

Lateness of a step = (edge time − first edge time) − (planned time − first planned time), minus the smallest
such value of the run: the constant interrupt latency (the STEP edge comes ~10 CPU cycles, 0.6 µs, after the
Timer4 match: vector, jump, ``sbi``) is left out; what remains is what the main loop, other interrupts and
the step ring add.  ``max_step_rate_hz`` is the highest rate of the ramp at which every step was played and
none was more than :data:`LATE_LIMIT_US` late.

The bench image is built with the board ceiling lifted (``BOARD_MAX_STEP_RATE_HZ=200000``, in
``firmware/build/avr-bench``); flash and RAM are those of the shipped image (``firmware/build/avr``).
The PC build steps in simulated time, exactly when due (lateness 0 by construction): it has no ceiling.

The Cortex-M4 image runs under QEMU (``mps2-an386``, :mod:`~tankside.drivers.firmware_qemu`), driven through
the real :class:`~tankside.drivers.serial_link.SerialLink` on its UART: the same back-and-forth runs, each with
HEARTBEATs every 20 ms of wall time and an 18-segment APPEND checked while the steps play; every step's time is
the board clock read in the step interrupt right after the STEP pin write (the pin log).  Its lateness is
absolute: step time − (START's time base + planned offset), constant interrupt latency included.  QEMU is not
cycle-accurate: its clock counts instructions (``-icount shift=5``, 32 ns each), so the figures measure the
code's instruction cost at that assumed rate, not a real nRF52840's timing.
"""

from __future__ import annotations

import itertools
import json
import re
import struct
import subprocess
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from . import firmware_qemu as qemu
from .errors import DriverError
from .protocol import Cmd, ConfigKey, Evt, Frame, FrameReader, Result, encode_frame, pack_config, pack_segments

if TYPE_CHECKING:
    from .serial_link import SerialLink

FIRMWARE = Path(__file__).resolve().parents[1] / "firmware"
LATE_LIMIT_US = 10.0
F_CPU = 16_000_000
CYCLES_PER_US = F_CPU // 1_000_000
# Whole-µs step intervals: 10 kHz .. 71 kHz, finer around the Mega's ceiling.
DEFAULT_RATES_HZ = tuple(1e6 / i for i in (100, 50, 33, 25, 22, 20, 19, 18, 17, 16, 14))
# The Cortex-M4 goes on past the rig's 50 kHz, to its own limit: 10 .. 167 kHz.
M4_RATES_HZ = tuple(1e6 / i for i in (100, 50, 25, 20, 16, 12, 10, 8, 7, 6))
BOARDS = ("mega2560", "pc", "cortex-m4")


class BenchError(DriverError):
    """A bench that cannot run (tool missing, build failed, board not ported)."""


@dataclass
class RateResult:
    rate_hz: float
    interval_us: int
    steps_planned: int
    steps_played: int
    worst_late_us: float
    mean_late_us: float
    problems: str = ""  # commands refused, faults (a run that faulted does not count)


@dataclass
class BenchReport:
    board: str
    max_step_rate_hz: float
    worst_late_us: float
    mean_late_us: float
    queue_capacity_segments: int
    queue_seconds_at_max_rate: float
    flash_bytes: int | None
    ram_bytes: int | None
    rates: list[RateResult]
    note: str

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=1)


def _make(*args: str, timeout: float = 300) -> str:
    proc = subprocess.run(["make", *args], capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise BenchError(f"make {' '.join(args)} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    return proc.stdout


def avr_size(elf: Path) -> tuple[int, int]:
    """(flash bytes = .text + .data, static RAM bytes = .data + .bss) of an AVR image."""
    out = subprocess.run(["avr-size", "-A", str(elf)], capture_output=True, text=True, check=True).stdout
    sizes = {p[0]: int(p[1]) for p in (ln.split() for ln in out.splitlines()) if len(p) >= 2 and p[1].isdigit()}
    return sizes[".text"] + sizes[".data"], sizes[".data"] + sizes[".bss"]


def build_mega_images() -> tuple[Path, Path, Path]:
    """(shipped image, bench image with the ceiling lifted, simavr runner)."""
    _make("-C", str(FIRMWARE), "avr")
    _make("-C", str(FIRMWARE / "hal_avr"), "BUILD=../build/avr-bench", "BOARD_MAX_STEP_RATE_HZ=200000")
    _make("-C", str(FIRMWARE), "avr-sim", timeout=120)
    build = FIRMWARE / "build"
    return build / "avr" / "rig_mega2560.elf", build / "avr-bench" / "rig_mega2560.elf", build / "avr" / "rig_avr_sim"


class AvrSession:
    """A script for the simavr runner and what the board did (steps as (cycle, dir), frames)."""

    def __init__(self, runner: Path, elf: Path) -> None:
        self.runner, self.elf = runner, elf
        self.lines: list[str] = ["run 20000"]  # reset, .data/.bss and stack paint: ~4 ms
        self.seq = 0

    def cmd(self, cmd: int, payload: bytes = b"", wait_us: int = 20_000) -> int:
        self.seq = (self.seq + 1) & 0xFF
        self.lines.append("send " + encode_frame(cmd, self.seq, payload).hex())
        self.lines.append(f"run {int(wait_us)}")
        return self.seq

    def run(self, us: int) -> None:
        self.lines.append(f"run {int(us)}")

    def execute(self, timeout_s: float = 600) -> tuple[list[tuple[int, int]], list[tuple[int, Frame]]]:
        proc = subprocess.run(
            [str(self.runner), str(self.elf)],
            input="\n".join([*self.lines, "quit"]) + "\n",
            capture_output=True,
            text=True,
            timeout=timeout_s,
        )
        if proc.returncode != 0:
            raise BenchError(f"rig_avr_sim failed ({proc.returncode}): {proc.stderr[-500:]}")
        steps: list[tuple[int, int]] = []
        frames: list[tuple[int, Frame]] = []
        reader = FrameReader()
        for line in proc.stdout.splitlines():
            kind, *rest = line.split()
            if kind == "step":
                steps.append((int(rest[0]), int(rest[1])))
            elif kind == "frame":
                frames += [(int(rest[0]), f) for f in reader.feed(bytes.fromhex(rest[1])) if isinstance(f, Frame)]
        return steps, frames


def _response(frames: list[tuple[int, Frame]], seq: int, cmd: int) -> Frame:
    for _, f in frames:
        if f.type == cmd | 0x80 and f.seq == seq:
            return f
    raise BenchError(f"no response to command 0x{cmd:02x} seq {seq}")


def lateness_us(edge_cycles: list[int], planned_us: list[int]) -> list[float]:
    """Each step's lateness (µs) against its planned time, the run's earliest step taken as on time."""
    c0, p0 = edge_cycles[0], planned_us[0]
    rel = [(c - c0) / CYCLES_PER_US - (p - p0) for c, p in zip(edge_cycles, planned_us, strict=True)]
    low = min(rel)
    return [r - low for r in rel]


def mega_rate_run(runner: Path, elf: Path, interval_us: int, duration_us: int = 150_000) -> RateResult:
    """Constant-rate run on the Mega image: steps ``interval_us`` apart, back and forth (36 segments), with
    heartbeats and a second APPEND of 18 segments arriving while the first 18 play."""
    n = max(duration_us // interval_us // 36, 1)
    segs = [(n, i % 2, interval_us) for i in range(36)]
    s = AvrSession(runner, elf)
    s.cmd(Cmd.SET_CONFIG, pack_config(ConfigKey.WATCHDOG_MS, 0))
    s.cmd(Cmd.SET_CONFIG, pack_config(ConfigKey.MAX_STEP_RATE_HZ, 200_000))
    s.cmd(Cmd.ARM)
    first = s.cmd(Cmd.APPEND, pack_segments(segs[:18]), wait_us=60_000)
    st = s.cmd(Cmd.START, wait_us=5_000)
    second = s.cmd(Cmd.APPEND, pack_segments(segs[18:]), wait_us=5_000)
    s.cmd(Cmd.END, wait_us=5_000)
    for _ in range(duration_us // 20_000 + 2):
        s.cmd(Cmd.HEARTBEAT, wait_us=20_000)
    steps, frames = s.execute()
    problems = [
        f"{Cmd(cmd).name} {Result(_response(frames, seq, cmd).payload[0]).name}"
        for seq, cmd in ((first, Cmd.APPEND), (st, Cmd.START), (second, Cmd.APPEND))
        if _response(frames, seq, cmd).payload[0] != Result.OK
    ]
    problems += [f"FAULT {f.payload[0]}" for _, f in frames if f.type == Evt.FAULT]
    planned = [interval_us * (k + 1) for k in range(36 * n)]
    played = len(steps)
    late = lateness_us([c for c, _ in steps], planned[:played]) if played else [float("inf")]
    if played != len(planned):  # a step missing counts as infinitely late
        late.append(float("inf"))
    return RateResult(
        1e6 / interval_us,
        interval_us,
        len(planned),
        played,
        max(late),
        sum(x for x in late if x != float("inf")) / max(played, 1),
        "; ".join(problems),
    )


def mega_plan_run(
    runner: Path,
    elf: Path,
    segments: list,
    timeout_s: float = 600,
    preload: int | None = None,
    append_every_us: int = 30_000,
) -> dict:
    """Plays ``segments`` (protocol v2, from ``StepPlan.segments()``) on the Mega image; returns every APPEND's
    result, steps planned/played, directions right, and the lateness against the board's own expansion
    (:func:`~tankside.pipeline.wavemaker.step_segments.expand`).  All segments are queued before START, or
    only the first ``preload`` and the rest streamed during the run (an APPEND every ``append_every_us``, a
    HEARTBEAT between), as the station does."""
    from tankside.pipeline.wavemaker.step_segments import expand

    from .protocol import SEGMENTS_PER_APPEND

    first = len(segments) if preload is None else preload
    s = AvrSession(runner, elf)
    s.cmd(Cmd.SET_CONFIG, pack_config(ConfigKey.WATCHDOG_MS, 0))
    s.cmd(Cmd.ARM)
    appends = [
        s.cmd(Cmd.APPEND, pack_segments(segments[i : min(i + SEGMENTS_PER_APPEND, first)]), wait_us=50_000)
        for i in range(0, first, SEGMENTS_PER_APPEND)
    ]
    if first == len(segments):
        s.cmd(Cmd.END)
    want, dirs = expand(segments, start_us=0)
    st = s.cmd(Cmd.START, wait_us=5_000)
    elapsed = 5_000
    for i in range(first, len(segments), SEGMENTS_PER_APPEND):
        appends.append(
            s.cmd(Cmd.APPEND, pack_segments(segments[i : i + SEGMENTS_PER_APPEND]), wait_us=append_every_us // 2)
        )
        s.cmd(Cmd.HEARTBEAT, wait_us=append_every_us - append_every_us // 2)
        elapsed += append_every_us
    if first < len(segments):
        s.cmd(Cmd.END, wait_us=0)
    s.run(max(int(want[-1]) - elapsed, 0) + 500_000 if len(want) else 50_000)
    steps, frames = s.execute(timeout_s)
    results = [Result(_response(frames, a, Cmd.APPEND).payload[0]).name for a in appends]
    start = _response(frames, st, Cmd.START).payload
    out: dict = {
        "appends": results,
        "start": Result(start[0]).name,
        "steps_planned": int(want.size),
        "steps_played": len(steps),
        "faults": [f.payload.hex() for _, f in frames if f.type == Evt.FAULT],
        "run_done": [f.payload.hex() for _, f in frames if f.type == Evt.RUN_DONE],
    }
    if steps and len(steps) == want.size:
        late = lateness_us([c for c, _ in steps], [int(t) for t in want])
        out.update(
            directions_right=[1 if d else -1 for _, d in steps] == dirs.tolist(),
            worst_late_us=max(late),
            mean_late_us=sum(late) / len(late),
        )
    return out


def _m4_link(board: qemu.QemuBoard) -> SerialLink:
    from .serial_link import SerialLink

    # Generous timeouts: QEMU's clock counts instructions, and on a loaded PC the board runs slower than real time.
    link = SerialLink(board.port, heartbeat_s=0.02, timeout_s=30)
    link.open()
    return link


def m4_rate_run(elf: Path, interval_us: int, duration_us: int = 150_000) -> RateResult:
    """Constant-rate run on the Cortex-M4 image under QEMU: steps ``interval_us`` apart, back and forth (54
    segments: 36 queued before START, 18 appended while they play), with HEARTBEATs every 20 ms of wall time."""
    from .errors import BoardFault, CommandRefused

    n = max(duration_us // interval_us // 54, 1)
    segs = [(n, i % 2, interval_us) for i in range(54)]
    problems: list[str] = []
    start_us = 0
    with qemu.QemuBoard(elf) as board:
        link = _m4_link(board)
        try:
            link.set_config(ConfigKey.WATCHDOG_MS, 0)  # traffic without the watchdog: the host may be starved
            link.set_config(ConfigKey.MAX_STEP_RATE_HZ, 200_000)
            link.request(Cmd.ARM)
            link.request(Cmd.APPEND, pack_segments(segs[:18]))
            link.request(Cmd.APPEND, pack_segments(segs[18:36]))
            link.start_heartbeat()
            start_us = int.from_bytes(link.request(Cmd.START)[:8], "little")
            link.request(Cmd.APPEND, pack_segments(segs[36:]))
            link.request(Cmd.END)
            ev = link.wait_event({Evt.RUN_DONE, Evt.FAULT}, timeout_s=120)
            if ev.type == Evt.FAULT:
                problems.append(f"FAULT {ev.payload[0]}")
        except (CommandRefused, BoardFault) as exc:
            problems.append(str(exc))
        finally:
            link.close()
        steps = [e for e in board.close() if e.kind == "S"]
    planned = [start_us + interval_us * (k + 1) for k in range(54 * n)]
    late = [e.us - t for e, t in zip(steps, planned, strict=False)] or [float("inf")]
    if len(steps) != len(planned) or [e.level for e in steps] != [i % 2 for i in range(54) for _ in range(n)]:
        late.append(float("inf"))  # a step missing (or the wrong way) counts as infinitely late
    played = [x for x in late if x != float("inf")]
    return RateResult(
        1e6 / interval_us,
        interval_us,
        len(planned),
        len(steps),
        max(late),
        sum(played) / max(len(played), 1),
        "; ".join(problems),
    )


def m4_plan_run(elf: Path, segments: list, timeout_s: float = 300, trigger_fps: int = 0) -> dict:
    """Plays ``segments`` (protocol v2, from ``StepPlan.segments()``) on the Cortex-M4 image as the station
    does (:meth:`SerialLink.play`: preload, START, APPENDs as the queue frees, END; heartbeats on); returns
    steps planned/played, directions right, RUN_DONE's count and the lateness against the board's own
    expansion (:func:`~tankside.pipeline.wavemaker.step_segments.expand`) from START's time base; the LED clock's
    lag; with ``trigger_fps``, a camera trigger of 2 ms pulses started with the motion (STOP after RUN_DONE) and how
    far its rise periods and widths came from the plan's (µs)."""
    from tankside.pipeline.wavemaker.step_segments import expand

    starts: list[int] = []
    with qemu.QemuBoard(elf) as board:
        link = _m4_link(board)
        try:
            link.request(Cmd.ARM)
            if trigger_fps:
                link.request(Cmd.TRIGGER, struct.pack("<IIBI", trigger_fps * 1000, 2000, 1, 0))
            link.start_heartbeat()
            assert link.info is not None
            link.play(segments, link.info.queue_capacity, on_start=lambda us, _wall: starts.append(us))
            ev = link.wait_event({Evt.RUN_DONE, Evt.FAULT}, timeout_s=timeout_s)
            if trigger_fps:
                link.request(Cmd.STOP)
        finally:
            link.close()
        pins = board.close()
        steps = [e for e in pins if e.kind == "S"]
        leds = [e for e in pins if e.kind == "L" and starts and e.us >= starts[0]]
    want, dirs = expand(segments, start_us=starts[0])
    out: dict = {
        "event": Evt(ev.type).name,
        "run_done_executed": int.from_bytes(ev.payload[:4], "little") if ev.type == Evt.RUN_DONE else None,
        "steps_planned": int(want.size),
        "steps_played": len(steps),
        # the LED clock from START on: how long after its millisecond began each value went out (the pin log's
        # stamp), and whether every millisecond was shown in turn
        "led_lag_max_us": max((e.us - 1000 * (e.us // 1000) for e in leds), default=None),
        "led_every_ms": bool(leds) and all(round((b.us - a.us) / 1000) == 1 for a, b in itertools.pairwise(leds)),
    }
    if trigger_fps:
        edges = [(e.us, e.level) for e in pins if e.kind == "T"]
        rises = [u for u, lv in edges if lv == 1]
        falls = [u for u, lv in edges if lv == 0 and rises and u > rises[0]]
        period = 1e6 / trigger_fps
        out.update(
            trigger_pulses=len(rises),
            trigger_period_err_max_us=max((abs(b - a - period) for a, b in itertools.pairwise(rises)), default=None),
            trigger_width_err_max_us=max((abs(f - r - 2000) for r, f in zip(rises, falls, strict=False)), default=None),
        )
    if len(steps) == want.size:
        late = [e.us - float(t) for e, t in zip(steps, want, strict=True)]
        worst = max(range(len(late)), key=late.__getitem__)
        out.update(
            directions_right=[1 if e.level else -1 for e in steps] == dirs.tolist(),
            worst_late_us=late[worst],
            mean_late_us=sum(late) / len(late),
            worst_step=worst,  # which step, and when it was due from START (µs): where to look when it is late
            worst_due_from_start_us=int(want[worst]) - starts[0],
            steps_late_over_limit=sum(1 for x in late if x > LATE_LIMIT_US),
        )
    return out


def _m4_bench(rates_hz: tuple[float, ...]) -> BenchReport:
    from tankside.pipeline.wavemaker.step_segments import queue_seconds

    try:
        shipped, _ = qemu.build_m4_image()
        bench_elf, _ = qemu.build_m4_image(board_max_step_rate_hz=200_000)
    except qemu.QemuError as exc:
        raise BenchError(str(exc)) from exc
    flash, ram = qemu.m4_size(shipped)
    m = re.search(r"^QUEUE_CAPACITY\s*\?=\s*(\d+)", (FIRMWARE / "hal_m4" / "Makefile").read_text(), re.M)
    if m is None:
        raise RuntimeError("firmware/hal_m4/Makefile sets no QUEUE_CAPACITY (the Cortex-M4's segment queue)")
    cap = int(m.group(1))
    runs = [m4_rate_run(bench_elf, round(1e6 / r)) for r in sorted(rates_hz)]
    good = [
        r for r in runs if r.steps_played == r.steps_planned and r.worst_late_us <= LATE_LIMIT_US and not r.problems
    ]
    best = max(good, key=lambda r: r.rate_hz) if good else None
    return BenchReport(
        "cortex-m4",
        best.rate_hz if best else 0.0,
        best.worst_late_us if best else float("inf"),
        best.mean_late_us if best else float("inf"),
        cap,
        queue_seconds(fastest_rig_plan_segments(), cap),
        flash,
        ram,
        runs,
        f"QEMU {qemu.MACHINE} (Cortex-M4), -icount shift={qemu.ICOUNT_SHIFT}: the clock counts instructions, "
        f"{2**qemu.ICOUNT_SHIFT} ns each; NOT cycle-accurate (no pipeline, wait states, bus or interrupt-entry "
        "timing): the figures are the code's instruction cost at that rate, not a measured nRF52840. Lateness is "
        "absolute (START's time base + plan), interrupt latency included; steps timed in the step interrupt "
        "right after the STEP pin write. Flash/RAM: the shipped image, against the nRF52840's 1 MB / 256 KB",
    )


def fastest_rig_plan_segments() -> list:
    """Segments of the rig's fastest plan (6 Hz at 100 mm/s, 2.65 mm, 4 s), for the queue-seconds figure."""
    from tankside.pipeline.wavemaker import step_schedule as ss
    from tankside.pipeline.wavemaker import waveforms as wf
    from tankside.pipeline.wavemaker.rig import WavemakerRig

    return ss.plan(wf.regular(6.0, 2.65, 24), WavemakerRig()).segments()


def bench(board: str, rates_hz: tuple[float, ...] = DEFAULT_RATES_HZ) -> BenchReport:
    """Runs the bench for ``board`` (one of :data:`BOARDS`)."""
    from tankside.pipeline.wavemaker.step_segments import queue_seconds

    if board not in BOARDS:
        raise BenchError(f"board {board!r}: one of {', '.join(BOARDS)}")
    if board == "cortex-m4":
        return _m4_bench(rates_hz if rates_hz != DEFAULT_RATES_HZ else M4_RATES_HZ)
    if board == "pc":
        text = (FIRMWARE / "src" / "executor.h").read_text()
        cap = int(re.search(r"#define RIG_QUEUE_CAPACITY (\d+)", text).group(1))  # type: ignore[union-attr]
        segs = fastest_rig_plan_segments()
        return BenchReport(
            "pc",
            max(rates_hz),
            0.0,
            0.0,
            cap,
            queue_seconds(segs, cap),
            None,
            None,
            [],
            "PC build and simulator: every step at its exact simulated time, no ceiling",
        )
    shipped, bench_elf, runner = build_mega_images()
    flash, ram = avr_size(shipped)
    m = re.search(r"^QUEUE_CAPACITY\s*\?=\s*(\d+)", (FIRMWARE / "hal_avr" / "Makefile").read_text(), re.M)
    if m is None:
        raise RuntimeError("firmware/hal_avr/Makefile sets no QUEUE_CAPACITY (the Mega's segment queue)")
    cap = int(m.group(1))
    runs = [mega_rate_run(runner, bench_elf, round(1e6 / r)) for r in sorted(rates_hz)]
    good = [
        r for r in runs if r.steps_played == r.steps_planned and r.worst_late_us <= LATE_LIMIT_US and not r.problems
    ]
    best = max(good, key=lambda r: r.rate_hz) if good else None
    segs = fastest_rig_plan_segments()
    return BenchReport(
        "mega2560",
        best.rate_hz if best else 0.0,
        best.worst_late_us if best else float("inf"),
        best.mean_late_us if best else float("inf"),
        cap,
        queue_seconds(segs, cap),
        flash,
        ram,
        runs,
        "simavr, ATmega2560 at 16 MHz; lateness excludes the constant ~0.6 µs interrupt latency; "
        "queue seconds: the rig's fastest plan (6 Hz, 100 mm/s), worst window",
    )


def _main() -> None:  # python -m tankside.drivers.firmware_bench BOARD (the CLI wraps bench())
    import sys

    print(bench(sys.argv[1] if len(sys.argv) > 1 else "mega2560").to_json())


if __name__ == "__main__":
    _main()
