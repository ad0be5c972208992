"""Probe streaming from the board (issue 13 item 4; ``firmware/PROTOCOL.md`` "Probe streaming").

The firmware samples its probe ADC channels at a fixed period on board time and sends ``PROBE_SAMPLES`` frames
of up to 16 sample sets; :func:`probe_stream` starts a stream, collects ``seconds`` of board time (heartbeats on,
so the board's watchdog keeps the stream alive), switches it off and returns the samples with their board times.
Works on :class:`~.serial_link.SerialLink` and :class:`~.link_process.ProcessLink` alike (both have a
``probe_stream`` method calling this).

:class:`ProbeStreamer` is the long-running form a recording uses: on at the run's start, frames read while the
same link streams the wavemaker's segments (PROBE_SAMPLES are routed to the streamer's own queue, heartbeats are
on for it as a user of their own), off at the end.  :func:`clock_anchor` ties board time to the station's
``time.monotonic()`` (the STATUS round trip with the least delay).

**Simulation only — the water.**  The PC simulator's probe can read a water level the host writes
(:func:`write_sim_water`): a table of η (mm) on the station's ``CLOCK_MONOTONIC`` that plays the role of the
water in the tank (``firmware/sim/rig_sim.cpp`` ``--probe-water``; by default the file beside its socket).  It is
written only when the link's board is the simulator (``link.sim``), never sent to a board: it is no command of
the protocol.
"""

from __future__ import annotations

import math
import os
import queue
import struct
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import protocol as p
from .errors import BoardTimeout, CommandRefused, DriverError
from .socket_port import UNIX_PREFIX

if TYPE_CHECKING:
    from .link_process import ProcessLink
    from .serial_link import SerialLink

MAX_CHANNELS = 4  # ProbeStream::kMaxChannels
MAX_RATE_HZ = 2000  # ProbeStream::kMaxRateHz, per channel
HEADER = struct.Struct("<QIBB")  # first sample µs, period µs, channel mask, sample sets
HEARTBEAT_USER = "probe-stream"  # heartbeats are on while a stream runs, beside the board's job's own
SIM_WATER_SUFFIX = ".water"  # the simulator reads its water beside its socket: SOCKET_PATH + this
SIM_WATER_MAGIC = "tankside-sim-water 1"


@dataclass(frozen=True)
class ProbeSamples:
    """``counts[i, j]``: raw ADC counts of ``channels[j]`` at board time ``board_time_s[i]`` (s since the board's
    power-on); ``period_us`` is the board's sample period (``rate_hz`` = 1e6 / period_us, the requested rate
    rounded to whole microseconds)."""

    board_time_s: np.ndarray
    counts: np.ndarray
    rate_hz: float
    period_us: int
    channels: tuple[int, ...]

    def __iter__(self) -> Iterator[np.ndarray]:
        """``times, counts = link.probe_stream(...)``."""
        return iter((self.board_time_s, self.counts))

    def as_dict(self) -> dict[str, object]:
        """JSON-able: ``samples`` as ``[board_time_s, count_ch0, …]`` rows."""
        pairs = zip(self.board_time_s, self.counts, strict=True)
        rows = [[round(float(t), 6), *(int(c) for c in row)] for t, row in pairs]
        return {
            "rate_hz": self.rate_hz,
            "period_us": self.period_us,
            "channels": list(self.channels),
            "n_samples": len(rows),
            "columns": ["board_time_s", *(f"ch{c}" for c in self.channels)],
            "samples": rows,
        }


def channel_mask(channels: Sequence[int]) -> int:
    """Bit mask of channel numbers (DriverError for an empty list or a channel outside 0..3)."""
    if not channels:
        raise DriverError("probe stream: no channel given")
    mask = 0
    for c in channels:
        if not 0 <= int(c) < MAX_CHANNELS:
            raise DriverError(f"probe channel {c} outside 0..{MAX_CHANNELS - 1}")
        mask |= 1 << int(c)
    return mask


def parse_samples(payload: bytes) -> tuple[int, int, int, np.ndarray]:
    """A PROBE_SAMPLES payload -> (first sample µs, period µs, mask, counts (n, channels))."""
    first_us, period_us, mask, n = HEADER.unpack_from(payload)
    n_ch = bin(mask).count("1")
    if len(payload) != HEADER.size + 2 * n * n_ch:
        raise DriverError(f"PROBE_SAMPLES: {len(payload)} bytes for {n} sets of {n_ch} channels")
    counts = np.frombuffer(payload, "<u2", n * n_ch, HEADER.size).reshape(n, n_ch).astype(np.int32)
    return first_us, period_us, mask, counts


