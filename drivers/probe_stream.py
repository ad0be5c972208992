"""Probe streaming from the board (issue 13 item 4; ``firmware/PROTOCOL.md`` "Probe streaming").

The firmware samples its probe ADC channels at a fixed period on board time and sends ``PROBE_SAMPLES`` frames
of up to 16 sample sets; :func:`probe_stream` starts a stream, collects ``seconds`` of board time (heartbeats on,
so the board's watchdog keeps the stream alive), switches it off and returns the samples with their board times.
Works on :class:`~.serial_link.SerialLink` and :class:`~.link_process.ProcessLink` alike (both have a
``probe_stream`` method calling this).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from . import protocol as p
from .errors import DriverError

if TYPE_CHECKING:
    from .link_process import ProcessLink
    from .serial_link import SerialLink

MAX_CHANNELS = 4  # ProbeStream::kMaxChannels
MAX_RATE_HZ = 2000  # ProbeStream::kMaxRateHz, per channel
HEADER = struct.Struct("<QIBB")  # first sample µs, period µs, channel mask, sample sets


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
    while not link.events.empty():  # leftovers of an earlier stream
        link.events.get_nowait()
    link.start_heartbeat()
    try:
        t0_us, period_us = struct.unpack("<QI", link.request(p.Cmd.PROBE_STREAM, struct.pack("<HBB", rate_hz, mask, 1)))
        n_want = max(1, math.ceil(seconds * 1e6 / period_us))
        wait = timeout_s if timeout_s is not None else (16 * period_us / 1e6 + 1.0) / scale + 5.0
        blocks: list[np.ndarray] = []
        got, expect_us = 0, t0_us
        while got < n_want:
            ev = link.wait_event({p.Evt.PROBE_SAMPLES}, wait)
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
            link.stop_heartbeat()
    counts = np.concatenate(blocks)[:n_want]
    times = (t0_us + np.arange(n_want, dtype=np.int64) * period_us) / 1e6
    return ProbeSamples(times, counts, 1e6 / period_us, int(period_us), chans)
