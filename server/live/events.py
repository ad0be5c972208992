"""Live events: one WebSocket per browser carries device health, run state, alarms and progress.

Every message is a JSON object with a ``type``:

* ``hello`` – the full picture on connect: ``health``, ``lease``, ``run``, ``alarms``;
* ``health`` – ``{"devices": {name: health}}`` whenever a device's state changes;
* ``lease`` – ``{"holder", "since"}`` after a take, hand-over or release;
* ``run`` – ``{"state", "progress", ...}`` published by the recorder;
* ``alarm`` – ``{"id", "level": "info" | "warning" | "error", "text", "at", "acked_by", "acked_at"}``; besides
  the ones raised with :meth:`EventHub.alarm`, the hub raises one for a board fault or failure that a board
  job reports (a ``wavemaker``/``probe_cal`` event entering ``stopped``/``failed`` for any reason but the
  user's own stop or the emergency stop, which has its own alarm) and for a device whose link is lost;
* ``alarm_ack`` – ``{"id", "by", "at"}`` once someone acknowledged alarm ``id`` (:meth:`EventHub.ack`);
* ``heartbeat`` – every :data:`HEARTBEAT_S` seconds, so a page notices a dead link.

Every event's fields are typed once, in :mod:`.event_schema` (the pages are checked against it too); each event
is checked against it on its way out (:func:`~.event_schema.check_event`).

``EventHub.publish`` may be called from any thread.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import re
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from tankside.server.live.event_schema import check_event

HEARTBEAT_S = 2.0
POLL_S = 0.25
QUEUE_MAX = 256
JOB_EVENTS = {"wavemaker": "wavemaker", "probe_cal": "probe calibration"}  # board jobs' events: their name
# a job that ended this way was stopped on purpose (the user's Stop, or the e-stop with its own alarm)
_ON_PURPOSE = re.compile(r"stopped by the user|\bESTOP\b|emergency stop|disarmed", re.IGNORECASE)


class EventHub:
    """Fan-out of events to every connected browser."""

    def __init__(self, health: Callable[[], dict[str, Any]]) -> None:
        self._health = health
        # each subscriber's queue with the event loop it waits in (deliveries go through that loop)
        self._queues: dict[asyncio.Queue[dict[str, Any] | None], asyncio.AbstractEventLoop] = {}
        self._loop: asyncio.AbstractEventLoop | None = None
        self._task: asyncio.Task[None] | None = None
        self._last_health: dict[str, Any] = {}
        self.alarms: deque[dict[str, Any]] = deque(maxlen=50)
        self.run: dict[str, Any] = {"state": "idle", "progress": None}
        self._ids = itertools.count(1)
        self._lock = threading.Lock()
        self._job_alarmed: dict[str, tuple[Any, ...]] = {}  # per job event type: the end last alarmed

    # --- lifecycle ---------------------------------------------------------------------
    async def start(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._last_health = self._health()
        self._task = asyncio.create_task(self._watch())

    async def stop(self) -> None:
        for q, loop in list(self._queues.items()):
            _deliver(q, loop, None)
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task

    async def _watch(self) -> None:
        beat = time.monotonic()
        while True:
            await asyncio.sleep(POLL_S)
            self.check_health()
            if time.monotonic() - beat >= HEARTBEAT_S:
                beat = time.monotonic()
                self._fanout({"type": "heartbeat", "at": time.time()})

    # --- publishing --------------------------------------------------------------------
    def check_health(self) -> None:
        """Publish ``health`` if any device changed state or detail since the last check."""
        now = self._health()
        key = {n: (h["state"], h["detail"]) for n, h in now.items()}
        old = {n: (h["state"], h["detail"]) for n, h in self._last_health.items()}
        if key != old:
            self._last_health = now
            self.publish({"type": "health", "devices": now})
            for name, (state, detail) in key.items():
                if state == "lost" and old.get(name, ("", ""))[0] != "lost":
                    self.alarm("error", f"{name}: link lost" + (f" ({detail})" if detail else ""))

    def publish(self, event: dict[str, Any]) -> None:
        """Send ``event`` to every browser (thread-safe; dropped when the hub is not running)."""
        kind = event.get("type")
        if kind == "alarm":
            with self._lock:
                event = {"at": time.time(), **event, "id": next(self._ids), "acked_by": None, "acked_at": None}
                self.alarms.append(event)
        if kind == "run":
            self.run = {k: v for k, v in event.items() if k != "type"}
        self._fanout(event)
        if isinstance(kind, str) and kind in JOB_EVENTS:
            self._job_alarm(kind, event)

    def _job_alarm(self, kind: str, event: dict[str, Any]) -> None:
        """An alarm for a board job that ended on a fault or failure (once per end, however often it is
        published); the user's own stop and the emergency stop raise none here."""
        state, message = event.get("state"), str(event.get("message") or "")
        if state not in ("stopped", "failed") or _ON_PURPOSE.search(message):
            return
        end = (state, message, event.get("finished_at"))
        with self._lock:
            if self._job_alarmed.get(kind) == end:
                return
            self._job_alarmed[kind] = end
        self.alarm("error", f"{JOB_EVENTS[kind]} {state}: {message or 'no reason given'}")

    def ack(self, alarm_id: int, who: str) -> dict[str, Any] | None:
        """Mark alarm ``alarm_id`` acknowledged by ``who`` and tell every page; ``None`` if no such alarm is
        kept.  Acknowledging twice keeps the first name and time."""
        with self._lock:
            found = next((a for a in self.alarms if a.get("id") == alarm_id), None)
            if found is None:
                return None
            if found["acked_by"] is None:
                found["acked_by"], found["acked_at"] = who, time.time()
            out = dict(found)
        self._fanout({"type": "alarm_ack", "id": alarm_id, "by": out["acked_by"], "at": out["acked_at"]})
        return out

    def alarm(self, level: str, text: str) -> None:
        self.publish({"type": "alarm", "level": level, "text": text, "at": time.time()})

    @property
    def unacked(self) -> int:
        """How many kept alarms (warnings and errors) nobody has acknowledged."""
        return sum(1 for a in self.alarms if a["acked_by"] is None and a.get("level") != "info")

    def _fanout(self, event: dict[str, Any]) -> None:
        check_event(event)
        for q, loop in list(self._queues.items()):
            _deliver(q, loop, event)

    # --- subscribers -------------------------------------------------------------------
    def subscribe(self) -> asyncio.Queue[dict[str, Any] | None]:
        """A queue of events for one browser; call from the coroutine that will read it."""
        q: asyncio.Queue[dict[str, Any] | None] = asyncio.Queue(QUEUE_MAX)
        self._queues[q] = asyncio.get_running_loop()
        return q

    def unsubscribe(self, q: asyncio.Queue[dict[str, Any] | None]) -> None:
        self._queues.pop(q, None)

    @property
    def clients(self) -> int:
        return len(self._queues)


def _deliver(
    q: asyncio.Queue[dict[str, Any] | None], loop: asyncio.AbstractEventLoop, event: dict[str, Any] | None
) -> None:
    """Put ``event`` on ``q`` from any thread, through the loop ``q`` is read in."""
    if loop.is_closed():
        return
    try:
        running: asyncio.AbstractEventLoop | None = asyncio.get_running_loop()
    except RuntimeError:
        running = None
    if running is loop:
        _put(q, event)
    else:
        loop.call_soon_threadsafe(_put, q, event)


def _put(q: asyncio.Queue[dict[str, Any] | None], event: dict[str, Any] | None) -> None:
    """Queue ``event``; a browser too slow to keep up loses its oldest messages, not the station."""
    while True:
        try:
            q.put_nowait(event)
            return
        except asyncio.QueueFull:
            with contextlib.suppress(asyncio.QueueEmpty):
                q.get_nowait()