def probe_stream(
    link: SerialLink | ProcessLink,
    seconds: float,
    rate_hz: int = 100,
    channels: Sequence[int] = (0,),
    *,
    timeout_s: float | None = None,
) -> ProbeSamples:
    """Stream ``seconds`` of board time at ``rate_hz`` per channel; the samples in board-time order.

    Raises CommandRefused (rate or channels the board does not have: BAD_VALUE), BoardTimeout, and DriverError
    when a frame went missing (a gap in the sample times)."""
    if not seconds > 0 or not math.isfinite(seconds):
        raise DriverError(f"probe stream: seconds = {seconds}, must be > 0")
    if not 1 <= rate_hz <= MAX_RATE_HZ:
        raise DriverError(f"probe stream: rate_hz = {rate_hz} Hz outside 1..{MAX_RATE_HZ} Hz")
    mask = channel_mask(channels)
    chans = tuple(c for c in range(MAX_CHANNELS) if mask >> c & 1)
    scale = link.info.time_scale if link.info else 1.0
    events = link.route({p.Evt.PROBE_SAMPLES})  # this stream's frames only, whoever else reads events
    link.start_heartbeat(HEARTBEAT_USER)
    try:
        t0_us, period_us = struct.unpack("<QI", link.request(p.Cmd.PROBE_STREAM, struct.pack("<HBB", rate_hz, mask, 1)))
        n_want = max(1, math.ceil(seconds * 1e6 / period_us))
        wait = timeout_s if timeout_s is not None else (16 * period_us / 1e6 + 1.0) / scale + 5.0
        blocks: list[np.ndarray] = []
        got, expect_us = 0, t0_us
        while got < n_want:
            try:
                ev = events.get(timeout=wait)
            except queue.Empty:
                raise BoardTimeout(f"no PROBE_SAMPLES frame within {wait:.1f} s") from None
            first_us, per, m, counts = parse_samples(ev.payload)
            if first_us != expect_us or per != period_us or m != mask:
                raise DriverError(
                    f"probe stream: frame at {first_us} µs (period {per} µs, mask {m:#x}), expected "
                    f"{expect_us} µs (period {period_us} µs, mask {mask:#x}): a frame was lost"
                )
            blocks.append(counts)
            got += len(counts)
            expect_us = first_us + len(counts) * period_us
    finally:
        try:
            link.request(p.Cmd.PROBE_STREAM, struct.pack("<HBB", 0, 0, 0))
        finally:
            link.unroute(events)
            link.stop_heartbeat(HEARTBEAT_USER)
    counts = np.concatenate(blocks)[:n_want]
    times = (t0_us + np.arange(n_want, dtype=np.int64) * period_us) / 1e6
    return ProbeSamples(times, counts, 1e6 / period_us, int(period_us), chans)


def probe_channels(link: Any) -> int:
    """How many probe ADC inputs the board behind ``link`` has (1..MAX_CHANNELS): PROBE_STREAM on for channel c
    alone at 1 Hz and off at once (no sample is due yet), for c = 1, 2, … until the board refuses one (BAD_VALUE).
    A firmware without probe streaming has input 0 alone.  Only while nothing streams on this link (another
    stream's events are routed: DriverError); the board's job must not be a recording (its stream would restart)."""
    events = link.route({p.Evt.PROBE_SAMPLES})  # refused while another stream runs on this link
    try:
        n = 1
        for c in range(1, MAX_CHANNELS):
            try:
                link.request(p.Cmd.PROBE_STREAM, struct.pack("<HBB", 1, 1 << c, 1))
            except CommandRefused as exc:
                if exc.result in (p.Result.BAD_VALUE, p.Result.UNKNOWN_CMD):
                    break
                raise
            link.request(p.Cmd.PROBE_STREAM, struct.pack("<HBB", 0, 0, 0))
            n = c + 1
        return n
    finally:
        link.unroute(events)


def check_probe_channel(channel: int, channels: int) -> None:
    """DriverError naming the channel and the board's inputs when ``channel`` is not one of ``channels``."""
    if not 0 <= int(channel) < int(channels):
        inputs = "input (channel 0)" if channels == 1 else f"inputs (channels 0..{channels - 1})"
        raise DriverError(f"probe channel {channel} is not on this board: it has {channels} probe {inputs}")


# --- a stream that runs beside other traffic (a recording) ---------------------------------------------------
@dataclass(frozen=True)
class ClockAnchor:
    """Board time ``board_us`` was read at station time ``mono_s`` (``time.monotonic()``, the middle of a STATUS
    round trip of ``rtt_s``: good to ± rtt_s / 2); ``time_scale`` board seconds per wall second."""

    board_us: int
    mono_s: float
    rtt_s: float
    time_scale: float

    def mono_at(self, board_us: np.ndarray | int) -> np.ndarray:
        """Station ``time.monotonic()`` s of board times (µs)."""
        return self.mono_s + (np.asarray(board_us, dtype=np.float64) - self.board_us) / 1e6 / self.time_scale

    def as_dict(self) -> dict[str, float]:
        return {
            "board_us": self.board_us,
            "monotonic_s": round(self.mono_s, 6),
            "rtt_ms": round(self.rtt_s * 1e3, 3),
            "time_scale": self.time_scale,
        }


