"""The host's own streaming code against the Mega 2560 image under simavr, in simulated time.

:class:`AvrLink` drives the simavr runner (``firmware/build/avr/rig_avr_sim``) interactively and has what
:func:`tankside.drivers.streaming.stream_segments` needs of a link (``request``, ``status``), so the station's
flow control itself (preload, START, STATUS polls, APPENDs as the queue frees, END) runs against the board image,
not a hand-written APPEND cadence.  The host's clock is the simulated one (:meth:`AvrLink.clock`,
:meth:`AvrLink.sleep`, passed to ``stream_segments``): a request's frame goes out at the UART's pace, the
simulation runs until its answer has arrived, and a HEARTBEAT goes out every ``heartbeat_s`` of board time
without waiting for its answer, as :class:`~tankside.drivers.serial_link.SerialLink`'s heartbeat thread sends
them.  ``host_latency_s`` is the host's turnaround after each answer (its reader thread, the waiting request).
Runs are deterministic: no wall clock anywhere.
"""

from __future__ import annotations

import subprocess
from dataclasses import dataclass, field
from pathlib import Path

from tankside.drivers import protocol as p
from tankside.drivers.errors import BoardTimeout, CommandRefused

F_CPU = 16_000_000
CYCLES_PER_US = F_CPU // 1_000_000
BOOT_US = 20_000  # reset, .data/.bss and stack paint: ~4 ms


@dataclass
class Seen:
    """What the board did, in CPU cycles (16 per µs) from power-on."""

    steps: list[tuple[int, int]] = field(default_factory=list)  # (cycle, DIR level)
    trigger: list[tuple[int, int]] = field(default_factory=list)  # (cycle, level)
    leds: list[tuple[int, int]] = field(default_factory=list)  # (cycle, PORTL << 8 | PORTC) after each write
    events: list[tuple[int, p.Frame]] = field(default_factory=list)
    bad_frames: int = 0


class AvrLink:
    """One simavr run of ``elf``, driven step by step (see the module docstring)."""

    def __init__(
        self,
        runner: Path,
        elf: Path,
        *,
        heartbeat_s: float = 0.05,
        host_latency_s: float = 0.0005,
        timeout_s: float = 2.0,
        watch_leds: bool = False,
        bss_end: int | None = None,
    ) -> None:
        self.heartbeat_us = round(heartbeat_s * 1e6)
        self.latency_us = round(host_latency_s * 1e6)
        self.timeout_us = round(timeout_s * 1e6)
        args = [str(runner), str(elf)] + ([f"{bss_end:x}"] if bss_end is not None else [])
        self.proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1)
        self.cycle = 0
        self.seen = Seen()
        self.requests: list[tuple[int, int, int]] = []  # (cycle sent, cycle answered, command)
        self._reader = p.FrameReader()
        self._answers: dict[int, p.Frame] = {}
        self._seq = 0
        self._next_beat_us: int | None = None
        if watch_leds:
            self._line("watch_leds")
        self._run_us(BOOT_US)

    # --- the simulation ------------------------------------------------------------------------------------
    def _line(self, text: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(text + "\n")

    def _run_us(self, us: int) -> None:
        """Let ``us`` of simulated time pass, reading what the board did meanwhile."""
        self._line(f"run {max(int(us), 0)}")
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            kind, *rest = line.split()
            if kind == "done":
                self.cycle = int(rest[0])
                return
            if kind == "step":
                self.seen.steps.append((int(rest[0]), int(rest[1])))
            elif kind == "trig":
                self.seen.trigger.append((int(rest[0]), int(rest[1])))
            elif kind == "led":
                self.seen.leds.append((int(rest[0]), int(rest[1])))
            elif kind == "frame":
                for f in self._reader.feed(bytes.fromhex(rest[1])):
                    if isinstance(f, p.BadFrame):
                        self.seen.bad_frames += 1
                    elif f.type & p.RESPONSE_BIT and f.type < 0xC0:
                        self._answers[f.seq] = f
                    else:
                        self.seen.events.append((int(rest[0]), f))
            elif kind == "error":
                raise AssertionError(line)
        raise AssertionError(f"rig_avr_sim ended (exit {self.proc.wait()})")

    def stack_free(self) -> int:
        """Bytes of the stack paint (main.cpp, .init3) never touched so far (needs ``bss_end``)."""
        self._line("stack")
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline().split()
        assert line[0] == "stack_free", line
        return int(line[1])

    @property
    def now_us(self) -> int:
        return self.cycle // CYCLES_PER_US

    def _send(self, cmd: int, payload: bytes = b"") -> int:
        self._seq = (self._seq + 1) & 0xFF
        self._line("send " + p.encode_frame(cmd, self._seq, payload).hex())
        return self._seq

    def _advance(self, us: int) -> None:
        """Simulated time passes; heartbeats go out on their schedule meanwhile (fire and forget)."""
        end = self.now_us + us
        while True:
            beat = self._next_beat_us
            if beat is None or beat > end:
                self._run_us(end - self.now_us)
                return
            self._run_us(beat - self.now_us)
            self._send(p.Cmd.HEARTBEAT)
            self._next_beat_us = beat + self.heartbeat_us

    def start_heartbeat(self) -> None:
        self._next_beat_us = self.now_us

    def stop_heartbeat(self) -> None:
        self._next_beat_us = None

    # --- what streaming needs (drivers/streaming.py's Link) ------------------------------------------------
    def clock(self) -> float:
        """The host's clock: simulated seconds."""
        return self.cycle / F_CPU

    def sleep(self, s: float) -> None:
        self._advance(max(round(s * 1e6), 1))

    def request(self, cmd: int, payload: bytes = b"", *, timeout_s: float | None = None, check: bool = True) -> bytes:
        sent = self.cycle
        seq = self._send(cmd, payload)
        limit = self.now_us + (self.timeout_us if timeout_s is None else round(timeout_s * 1e6))
        while seq not in self._answers:
            if self.now_us >= limit:
                raise BoardTimeout(f"no answer to {p.Cmd(cmd).name} within {limit} board µs")
            self._advance(100)
        resp = self._answers.pop(seq)
        self.requests.append((sent, self.cycle, cmd))
        if self.latency_us:
            self._advance(self.latency_us)
        if check and resp.payload[0] != p.Result.OK:
            raise CommandRefused(f"board refused {p.Cmd(cmd).name}: {p.Result(resp.payload[0]).name}", resp.payload[0])
        return resp.payload[1:]

    def status(self) -> p.Status:
        return p.Status.unpack(self.request(p.Cmd.STATUS))

    def wait_event(self, types: set[int], timeout_s: float) -> tuple[int, p.Frame]:
        """(cycle, frame) of the next board event of one of ``types`` (earlier ones are kept in ``seen``)."""
        looked = 0
        limit = self.now_us + round(timeout_s * 1e6)
        while True:
            for cycle, f in self.seen.events[looked:]:
                if f.type in types:
                    return cycle, f
            looked = len(self.seen.events)
            if self.now_us >= limit:
                raise BoardTimeout(f"no event {sorted(types)} within {timeout_s} s of board time")
            self._advance(1000)

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self._line("quit")
                assert self.proc.stdin is not None
                self.proc.stdin.close()
            except (BrokenPipeError, OSError):
                pass
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc.stdout is not None:
            self.proc.stdout.close()

    def __enter__(self) -> AvrLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
