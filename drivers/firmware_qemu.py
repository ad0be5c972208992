"""The Cortex-M4 image of the rig firmware (``firmware/hal_m4``) on QEMU's ``mps2-an386`` machine.

:func:`build_m4_image` builds ``firmware/build/cortex-m4/rig_cortex_m4.elf`` (``make -C firmware cortex-m4``,
Debian's ``gcc-arm-none-eabi``); :class:`QemuBoard` runs it under ``qemu-system-arm`` with the protocol UART
(UART0) on a Unix socket, so :class:`~tankside.drivers.serial_link.SerialLink` opens it as ``unix:PATH``
exactly as it opens a board (or on a pseudo-terminal with ``pty=True``: ``-serial pty``), and the pin logs
(UART1: the step interrupt's steps; UART2: ENABLE, trigger, LEDs and homing steps) in files: a record per
output change, stamped with the board's 25 MHz clock read right after the pin write (``firmware/hal_m4/uart.h``).

Time: QEMU runs with ``-icount shift=5,align=on``: every guest instruction advances the virtual clock by
2^5 = 32 ns (31.25 million instructions a second, a 64 MHz nRF52840 at two cycles an instruction), and the
board's timers count that clock.  So step times are a deterministic function of the instructions run, not of
this PC's load — but QEMU is not cycle-accurate: no pipeline, wait states, bus or interrupt-entry timing is
modelled; the figures say what the code costs in instructions, at that assumed rate.  ``align=on`` keeps the
virtual clock from running ahead of the wall clock; on a loaded PC it falls behind (QEMU prints "The guest is
now late by …"), i.e. the board runs slower than real time, which the protocol tolerates.
"""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from .errors import DriverError
from .sim_board import die_with_parent

FIRMWARE = Path(__file__).resolve().parents[1] / "firmware"
BUILD = FIRMWARE / "build" / "cortex-m4"
ELF = BUILD / "rig_cortex_m4.elf"
BENCH_BUILD = FIRMWARE / "build" / "cortex-m4-bench"
MACHINE = "mps2-an386"
ICOUNT_SHIFT = 5  # 32 ns per instruction
TICKS_PER_US = 25  # the board clock: CMSDK Timer0 at SYSCLK 25 MHz
TOOLS = ("make", "arm-none-eabi-g++", "arm-none-eabi-size", "qemu-system-arm")


class QemuError(DriverError):
    """The Cortex-M4 image cannot be built or run here (tool missing, build failed, QEMU did not start)."""


def missing_tools() -> list[str]:
    return [t for t in TOOLS if shutil.which(t) is None]


