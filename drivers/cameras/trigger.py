"""Trigger pulse sources for cameras in hardware-trigger mode.

A :class:`TriggerSource` fans each pulse ``(count, t_s)`` out to every subscribed camera: ``count``
is the pulse number since the source started (1, 2, …: the ground truth for pairing) and ``t_s``
the pulse time on the station's monotonic clock.  ``board_time_s(t)`` converts it to the clock the
LED binary clock shows.

* :class:`SoftwareTrigger` — paced by a thread at ``rate_hz`` (or fired by hand with :meth:`fire`);
  the stand-in for the rig controller when no board is connected.
* :class:`BoardTrigger` — the rig controller's (or the firmware simulator's) trigger, observed by
  polling its STATUS ``trigger_pulses`` counter through the station's one
  :class:`~tankside.drivers.serial_link.SerialLink`; :func:`start_board_train` / :func:`stop_board_train`
  start (TRIGGER, enable "now") and stop its pulse train.
"""

from __future__ import annotations

import contextlib
import queue
import struct
import threading
import time
from typing import Any

from .. import protocol as p
from ..errors import CommandRefused, DriverError

Pulse = tuple[int, float]


class TriggerSource:
    """Fan-out of trigger pulses to subscribers (one bounded queue each)."""

    name = "trigger"

    def __init__(self, epoch_s: float | None = None) -> None:
        self.epoch_s = time.monotonic() if epoch_s is None else epoch_s
        self.count = 0
        self._subs: list[queue.Queue[Pulse]] = []
        self._lock = threading.Lock()

    def subscribe(self, maxsize: int = 8) -> queue.Queue[Pulse]:
        q: queue.Queue[Pulse] = queue.Queue(maxsize)
        with self._lock:
            self._subs.append(q)
        return q

    def unsubscribe(self, q: queue.Queue[Pulse]) -> None:
        with self._lock, contextlib.suppress(ValueError):
            self._subs.remove(q)

    def board_time_s(self, t_s: float) -> float:
        """Board clock (s since the source's epoch) at station monotonic time ``t_s``."""
        return t_s - self.epoch_s

    def _emit(self, count: int, t_s: float) -> None:
        """Deliver a pulse; a subscriber whose queue is full misses it (the camera counts it dropped)."""
        self.count = count
        with self._lock:
            subs = list(self._subs)
        for q in subs:
            with contextlib.suppress(queue.Full):
                q.put_nowait((count, t_s))

    def close(self) -> None:
        pass


class SoftwareTrigger(TriggerSource):
    """Pulses every ``1 / rate_hz`` s from a thread once :meth:`start` is called; :meth:`fire` adds one now."""

    name = "software"

    def __init__(self, rate_hz: float | None = 20.0, epoch_s: float | None = None) -> None:
        super().__init__(epoch_s)
        self.rate_hz = rate_hz
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._fire_lock = threading.Lock()

    def fire(self) -> Pulse:
        with self._fire_lock:
            pulse = (self.count + 1, time.monotonic())
            self._emit(*pulse)
        return pulse

    def start(self) -> None:
        """Start pacing (no-op when ``rate_hz`` is None: pulses only from :meth:`fire`)."""
        if self._thread is None and self.rate_hz:
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name="software-trigger", daemon=True)
            self._thread.start()

    def _run(self) -> None:
        assert self.rate_hz
        period = 1.0 / self.rate_hz
        t0 = time.monotonic()
        n = 0
        while not self._stop.is_set():
            n += 1
            due = t0 + n * period
            delay = due - time.monotonic()
            if delay > 0 and self._stop.wait(delay):
                break
            with self._fire_lock:
                self._emit(self.count + 1, due)

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2)
            self._thread = None


