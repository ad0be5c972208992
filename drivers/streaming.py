"""Streaming a step schedule to the board: fill the queue, START, keep the queue topped up, END.

:func:`stream_segments` is the one implementation of the board's flow control.  It runs next to the serial
port: inside the board-link process for the station (:mod:`.link_process`, where nothing else competes for its
interpreter), or in the caller's thread on a plain :class:`~.serial_link.SerialLink` (CLI, tests).  It returns
once END has been sent; the caller then waits for the board's RUN_DONE or FAULT event.

Every START, on the caller's tick or not, comes with the board's queue as full as the plan allows (a START on a
tick: as full as the time before the tick allows, at least :data:`PRELOAD_S`); afterwards an APPEND goes out only
once the queue has room for a whole one, so the link carries about what the motion uses.  (A START after half a
second of motion, followed by APPENDs back to back until the queue was full, kept the Mega 2560's UART busy
through the plan's fastest part: steps 5 ms late at 50 kHz under simavr, tests/firmware/test_streamed_plans.py.)

While it streams it reads STATUS every ``poll_s`` (sooner when less than four polls of motion are left) and
records the least motion left in the board's queue (board seconds between the board's clock and the end of
the last segment sent): the figure the soak benchmark reports.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from tankside.pipeline.wavemaker.step_segments import PLAIN, Segment, segment_times

from . import protocol as p
from .errors import BoardFault, CommandRefused, DeviceStopped

PRELOAD_S = 0.5  # board seconds of motion queued before START at the least (a START on a tick that comes early)
FILL_MARGIN_S = 0.05  # a START on the caller's tick: the wait before it fills the queue until this close to it


class Link(Protocol):
    """What streaming needs of a link (SerialLink has it)."""

    def request(
        self, cmd: int, payload: bytes = b"", *, timeout_s: float | None = None, check: bool = True
    ) -> bytes: ...

    def status(self) -> p.Status: ...


@dataclass(frozen=True)
class StreamReport:
    """``start_us``: board time of START; ``appends``: APPEND frames sent; ``min_queue_s``: least motion left
    in the queue while segments were still being sent, once it had first filled (board s; the whole plan when
    it never filled);
    ``polls``: STATUS reads; ``queued_at_start_s``: board seconds of motion queued when START was sent."""

    start_us: int
    segments: int
    appends: int
    min_queue_s: float
    polls: int
    queued_at_start_s: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return {
            "start_us": self.start_us,
            "segments": self.segments,
            "appends": self.appends,
            "min_queue_s": self.min_queue_s,
            "polls": self.polls,
            "queued_at_start_s": self.queued_at_start_s,
        }


def segment_duration_us(seg: Sequence[int]) -> int:
    """Board time one APPEND segment takes, µs: from the previous segment's last step to its own last step
    (plain: steps × interval; ramp: by the board's own arithmetic; a dwell: its interval)."""
    sg = Segment(*seg)
    if sg.steps == 0:
        return int(sg.interval)
    if sg.scale == PLAIN:
        return int(sg.interval) * int(sg.steps)
    return int(segment_times(sg, 0)[-1])


def segment_ends_us(segments: Sequence[Sequence[int]]) -> list[int]:
    """Board time from START to the end of each segment, µs (:func:`segment_duration_us` summed)."""
    out, acc = [], 0
    for s in segments:
        acc += segment_duration_us(s)
        out.append(acc)
    return out


def fault_from_status(st: p.Status) -> BoardFault:
    """The BoardFault a STATUS with a fault stands for (same words as the FAULT event gives)."""
    return BoardFault(
        f"wavemaker stopped by the board: {st.fault.name} at position {st.position_steps} steps", int(st.fault)
    )


def stream_segments(
    link: Link,
    segments: Sequence[Sequence[int]],
    queue_capacity: int,
    *,
    poll_s: float = 0.05,
    preload_s: float | None = None,
    progress: Callable[[int, int], None] | None = None,
    on_start: Callable[[int, float], None] | None = None,
    ends_us: Sequence[int] | None = None,
    start_at: float | None = None,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> StreamReport:
    """Fill the board's queue with ``segments``, START, append the rest as the queue frees, END (module docstring).

    ``start_at`` (``clock()`` seconds, ``time.monotonic()`` by default) sends START on that tick once
    :data:`PRELOAD_S` of motion is queued, so the motion starts on time even when arming and filling took a while;
    the wait before it goes on filling the queue (up to :data:`FILL_MARGIN_S` before the tick).  Without it START
    comes once the queue is full (or holds the whole plan).  ``preload_s`` (board seconds) queues only that much
    before START instead of filling the queue, the rest following while it plays; with ``start_at`` the
    wait still fills.  ``clock`` and ``sleep`` are the host's time (a simulated board's, in tests).
    Raises :class:`BoardFault` when the board faults while segments are still being sent (e-stop, watchdog,
    underrun), :class:`DeviceStopped` when a STOP ended the run meanwhile, :class:`CommandRefused` for a
    refused APPEND that no fault explains."""
    total = len(segments)
    ends = list(ends_us) if ends_us is not None else segment_ends_us(segments)
    chunk = p.SEGMENTS_PER_APPEND
    sent, free, appends, polls = 0, queue_capacity, 0, 0

    def append_some(until_us: float = float("inf"), deadline: float = float("inf")) -> None:
        nonlocal sent, free, appends
        while (
            sent < total
            and free >= min(chunk, total - sent)
            and (sent == 0 or ends[sent - 1] < until_us)
            and clock() < deadline
        ):
            part = list(segments[sent : sent + chunk])
            try:
                data = link.request(p.Cmd.APPEND, p.pack_segments(part))
            except CommandRefused:
                st = link.status()
                if st.fault != p.Fault.NONE:
                    raise fault_from_status(st) from None
                raise
            free = struct.unpack_from("<H", data)[0]
            sent += len(part)
            appends += 1
        if progress is not None:
            progress(sent, total)

    append_some((PRELOAD_S if preload_s is None else preload_s) * 1e6)  # enough to start on, whatever the time
    if start_at is not None:  # time to spare before the tick: fill the queue meanwhile
        append_some(deadline=start_at - FILL_MARGIN_S)
    elif preload_s is None:  # no tick to keep: START with the queue full
        append_some()
    if sent == total:
        link.request(p.Cmd.END)
    queued_us = float(ends[sent - 1]) if sent else 0.0
    if start_at is not None:  # START on the caller's tick (time.monotonic(): one clock for every process)
        while (wait := start_at - clock()) > 0:
            sleep(min(wait, 0.05))
            if wait > 0.1:
                link.request(p.Cmd.HEARTBEAT)  # armed and waiting: nothing moves, the link stays warm
    start_us = int(struct.unpack("<Q", link.request(p.Cmd.START))[0])
    if on_start is not None:
        on_start(start_us, clock())  # board µs of START, and when it was answered (one clock)
    min_left_us = float("inf")
    filled = False
    nap = 0.001  # the first look comes at once; then as the queue level allows
    while sent < total:
        sleep(nap)
        st = link.status()
        polls += 1
        if st.fault != p.Fault.NONE:
            raise fault_from_status(st)
        if st.mode == 0:  # idle with no fault before everything was sent: the host's STOP ended the run
            raise DeviceStopped(f"run stopped (STOP) after {sent} of {total} segments were sent")
        left = start_us + (ends[sent - 1] if sent else 0) - st.now_us
        if filled:  # the level that counts is after the first fill (the start is the preload by design)
            min_left_us = min(min_left_us, float(left))
        nap = min(poll_s, max(0.001, left / 4e6))  # look again well before the queue can run dry
        free = st.queue_free
        append_some()
        filled = filled or (sent < total and free < min(chunk, total - sent))
        if sent == total:
            link.request(p.Cmd.END)
    if min_left_us == float("inf"):  # the queue never filled: the whole rest of the plan was queued ahead
        min_left_us = float(ends[-1]) if ends else 0.0
    return StreamReport(start_us, total, appends, min_left_us / 1e6, polls, queued_us / 1e6)