def _make(*args: str, timeout: float = 300) -> str:
    proc = subprocess.run(["make", *args], capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise QemuError(f"make {' '.join(args)} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    return proc.stdout


def build_m4_image(board_max_step_rate_hz: int | None = None) -> tuple[Path, str]:
    """(image, size report) of ``make -C firmware cortex-m4``; with ``board_max_step_rate_hz`` an image with that
    ceiling instead of board.h's (in ``firmware/build/cortex-m4-bench``, for the bench)."""
    if missing_tools():
        raise QemuError(f"{', '.join(missing_tools())} missing: docker/system-deps.sh installs them")
    if board_max_step_rate_hz is None:
        return ELF, _make("-C", str(FIRMWARE), "cortex-m4")
    out = _make(
        "-C",
        str(FIRMWARE / "hal_m4"),
        "BUILD=../build/cortex-m4-bench",
        f"BOARD_MAX_STEP_RATE_HZ={int(board_max_step_rate_hz)}",
    )
    return BENCH_BUILD / "rig_cortex_m4.elf", out


def m4_size(elf: Path) -> tuple[int, int]:
    """(flash bytes = .text + .ARM.exidx + .data, static RAM bytes = .data + .bss) of the image."""
    out = subprocess.run(["arm-none-eabi-size", "-A", str(elf)], capture_output=True, text=True, check=True).stdout
    sizes = {p[0]: int(p[1]) for p in (ln.split() for ln in out.splitlines()) if len(p) >= 2 and p[1].isdigit()}
    return sizes[".text"] + sizes.get(".ARM.exidx", 0) + sizes[".data"], sizes[".data"] + sizes[".bss"]


@dataclass(frozen=True)
class PinEvent:
    """One pin-log record: ``kind`` S (step, ``level`` = DIR), E (ENABLE on), T (trigger), L (LEDs, ``value``)."""

    kind: str
    level: int
    value: int
    tick: int  # 25 MHz board ticks since power-on (unwrapped)

    @property
    def us(self) -> float:
        return self.tick / TICKS_PER_US


def parse_step_log(data: bytes) -> list[PinEvent]:
    """UART1's records (a u32 a step: bit 31 DIR, bits 0..30 the tick modulo 2^31), ticks unwrapped."""
    out: list[PinEvent] = []
    high, last = 0, 0
    for (word,) in struct.iter_unpack("<I", data[: len(data) - len(data) % 4]):
        tick = word & 0x7FFFFFFF
        if tick < last:
            high += 1 << 31
        last = tick
        out.append(PinEvent("S", word >> 31, 0, high + tick))
    return out


def parse_pin_log(data: bytes) -> list[PinEvent]:
    """UART2's records (kind u8, level u8, value u16, tick u32 modulo 2^32), ticks unwrapped."""
    out: list[PinEvent] = []
    high, last = 0, 0
    for i in range(0, len(data) - len(data) % 8, 8):
        kind, level, value, tick = struct.unpack_from("<BBHI", data, i)
        if tick < last:
            high += 1 << 32
        last = tick
        out.append(PinEvent(chr(kind), level, value, high + tick))
    return out


class QemuBoard:
    """``qemu-system-arm -M mps2-an386`` running ``elf``; ``port`` is what SerialLink opens.  A context manager;
    :meth:`close` ends QEMU (and only it) and returns the pin log."""

    def __init__(self, elf: Path = ELF, *, pty: bool = False, icount_shift: int = ICOUNT_SHIFT) -> None:
        if missing_tools():
            raise QemuError(f"{', '.join(missing_tools())} missing: docker/system-deps.sh installs them")
        self._dir = tempfile.TemporaryDirectory(prefix="tankside-qemu-")
        self.log_paths = (Path(self._dir.name) / "steps.bin", Path(self._dir.name) / "pins.bin")
        sock = Path(self._dir.name) / "uart0.sock"
        serial0 = ["-serial", "pty"] if pty else ["-chardev", f"socket,id=uart0,path={sock},server=on,wait=off"]
        if not pty:
            serial0 += ["-serial", "chardev:uart0"]
        cmd = [
            "qemu-system-arm",
            "-M",
            MACHINE,
            "-display",
            "none",
            "-monitor",
            "none",
            "-kernel",
            str(elf),
            *serial0,
            "-serial",
            f"file:{self.log_paths[0]}",
            "-serial",
            f"file:{self.log_paths[1]}",
            "-icount",
            f"shift={icount_shift},align=on",
        ]
        self._log = open(Path(self._dir.name) / "qemu.log", "w+b")  # closed in close()
        # never outlives the process that started it (a test run killed at its timeout left QEMUs running)
        on_main = threading.current_thread() is threading.main_thread()
        self.proc = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            preexec_fn=die_with_parent if on_main else None,
        )
        self.port = self._wait_port(sock, pty)

    def _wait_port(self, sock: Path, pty: bool, timeout_s: float = 10.0) -> str:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if self.proc.poll() is not None:
                raise QemuError(f"qemu-system-arm exited ({self.proc.returncode}): {self.output()[-1000:]}")
            if pty:
                for line in self.output().splitlines():  # "char device redirected to /dev/pts/N (label serial0)"
                    if "redirected to /dev/" in line and "serial0" in line:
                        return line.split("redirected to ", 1)[1].split()[0]
            elif sock.exists():
                return f"unix:{sock}"
            time.sleep(0.02)
        self.close()
        raise QemuError(f"qemu-system-arm opened no UART0 within {timeout_s:g} s")

    def output(self) -> str:
        """What QEMU printed so far (its own warnings, e.g. the guest running late)."""
        self._log.flush()
        return Path(self._log.name).read_bytes().decode(errors="replace")

    def pins(self) -> list[PinEvent]:
        """Both pin logs so far, in time order."""
        steps, pins = (p.read_bytes() if p.exists() else b"" for p in self.log_paths)
        return sorted([*parse_step_log(steps), *parse_pin_log(pins)], key=lambda e: e.tick)

    def close(self) -> list[PinEvent]:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        pins = self.pins()
        self._log.close()
        self._dir.cleanup()
        return pins

    def __enter__(self) -> QemuBoard:
        return self

    def __exit__(self, *exc: object) -> None:
        if os.path.isdir(self._dir.name):
            self.close()