def clock_anchor(link: Any, polls: int = 8) -> ClockAnchor:
    """The board's clock against ``time.monotonic()``: of ``polls`` STATUS round trips, the quickest (its board
    time taken at the middle of the round trip)."""
    scale = float(link.info.time_scale if link.info else 1.0)
    best: ClockAnchor | None = None
    for _ in range(max(1, polls)):
        sent = time.monotonic()
        now_us = link.status().now_us
        back = time.monotonic()
        if best is None or back - sent < best.rtt_s:
            best = ClockAnchor(int(now_us), 0.5 * (sent + back), back - sent, scale)
    assert best is not None
    return best


@dataclass(frozen=True)
class SampleBlock:
    """``counts[i, j]`` of ``channels[j]`` at board time ``board_us[i]`` (µs)."""

    board_us: np.ndarray
    counts: np.ndarray


class ProbeStreamer:
    """A probe stream that runs until :meth:`stop` on a link other consumers use meanwhile (module docstring).

    ``start()`` switches it on (CommandRefused: a board without probe streaming, a rate or channel it lacks);
    ``read(timeout_s)`` returns the blocks that arrived (waiting up to ``timeout_s`` for the first); ``stop()``
    switches it off and returns the rest (the board sends its partial frame before its answer).  Times come
    from each frame's own first sample, so a lost frame costs its samples, never the times of the others:
    ``lost_samples`` counts them."""

    def __init__(self, link: Any, rate_hz: int = 100, channels: Sequence[int] = (0,)) -> None:
        if not 1 <= int(rate_hz) <= MAX_RATE_HZ:
            raise DriverError(f"probe stream: rate_hz = {rate_hz} Hz outside 1..{MAX_RATE_HZ} Hz")
        self.link, self.rate_hz = link, int(rate_hz)
        self.mask = channel_mask(channels)
        self.channels = tuple(c for c in range(MAX_CHANNELS) if self.mask >> c & 1)
        self.first_us: int | None = None
        self.period_us = 0
        self.samples = 0
        self.lost_samples = 0
        self._expect_us: int | None = None
        self._events: queue.Queue[p.Frame] | None = None

    @property
    def simulated(self) -> bool:
        """The board is the PC simulator (the only board :func:`write_sim_water` writes for)."""
        return getattr(self.link, "sim", None) is not None

    @property
    def time_scale(self) -> float:
        info = getattr(self.link, "info", None)
        return float(info.time_scale if info else 1.0)

    def describe(self) -> dict[str, Any]:
        info = getattr(self.link, "info", None)
        return {
            "port": info.port if info else None,
            "firmware": info.firmware if info else None,
            "simulated": self.simulated,
            "rate_hz": 1e6 / self.period_us if self.period_us else float(self.rate_hz),
            "period_us": self.period_us,
            "channels": list(self.channels),
        }

    def clock(self, polls: int = 8) -> ClockAnchor:
        return clock_anchor(self.link, polls)

    def sim_water(self, t0_mono_s: float, dt_s: float, level_mm: np.ndarray) -> Path | None:
        """:func:`write_sim_water` for this link's simulator (None and nothing written on a real board)."""
        return write_sim_water(self.link, t0_mono_s, dt_s, level_mm)

    def clear_sim_water(self) -> None:
        clear_sim_water(self.link)

    def start(self, rate_hz: int | None = None, channels: Sequence[int] | None = None) -> tuple[int, int]:
        """PROBE_STREAM on (at ``rate_hz``, of ``channels``; default: those given before); returns (first sample's
        board µs, period µs).  CommandRefused (BAD_VALUE) for channels the board does not have."""
        if rate_hz is not None:
            if not 1 <= int(rate_hz) <= MAX_RATE_HZ:
                raise DriverError(f"probe stream: rate_hz = {rate_hz} Hz outside 1..{MAX_RATE_HZ} Hz")
            self.rate_hz = int(rate_hz)
        if channels is not None:
            self.mask = channel_mask(channels)
            self.channels = tuple(c for c in range(MAX_CHANNELS) if self.mask >> c & 1)
        self._events = self.link.route({p.Evt.PROBE_SAMPLES})
        self.link.start_heartbeat(HEARTBEAT_USER)
        try:
            data = self.link.request(p.Cmd.PROBE_STREAM, struct.pack("<HBB", self.rate_hz, self.mask, 1))
        except BaseException:
            self._release()
            raise
        first_us, period_us = struct.unpack("<QI", data)
        self.first_us, self.period_us, self._expect_us = int(first_us), int(period_us), int(first_us)
        return self.first_us, self.period_us

    def read(self, timeout_s: float = 0.2) -> list[SampleBlock]:
        """The frames that have arrived, waiting up to ``timeout_s`` for one."""
        q = self._events
        if q is None:
            return []
        out: list[SampleBlock] = []
        try:
            frame = q.get(timeout=timeout_s)
        except queue.Empty:
            return out
        while True:
            out.append(self._block(frame))
            try:
                frame = q.get_nowait()
            except queue.Empty:
                return out

    def _block(self, frame: p.Frame) -> SampleBlock:
        first_us, per, mask, counts = parse_samples(frame.payload)
        if per != self.period_us or mask != self.mask:
            raise DriverError(
                f"probe stream: frame with period {per} µs, mask {mask:#x}; expected {self.period_us} µs, "
                f"{self.mask:#x} (another stream started on this board?)"
            )
        if self._expect_us is not None and first_us > self._expect_us:
            self.lost_samples += (first_us - self._expect_us) // per
        self._expect_us = first_us + len(counts) * per
        self.samples += len(counts)
        return SampleBlock(first_us + np.arange(len(counts), dtype=np.int64) * per, counts)

    def stop(self, quiet_s: float = 0.2) -> list[SampleBlock]:
        """PROBE_STREAM off, then the frames still on their way (until none came for ``quiet_s``)."""
        if self._events is None:
            return []
        out: list[SampleBlock] = []
        try:
            self.link.request(p.Cmd.PROBE_STREAM, struct.pack("<HBB", 0, 0, 0), timeout_s=1.0)
        except DriverError:
            pass  # the link is gone or the board silent: the samples so far are what there is
        try:
            while blocks := self.read(quiet_s):
                out += blocks
        finally:
            self._release()
        return out

    def _release(self) -> None:
        if self._events is not None:
            self.link.unroute(self._events)
            self._events = None
        try:
            self.link.stop_heartbeat(HEARTBEAT_USER)
        except DriverError:
            pass


