"""The Arduino Mega 2560 image of the rig firmware, built with avr-gcc and run under simavr.

``build_avr()`` builds ``firmware/build/avr/rig_mega2560.elf`` (+ ``.hex``) and the simavr runner
``rig_avr_sim``; :class:`AvrScript` drives the runner in simulated time (16 MHz CPU cycles) and
returns what the board did: UART frames, STEP/DIR pulses, ENABLE and camera-trigger edges.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from tankside.drivers.protocol import BadFrame, Frame, FrameReader, encode_frame

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"
BUILD = FIRMWARE / "build" / "avr"
ELF = BUILD / "rig_mega2560.elf"
RUNNER = BUILD / "rig_avr_sim"
F_CPU = 16_000_000
CYCLES_PER_US = F_CPU // 1_000_000


def _need(tools: list[str], what: str) -> None:
    missing = [t for t in tools if shutil.which(t) is None]
    if missing:
        msg = f"{', '.join(missing)} missing ({what}): docker/system-deps.sh installs them"
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        pytest.skip(msg)


def build_avr() -> str:
    """``make -C firmware avr``; returns its output (the size report).  Fails under CI=true without avr-gcc."""
    _need(["make", "avr-g++", "avr-objcopy", "avr-size", "avr-nm"], "gcc-avr, binutils-avr, avr-libc")
    proc = subprocess.run(["make", "-C", str(FIRMWARE), "avr"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"AVR build failed:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def build_runner() -> Path:
    """``make -C firmware avr-sim`` (gcc + libsimavr); fails under CI=true without simavr."""
    _need(["gcc", "pkg-config"], "gcc, pkg-config")
    if subprocess.run(["pkg-config", "--exists", "simavr"]).returncode != 0:
        msg = "libsimavr-dev missing: docker/system-deps.sh installs it"
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    proc = subprocess.run(["make", "-C", str(FIRMWARE), "avr-sim"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, f"simavr runner build failed:\n{proc.stdout}\n{proc.stderr}"
    return RUNNER


def symbol_address(name: str) -> int:
    out = subprocess.run(["avr-nm", str(ELF)], capture_output=True, text=True, check=True).stdout
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == name:
            return int(parts[0], 16)
    raise AssertionError(f"symbol {name} not in {ELF}")


@dataclass
class AvrRun:
    """What the simulated board did; all times are CPU cycles (16 per µs) from power-on."""

    frames: list[tuple[int, Frame | BadFrame]] = field(default_factory=list)
    steps: list[tuple[int, int]] = field(default_factory=list)  # (cycle, DIR level)
    enable: list[tuple[int, int]] = field(default_factory=list)  # (cycle, ENABLE level; 0 = on)
    trigger: list[tuple[int, int]] = field(default_factory=list)  # (cycle, level)
    marks: dict[str, int] = field(default_factory=dict)  # label -> cycle
    leds: list[tuple[int, int]] = field(default_factory=list)  # (board-less sim µs, mask)
    led_writes: list[tuple[int, int]] = field(default_factory=list)  # (cycle, PORTL << 8 | PORTC), watch_leds()
    stack_free: int | None = None

    def response(self, seq: int, cmd: int) -> tuple[int, Frame]:
        """(cycle, frame) of the response to command ``cmd`` sent with ``seq``."""
        for cycle, f in self.frames:
            if isinstance(f, Frame) and f.type == cmd | 0x80 and f.seq == seq:
                return cycle, f
        raise AssertionError(f"no response to command 0x{cmd:02x} seq {seq}: {self.frames}")

    def events(self, evt: int) -> list[tuple[int, Frame]]:
        return [(c, f) for c, f in self.frames if isinstance(f, Frame) and f.type == evt]


class AvrScript:
    """A runner script: bytes to send, simulated time to let pass, input pins to drive."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.seq = 0

    def send_wire(self, wire: bytes) -> None:
        self.lines.append("send " + wire.hex())

    def cmd(self, cmd: int, payload: bytes = b"", wait_us: int = 20_000) -> int:
        """Sends a command frame and lets ``wait_us`` pass; returns its seq."""
        self.seq = (self.seq + 1) & 0xFF
        self.send_wire(encode_frame(cmd, self.seq, payload))
        self.run(wait_us)
        return self.seq

    def run(self, us: int) -> None:
        self.lines.append(f"run {int(us)}")

    def mark(self, label: str) -> None:
        """Records the cycle reached at this point of the script as ``marks[label]``."""
        self.lines.append(f"run 0 {label}")

    def watch_leds(self) -> None:
        """From here on every PORTC / PORTL write (the LED clock) comes back in ``AvrRun.led_writes``."""
        self.lines.append("watch_leds")

    def pin(self, port: str, bit: int, level: int) -> None:
        self.lines.append(f"pin {port} {bit} {level}")

    def execute(self, timeout_s: float = 30.0) -> AvrRun:
        bss_end = symbol_address("__bss_end")
        script = "\n".join([*self.lines, "stack", "quit"]) + "\n"
        proc = subprocess.run(
            [str(RUNNER), str(ELF), f"{bss_end:x}"], input=script, capture_output=True, text=True, timeout=timeout_s
        )
        assert proc.returncode == 0, f"rig_avr_sim failed ({proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr}"
        return self._parse(proc.stdout)

    def _parse(self, out: str) -> AvrRun:
        run = AvrRun()
        reader = FrameReader()
        labels = [ln.split(" ", 2)[2] if len(ln.split(" ")) > 2 else None for ln in self.lines if ln.startswith("run ")]
        done = 0
        for line in out.splitlines():
            kind, *rest = line.split()
            if kind == "frame":
                for f in reader.feed(bytes.fromhex(rest[1])):
                    run.frames.append((int(rest[0]), f))
            elif kind == "step":
                run.steps.append((int(rest[0]), int(rest[1])))
            elif kind == "enable":
                run.enable.append((int(rest[0]), int(rest[1])))
            elif kind == "trig":
                run.trigger.append((int(rest[0]), int(rest[1])))
            elif kind == "led":
                run.led_writes.append((int(rest[0]), int(rest[1])))
            elif kind == "done":
                label = labels[done]
                if label:
                    run.marks[label] = int(rest[0])
                done += 1
            elif kind == "stack_free":
                run.stack_free = int(rest[0])
            elif kind == "error":
                raise AssertionError(line)
        return run
