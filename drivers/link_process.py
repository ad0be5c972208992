"""The board link in its own process: heartbeats and segment streaming that nothing in the station can starve.

:class:`ProcessLink` has the interface of :class:`~.serial_link.SerialLink` (``open``, ``request``, ``status``,
``set_config``, ``get_config``, ``wait_event``, ``events``, ``start_heartbeat``, ``play``, ``info``, ``sim``) but
the port, its reader thread, the heartbeat thread and :func:`~.streaming.stream_segments` run in a child process
(``python -m tankside.drivers.link_process``: it shares no interpreter lock with the HTTP server, previews,
plots or the live reconstruction, and re-imports nothing of the caller's script), at raised scheduling
priority where the system allows (real-time round robin as root, else ``nice`` −10; the simulator it starts
inherits it: it stands for a board, which nothing on the PC can starve).  The two talk over a socket pair
(``multiprocessing.connection``): calls go down, answers and every board event come up.

Clean ends: the child leaves when the pipe closes, so a station killed with ``-9`` takes its link process down
with it, and the child's firmware simulator (started from the child's main thread with a parent-death signal)
goes too.  SIGTERM closes the link the same way.
"""

from __future__ import annotations

import gc
import logging
import os
import queue
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

from . import errors as e
from . import protocol as p
from .probe_stream import ProbeSamples, probe_stream
from .serial_link import HEARTBEAT_S, BoardInfo, EventRoutes, SerialLink
from .sim_board import SimOptions
from .streaming import StreamReport, segment_ends_us

log = logging.getLogger(__name__)
LINK_RT_PRIORITY = 10  # SCHED_RR priority of the link process (and the simulator it starts) where permitted
LINK_PRIORITY_NICE = -10  # else a raised nice value where permitted; ignored otherwise
OPEN_TIMEOUT_S = 120.0  # the first open may build the firmware simulator


def _wire_error(exc: BaseException) -> tuple[str, str, int | None]:
    code = getattr(exc, "result", None)
    if code is None:
        code = getattr(exc, "fault", None)
    return type(exc).__name__, str(exc), None if code is None else int(code)


def _rebuild_error(name: str, message: str, code: int | None) -> e.DriverError:
    cls = getattr(e, name, None)
    if not (isinstance(cls, type) and issubclass(cls, e.DriverError)):
        return e.DriverError(f"{name}: {message}")
    if cls in (e.CommandRefused, e.BoardFault):
        return cls(message, code if code is not None else 0)
    return cls(message)


# --- the child ----------------------------------------------------------------------------------------------
class _Service:
    """Runs in the link process: owns the SerialLink and answers the station's calls."""

    def __init__(self, conn: Connection, link: SerialLink) -> None:
        self.conn, self.link = conn, link
        self._send_lock = threading.Lock()
        self._pool = ThreadPoolExecutor(max_workers=6, thread_name_prefix="link-call")

    def send(self, msg: tuple[Any, ...]) -> None:
        with self._send_lock:
            try:
                self.conn.send(msg)
            except (OSError, EOFError, BrokenPipeError):
                pass  # the station is gone; the main loop sees EOF and closes

    def forward_events(self) -> None:
        """Board events up to the station, and the loss of the port (a board unplugged, a simulator gone)."""
        told = False
        while True:
            try:
                ev = self.link.events.get(timeout=0.2)
            except queue.Empty:
                lost = self.link.lost
                if lost and not told:
                    self.send(("lost", lost))
                    told = True
                continue
            if ev is None:
                return
            self.send(("event", ev.type, ev.seq, ev.payload))

    def call(self, call_id: int, op: str, args: tuple[Any, ...]) -> None:
        try:
            value = self._do(call_id, op, args)
        except Exception as exc:  # every failure goes back to the caller, typed
            self.send(("resp", call_id, False, _wire_error(exc)))
        else:
            self.send(("resp", call_id, True, value))

    def _do(self, call_id: int, op: str, args: tuple[Any, ...]) -> Any:
        link = self.link
        if op == "request":
            cmd, payload, timeout_s, check = args
            return link.request(cmd, payload, timeout_s=timeout_s, check=check)
        if op == "heartbeat":
            (link.start_heartbeat if args[0] else link.stop_heartbeat)()
            return None
        if op == "play":
            segments, capacity, poll_s, ends_us, start_at = args
            rep = link.play(
                segments,
                capacity,
                poll_s=poll_s,
                ends_us=ends_us,
                start_at=start_at,
                progress=lambda a, b: self.send(("progress", call_id, a, b)),
                on_start=lambda t, m: self.send(("started", call_id, t, m)),
            )
            return rep.as_dict()
        if op == "stats":
            return link.link_stats()
        if op == "send_raw":
            link.send_raw(args[0])
            return None
        if op == "estop_input":
            if link.sim is None:
                raise e.DriverError("the e-stop input can only be driven on the simulator")
            link.sim.set_estop(bool(args[0]))
            return None
        raise e.DriverError(f"unknown link call {op!r}")

    def serve(self) -> None:
        threading.Thread(target=self.forward_events, name="link-events", daemon=True).start()
        while True:
            try:
                msg = self.conn.recv()
            except (EOFError, OSError):
                return  # the station closed the pipe or died
            if msg[0] == "close":
                return
            _tag, call_id, op, args = msg
            self._pool.submit(self.call, call_id, op, args)