# --- simulation only: the water the simulator's probe reads -----------------------------------------------------
def sim_water_path(link: Any) -> Path | None:
    """Where the simulator behind ``link`` reads its water (beside its socket), or None: a real board, a simulator
    on a pty, a link not open."""
    info = getattr(link, "info", None)
    if getattr(link, "sim", None) is None or info is None or not str(info.port).startswith(UNIX_PREFIX):
        return None
    return Path(str(info.port)[len(UNIX_PREFIX) :] + SIM_WATER_SUFFIX)


def write_sim_water(link: Any, t0_mono_s: float, dt_s: float, level_mm: np.ndarray, wait_s: float = 2.0) -> Path | None:
    """Give the simulator's probes the water (simulation only, module docstring): ``level_mm[i, c]`` (or
    ``level_mm[i]`` for channel 0 alone) is the water level at probe channel c (mm, relative to its calibration
    zero) at station time ``t0_mono_s + i * dt_s`` (``time.monotonic()``, CLOCK_MONOTONIC); outside that span the
    simulator's own probe model holds.  Written atomically; returns once the simulator has taken it (its
    ``PATH.ok`` names this table's token; DriverError after ``wait_s``), or None (nothing written) when the
    board is not the simulator."""
    path = sim_water_path(link)
    if path is None:
        return None
    if not dt_s > 0:
        raise DriverError(f"sim water: dt {dt_s} s must be > 0")
    levels = np.asarray(level_mm, dtype=np.float64)
    levels = levels.reshape(len(levels), -1)
    token = time.monotonic_ns()
    head = (
        f"{SIM_WATER_MAGIC}\nclock CLOCK_MONOTONIC\ntoken {token}\nt0_s {t0_mono_s:.9f}\ndt_s {dt_s:.9f}\n"
        f"n {levels.shape[0]}\ncolumns {levels.shape[1]}\nf32le\n"
    )
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    tmp.write_bytes(head.encode() + levels.astype("<f4").tobytes())
    os.replace(tmp, path)
    ok = path.with_name(path.name + ".ok")
    deadline = time.monotonic() + wait_s
    while True:
        try:
            if ok.read_text().strip() == str(token):
                return path
        except OSError:
            pass
        if time.monotonic() > deadline:
            raise DriverError(f"sim water: the simulator did not take {path} within {wait_s:g} s")
        time.sleep(0.005)


def clear_sim_water(link: Any) -> None:
    """The simulator's probe reads its own model again (the water file removed)."""
    path = sim_water_path(link)
    if path is not None:
        path.unlink(missing_ok=True)
        path.with_name(path.name + ".ok").unlink(missing_ok=True)