class BoardTrigger(TriggerSource):
    """Pulses of the rig controller's camera trigger, seen through its STATUS ``trigger_pulses`` counter.

    ``link`` is the station's one connected :class:`~tankside.drivers.serial_link.SerialLink` to the board
    (never open a second link to the same port: the board answers one host).  The protocol has no
    per-pulse event, so a thread polls STATUS every ``poll_s`` (wall s); each increase of the counter is
    emitted as pulses numbered as the board counts them (1, 2, … since the train started: the ground truth
    for pairing), their times spread back from the poll at the train's rate ``rate_hz`` (board Hz, divided
    by the simulator's time scale for wall time).  A counter that falls means a new train started (the
    board restarts it at 0 on every START/TRIGGER): counting restarts at 1.  :meth:`board_time_s` maps
    station monotonic time to board time (s) from the latest poll, so the LED clock shows board time.
    Link errors are counted in ``errors`` (``last_error`` keeps the message); no pulse is invented.
    """

    name = "board"

    def __init__(self, link: Any, rate_hz: float, poll_s: float = 0.005) -> None:
        super().__init__()
        if not rate_hz > 0:
            raise ValueError(f"trigger rate {rate_hz} Hz must be positive")
        self.link, self.rate_hz, self.poll_s = link, float(rate_hz), poll_s
        self.errors = 0
        self.last_error = ""
        self.polls = 0
        self._stop = threading.Event()
        self._anchor: tuple[float, float, float] | None = None  # (board s, station monotonic s, time scale)
        self._thread = threading.Thread(target=self._run, name="board-trigger", daemon=True)
        self._thread.start()

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def _scale(self) -> float:
        return float(getattr(getattr(self.link, "info", None), "time_scale", 1.0) or 1.0)

    def board_time_s(self, t_s: float) -> float:
        a = self._anchor
        if a is None:
            return t_s - self.epoch_s
        board_s, mono_s, scale = a
        return board_s + (t_s - mono_s) * scale

    def wait_polled(self, n: int = 1, timeout_s: float = 2.0) -> bool:
        """Wait until ``n`` more STATUS polls have succeeded (a pulse before them is then seen as new)."""
        target = self.polls + n
        end = time.monotonic() + timeout_s
        while self.polls < target and time.monotonic() < end and self.running:
            time.sleep(self.poll_s / 2)
        return self.polls >= target

    def _run(self) -> None:
        last: int | None = None
        while not self._stop.wait(self.poll_s):
            t_ask = time.monotonic()
            try:
                st = self.link.status()
            except Exception as exc:  # link lost or busy: no pulse is invented; the cameras count the gap
                self.errors += 1
                self.last_error = str(exc)
                continue
            now = time.monotonic()
            scale = self._scale()
            self._anchor = (st.now_us / 1e6, 0.5 * (t_ask + now), scale)
            self.polls += 1
            pulses = int(st.trigger_pulses)
            if last is None:
                last = pulses  # pulses counted before we looked were never ours to deliver
                continue
            if pulses < last:
                last = 0  # a new train
            wall_period = 1.0 / (self.rate_hz * scale)
            for k in range(last + 1, pulses + 1):
                self._emit(k, now - (pulses - k) * wall_period)
            last = pulses

    def close(self) -> None:
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(2)


def start_board_train(
    link: Any, fps_hz: float, width_us: int = 1000, max_pulses: int = 0, stop_first: bool = True
) -> float:
    """Arm the board and start its camera trigger now (TRIGGER enable 2); returns the achieved rate (Hz).

    The board picks its timer values (thesis eq. 2.12) and refuses a pulse width not shorter than the
    period (``DriverError`` naming both).  Refused while the e-stop is latched (ARM is a motion command).
    ``stop_first=False`` keeps what the board holds (a wavemaker readied for a recording: armed, its queue
    preloaded, START to come) and only arms and starts the train; the train then runs on through the START.
    """
    if not 0 < fps_hz <= 10_000:
        raise DriverError(f"trigger rate {fps_hz:g} Hz is outside 0..10000 Hz")
    if stop_first:
        link.request(p.Cmd.STOP)  # a running train refuses a new configuration (BUSY)
    link.request(p.Cmd.ARM)
    payload = struct.pack("<IIBI", round(fps_hz * 1000), int(width_us), 2, int(max_pulses))
    try:
        data = link.request(p.Cmd.TRIGGER, payload)
    except CommandRefused as exc:
        raise DriverError(
            f"trigger {fps_hz:g} Hz, pulse {width_us} µs refused by the board: "
            f"{p.Result(exc.result).name} (pulse width must be shorter than the "
            f"period {1e6 / fps_hz:g} µs)"
        ) from None
    _, _, mhz, _ = struct.unpack("<HHII", data)
    return float(mhz) / 1000.0


def stop_board_train(link: Any) -> None:
    """Stop the board's trigger train (STOP: also stops any motion; the caller checks the board is idle)."""
    link.request(p.Cmd.STOP)