def _raise_priority() -> str | None:
    """Real-time round-robin scheduling (priority :data:`LINK_RT_PRIORITY`) where permitted (root), else nice
    −10; threads and the simulator started afterwards inherit it.  Returns what was set, or None."""
    try:
        os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(LINK_RT_PRIORITY))
        return f"SCHED_RR {LINK_RT_PRIORITY}"
    except (OSError, AttributeError):
        pass
    try:
        os.setpriority(os.PRIO_PROCESS, 0, LINK_PRIORITY_NICE)
    except (OSError, AttributeError):
        return None
    return f"nice {LINK_PRIORITY_NICE}"


def _child_main(fd: int) -> None:
    """Entry point of the link process: the socket ``fd`` from its parent; the first message says what to open."""
    conn = Connection(fd)
    try:
        port, usb, kwargs, sim = conn.recv()
    except (EOFError, OSError):
        return

    def on_term(_sig: int, _frame: Any) -> None:
        raise SystemExit(0)

    signal.signal(signal.SIGTERM, on_term)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C in the station's terminal: the station closes us
    gc.disable()  # no collector pauses between heartbeats (a plan's segment list is large; nothing here cycles)
    nice = _raise_priority()
    link = SerialLink(port, usb=usb, sim=sim, **kwargs)
    try:
        try:
            info = link.open()
        except e.DriverError as exc:
            conn.send(("open", False, _wire_error(exc)))
            return
        conn.send(("open", True, (info, link.sim.pid if link.sim else None, nice)))
        _Service(conn, link).serve()
    finally:
        link.events.put(None)  # type: ignore[arg-type]
        link.close()


# --- the station's side ---------------------------------------------------------------------------------------
@dataclass
class SimHandle:
    """The simulator behind a process link: its pid and its e-stop input."""

    pid: int
    _link: ProcessLink

    def set_estop(self, active: bool) -> None:
        """Assert or release the simulated e-stop input."""
        self._link._call("estop_input", active)


class ProcessLink(EventRoutes):
    """A :class:`SerialLink` whose port lives in a child process (see module docstring).  Events are routed per
    consumer and heartbeats counted per user on this side, as on :class:`SerialLink`."""

    def __init__(
        self,
        port: str | None = None,
        *,
        usb: str | None = None,
        baudrate: int = 115200,
        timeout_s: float = 1.0,
        heartbeat_s: float = HEARTBEAT_S,
        watchdog_ms: int = 250,
        sim: SimOptions | None = None,
    ) -> None:
        if port is None and usb is None:
            raise e.BoardNotFound("no port given: pass a serial port path, 'sim' or a USB identity")
        self.requested_port, self.usb = port, usb
        self.timeout_s = timeout_s
        self._kwargs = {
            "baudrate": baudrate,
            "timeout_s": timeout_s,
            "heartbeat_s": heartbeat_s,
            "watchdog_ms": watchdog_ms,
        }
        self.sim_options = sim
        self.sim: SimHandle | None = None
        self.info: BoardInfo | None = None
        self.priority: str | None = None  # the link process's scheduling ("SCHED_RR 10", "nice -10") when raised
        self.events: queue.Queue[p.Frame] = queue.Queue()
        self._routes: dict[int, queue.Queue[p.Frame]] = {}
        self._routes_lock = threading.Lock()
        self._hb_users: set[str] = set()  # who wants heartbeats now; the link process beats while any is left
        self._hb_lock = threading.Lock()
        self.pid: int | None = None
        self._proc: Any = None
        self._conn: Connection | None = None
        self._send_lock = threading.Lock()
        self._ids = 0
        self._waiting: dict[int, tuple[threading.Event, list[Any], Callable[[int, int], None] | None]] = {}
        self._lock = threading.Lock()
        self._reader: threading.Thread | None = None
        self._lost: str | None = None
        self._on_start: Callable[[int, float], None] | None = None

    # --- connection ------------------------------------------------------------------------------------------
    def open(self) -> BoardInfo:
        """Start the link process, which opens the port and says HELLO; BoardNotFound when it cannot."""
        ours, theirs = socket.socketpair()
        proc = subprocess.Popen(
            [sys.executable, "-m", __name__, str(theirs.fileno())],
            pass_fds=(theirs.fileno(),),
            stdin=subprocess.DEVNULL,
        )
        theirs.close()
        mine = Connection(ours.detach())
        try:
            mine.send((self.requested_port, self.usb, self._kwargs, self.sim_options))
            if not mine.poll(OPEN_TIMEOUT_S):
                raise e.BoardNotFound(
                    f"board link process did not open {self.requested_port!r} within {OPEN_TIMEOUT_S:g} s"
                )
            _tag, ok, value = mine.recv()
        except (EOFError, OSError):
            mine.close()
            proc.kill()
            raise e.BoardNotFound(
                f"board link process for {self.requested_port!r} ended with code {proc.wait(5)}"
            ) from None
        except e.DriverError:
            mine.close()
            proc.kill()
            proc.wait(5)
            raise
        if not ok:
            mine.close()
            proc.wait(5)
            raise _rebuild_error(*value)
        info, sim_pid, self.priority = value
        self._proc, self._conn, self.pid, self.info, self._lost = proc, mine, proc.pid, info, None
        self.sim = SimHandle(sim_pid, self) if sim_pid else None
        self._reader = threading.Thread(target=self._read_loop, name="board-link-reader", daemon=True)
        self._reader.start()
        return info

    def close(self) -> None:
        """Close the port (the child stops heartbeats and ends its simulator) and end the link process."""
        conn, proc = self._conn, self._proc
        if conn is not None:
            with self._send_lock:
                try:
                    conn.send(("close",))
                except (OSError, BrokenPipeError):
                    pass
        if proc is not None:
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
        if conn is not None:
            conn.close()
        self._conn, self._proc, self.info, self.sim = None, None, None, None
        with self._hb_lock:
            self._hb_users.clear()
        if self._reader is not None:
            self._reader.join(2)
            self._reader = None

    def __enter__(self) -> ProcessLink:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _read_loop(self) -> None:
        conn = self._conn
        assert conn is not None
        while True:
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                self._lost = f"board link process for {self.requested_port!r} ended"
                with self._lock:
                    for ev, _box, _pr in self._waiting.values():
                        ev.set()
                return
            if msg[0] == "event":
                self._deliver(p.Frame(msg[1], msg[2], msg[3]))
            elif msg[0] == "resp":
                with self._lock:
                    waiter = self._waiting.get(msg[1])
                if waiter is not None:
                    waiter[1].append(msg)
                    waiter[0].set()
            elif msg[0] == "lost":  # the port is gone in the link process: every waiter hears it
                self._lost = str(msg[1])
                with self._lock:
                    for ev, _box, _pr in self._waiting.values():
                        ev.set()
            elif msg[0] == "started":
                cb = self._on_start
                if cb is not None:
                    cb(msg[2], msg[3])
            elif msg[0] == "progress":
                with self._lock:
                    waiter = self._waiting.get(msg[1])
                if waiter is not None and waiter[2] is not None:
                    waiter[2](msg[2], msg[3])

    def _call(
        self, op: str, *args: Any, wait_s: float | None = None, progress: Callable[[int, int], None] | None = None
    ) -> Any:
        if self._conn is None:
            raise e.BoardNotFound("link is not open")
        with self._lock:
            self._ids += 1
            call_id = self._ids
            box: list[Any] = []
            ev = threading.Event()
            self._waiting[call_id] = (ev, box, progress)
        try:
            with self._send_lock:
                try:
                    self._conn.send(("call", call_id, op, args))
                except (OSError, BrokenPipeError) as exc:
                    raise e.BoardNotFound(f"board link process lost: {exc}") from None
            limit = (self.timeout_s if wait_s is None else wait_s) + 5.0  # the child times out first
            if not ev.wait(limit) or not box:
                if self._lost:
                    raise e.BoardNotFound(self._lost)
                raise e.BoardTimeout(f"board link process did not answer {op} within {limit:g} s")
        finally:
            with self._lock:
                self._waiting.pop(call_id, None)
        _tag, _id, ok, value = box[0]
        if not ok:
            raise _rebuild_error(*value)
        return value

    # --- traffic (SerialLink's interface) ------------------------------------------------------------------
    def request(self, cmd: int, payload: bytes = b"", *, timeout_s: float | None = None, check: bool = True) -> bytes:
        data = self._call("request", int(cmd), bytes(payload), timeout_s, check, wait_s=timeout_s)
        assert isinstance(data, bytes)
        return data

    def send_raw(self, data: bytes) -> None:
        self._call("send_raw", bytes(data))

    def set_config(self, key: p.ConfigKey, value: int) -> None:
        try:
            self.request(p.Cmd.SET_CONFIG, p.pack_config(key, value))
        except e.CommandRefused as exc:
            raise e.CommandRefused(
                f"board refused {key.name} = {value}: {p.Result(exc.result).name}", exc.result
            ) from None

    def get_config(self, key: p.ConfigKey) -> int:
        data = self.request(p.Cmd.GET_CONFIG, struct.pack("<B", int(key)))
        if len(data) != 4:
            raise e.ProtocolError(f"GET_CONFIG {key.name}: {len(data)} data bytes, expected 4")
        return int(struct.unpack("<i", data)[0])

    def status(self) -> p.Status:
        return p.Status.unpack(self.request(p.Cmd.STATUS))

    def board_ms(self, wall_ms: float) -> int:
        scale = self.info.time_scale if self.info else 1.0
        return round(wall_ms * scale)

    def wait_event(self, types: set[int], timeout_s: float) -> p.Frame:
        """Next board event whose type is in ``types`` (others are dropped); BoardTimeout if none."""
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise e.BoardTimeout(f"no {sorted(types)} event within {timeout_s:.1f} s")
            try:
                ev = self.events.get(timeout=min(left, 0.1))
            except queue.Empty:
                if self._lost:
                    raise e.BoardNotFound(self._lost) from None
                continue
            if ev.type in types:
                return ev

    def link_stats(self) -> dict[str, float]:
        """:meth:`SerialLink.link_stats` of the link process."""
        stats = self._call("stats")
        assert isinstance(stats, dict)
        return stats

    def start_heartbeat(self, user: str = "") -> None:
        """Heartbeats on for ``user`` (:meth:`SerialLink.start_heartbeat`); the link process's statistics restart."""
        with self._hb_lock:
            self._hb_users.add(user)
            self._call("heartbeat", True)

    def stop_heartbeat(self, user: str = "") -> None:
        """``user`` no longer needs heartbeats; the link process stops them once no user is left."""
        with self._hb_lock:
            self._hb_users.discard(user)
            if not self._hb_users and self._conn is not None and not self._lost:
                self._call("heartbeat", False)

    def play(
        self,
        segments: Sequence[Sequence[int]],
        queue_capacity: int,
        *,
        poll_s: float = 0.05,
        progress: Callable[[int, int], None] | None = None,
        on_start: Callable[[int, float], None] | None = None,
        ends_us: Sequence[int] | None = None,
        start_at: float | None = None,
    ) -> StreamReport:
        """:func:`~.streaming.stream_segments` in the link process (``start_at``: ``time.monotonic()`` is one clock
        for both processes); returns once END has been sent (``ends_us``:
        the segments' end times, computed here when not given, so the link process has only the streaming to do)."""
        segs = [tuple(int(v) for v in s) for s in segments]
        ends = list(ends_us) if ends_us is not None else segment_ends_us(segs)
        self._on_start = on_start
        try:
            d = self._call("play", segs, queue_capacity, poll_s, ends, start_at, wait_s=24 * 3600.0, progress=progress)
        finally:
            self._on_start = None
        return StreamReport(**d)

    def probe_stream(
        self, seconds: float, rate_hz: int = 100, channels: Sequence[int] = (0,), *, timeout_s: float | None = None
    ) -> ProbeSamples:
        """``seconds`` of board time of the probe ADC channels at ``rate_hz`` (:func:`~.probe_stream.probe_stream`);
        ``times, counts = link.probe_stream(...)`` unpacks board times (s) and counts (N, C)."""
        return probe_stream(self, seconds, rate_hz, channels, timeout_s=timeout_s)

    def describe(self) -> dict[str, Any]:
        return {
            "port": self.info.port if self.info else None,
            "firmware": self.info.firmware if self.info else None,
            "simulated": self.sim is not None,
            "link_pid": self.pid,
            "link_nice": self.priority,
        }


if __name__ == "__main__":
    _child_main(int(sys.argv[1]))
