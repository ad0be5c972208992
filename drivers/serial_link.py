"""Serial link to the rig-controller firmware (a board on a serial port, or the simulator on a Unix socket or a pty).

One reader thread splits the byte stream into frames: responses wake the waiting request (matched by
sequence number), board events (run done, faults, calibration samples, bad-frame reports) go to an
event queue, except the types a consumer has routed to its own queue (:meth:`~EventRoutes.route`: a recording's
probe stream beside the wavemaker's run).  A heartbeat thread keeps the firmware's watchdog fed while any user wants
it (``start_heartbeat(user)`` / ``stop_heartbeat(user)``: on while one user or more is left).  Open by port path,
by USB identity (``"VID:PID"`` or ``"VID:PID:SERIAL"``, hex), or ``"sim"`` for the simulator.
"""

from __future__ import annotations

import queue
import struct
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import serial
import serial.tools.list_ports

from . import protocol as p
from .errors import BoardNotFound, BoardTimeout, CommandRefused, DriverError, ProtocolError
from .probe_stream import ProbeSamples, probe_stream
from .sim_board import SimOptions, SimulatedBoard
from .socket_port import UnixSocketPort, open_port
from .streaming import StreamReport, stream_segments

HELLO_TIMEOUT_S = 5.0  # a board (or simulator) just started may answer its first HELLO late
HEARTBEAT_S = 0.05  # five beats in the board's 250 ms watchdog window


@dataclass(frozen=True)
class BoardInfo:
    """HELLO answer: protocol version, firmware version, queue capacity (segments), time scale."""

    port: str
    protocol: int
    firmware: str
    queue_capacity: int
    time_scale: float  # simulated seconds per wall second (1.0 on a real board)


def find_port_by_usb(identity: str) -> str:
    """Serial port path of the USB device ``"VID:PID[:SERIAL]"`` (hex ids), via pyserial's list."""
    parts = identity.split(":")
    if len(parts) not in (2, 3):
        raise BoardNotFound(f"USB identity {identity!r}: expected VID:PID or VID:PID:SERIAL (hex)")
    try:
        vid, pid = int(parts[0], 16), int(parts[1], 16)
    except ValueError:
        raise BoardNotFound(f"USB identity {identity!r}: VID and PID must be hex numbers") from None
    ports = list(serial.tools.list_ports.comports())
    for info in ports:
        if info.vid == vid and info.pid == pid and (len(parts) == 2 or info.serial_number == parts[2]):
            return str(info.device)
    seen = ", ".join(f"{i.device} ({i.vid or 0:04x}:{i.pid or 0:04x})" for i in ports) or "none"
    raise BoardNotFound(f"no serial port for USB device {identity}; serial ports present: {seen}")


class EventRoutes:
    """Board events by consumer: :meth:`route` gives a consumer its own queue for some event types (a probe stream's
    PROBE_SAMPLES while the wavemaker waits for RUN_DONE on ``events``); everything else goes to ``events``.
    A routed type never reaches ``events``, so a consumer that drains or filters ``events`` (the wavemaker's run
    does both) cannot eat another's frames."""

    events: queue.Queue[p.Frame]
    _routes: dict[int, queue.Queue[p.Frame]]
    _routes_lock: threading.Lock

    def route(self, types: set[int]) -> queue.Queue[p.Frame]:
        """A new queue receiving every later event whose type is in ``types`` (instead of ``events``), until
        :meth:`unroute`; DriverError if another consumer routes one of them already."""
        q: queue.Queue[p.Frame] = queue.Queue()
        with self._routes_lock:
            taken = sorted(t for t in types if t in self._routes)
            if taken:
                raise DriverError(f"board events {[hex(t) for t in taken]} are already routed to another consumer")
            for t in types:
                self._routes[int(t)] = q
        return q

    def unroute(self, q: queue.Queue[p.Frame]) -> None:
        """Events routed to ``q`` go to ``events`` again."""
        with self._routes_lock:
            for t in [t for t, r in self._routes.items() if r is q]:
                del self._routes[t]

    def _deliver(self, frame: p.Frame) -> None:
        with self._routes_lock:
            q = self._routes.get(frame.type)
        (q if q is not None else self.events).put(frame)


class SerialLink(EventRoutes):
    """Request/response link with heartbeats.  ``port`` is a path, ``"sim"`` or ``None`` with ``usb``."""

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
            raise BoardNotFound("no port given: pass a serial port path, 'sim' or a USB identity")
        self.requested_port, self.usb, self.baudrate = port, usb, baudrate
        self.timeout_s, self.heartbeat_s, self.watchdog_ms = timeout_s, heartbeat_s, watchdog_ms
        self.sim_options = sim
        self.sim: SimulatedBoard | None = None
        self.info: BoardInfo | None = None
        self.events: queue.Queue[p.Frame] = queue.Queue()
        self._routes: dict[int, queue.Queue[p.Frame]] = {}
        self._routes_lock = threading.Lock()
        self._hb_users: set[str] = set()  # who wants heartbeats now (start_heartbeat / stop_heartbeat)
        self._hb_lock = threading.Lock()
        self.bad_frames_received = 0
        self._ser: serial.Serial | UnixSocketPort | None = None
        self._seq = 0
        self._pending: dict[int, tuple[threading.Event, list[p.Frame]]] = {}
        self._lock = threading.Lock()
        self._write_lock = threading.Lock()
        self._stop = threading.Event()
        self._reader: threading.Thread | None = None
        self._hb: threading.Thread | None = None
        self._hb_on = threading.Event()
        self._lost: str | None = None
        self.tx_gap_max_s = 0.0  # longest time between two frames sent while heartbeats were on (the watchdog's view)
        self._last_tx = 0.0

    # --- connection ----------------------------------------------------------------------
    def open(self) -> BoardInfo:
        """Open the port, say HELLO, check the protocol version and set the watchdog."""
        if self.requested_port == "sim":
            if self.sim is None:
                self.sim = SimulatedBoard(self.sim_options)
            path = self.sim.port
        elif self.requested_port is not None:
            path = self.requested_port
        else:
            assert self.usb is not None
            path = find_port_by_usb(self.usb)
        try:
            self._ser = open_port(path, self.baudrate, 0.02, 2.0)
        except (serial.SerialException, OSError) as exc:
            raise BoardNotFound(f"no board at {path}: {exc}") from None
        self._lost = None
        self._stop.clear()
        self._reader = threading.Thread(target=self._read_loop, name=f"serial-{path}", daemon=True)
        self._reader.start()
        hello_s = max(self.timeout_s, HELLO_TIMEOUT_S)  # a board (or simulator) just started may answer late
        try:
            data = self.request(p.Cmd.HELLO, timeout_s=hello_s)
        except BoardTimeout:
            self.close()
            raise BoardNotFound(
                f"{path} is open but nothing answered HELLO within {hello_s:g} s (not a Tankside rig controller?)"
            ) from None
        proto, major, minor, cap, scale = struct.unpack("<BBBHI", data)
        if proto != p.PROTOCOL_VERSION:
            self.close()
            raise ProtocolError(f"board at {path} speaks protocol {proto}, host speaks {p.PROTOCOL_VERSION}")
        self.info = BoardInfo(path, proto, f"{major}.{minor}", cap, scale / 1000.0)
        self.set_config(p.ConfigKey.WATCHDOG_MS, self.board_ms(self.watchdog_ms))
        return self.info

    def board_ms(self, wall_ms: float) -> int:
        """A wall-clock duration in board milliseconds (scaled by the simulator's time scale)."""
        scale = self.info.time_scale if self.info else 1.0
        return round(wall_ms * scale)

    def close(self) -> None:
        """Stop heartbeats (every user's), close the port and end a simulator this link started."""
        with self._hb_lock:
            self._hb_users.clear()
        self.stop_heartbeat()
        self._stop.set()
        if self._reader is not None:
            self._reader.join(timeout=2)
            self._reader = None
        if self._ser is not None:
            self._ser.close()
            self._ser = None
        if self.sim is not None:
            self.sim.close()
            self.sim = None

    def reconnect(self, attempts: int = 3, delay_s: float = 0.3) -> BoardInfo:
        """Close and reopen the port (the simulator keeps running), retrying ``attempts`` times."""
        sim, self.sim = self.sim, None
        self.close()
        self.sim = sim
        last: Exception | None = None
        for _ in range(attempts):
            try:
                return self.open()
            except BoardNotFound as exc:
                last = exc
                time.sleep(delay_s)
        raise BoardNotFound(f"reconnect failed after {attempts} attempts: {last}")

    def __enter__(self) -> SerialLink:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- traffic -------------------------------------------------------------------------
    def _read_loop(self) -> None:
        reader = p.FrameReader()
        while not self._stop.is_set():
            try:
                assert self._ser is not None
                chunk = self._ser.read(max(1, self._ser.in_waiting))
            except (serial.SerialException, OSError, TypeError) as exc:
                self._lost = f"serial port lost: {exc}"
                with self._lock:
                    for ev, _ in self._pending.values():
                        ev.set()
                return
            for item in reader.feed(chunk):
                if isinstance(item, p.BadFrame):
                    self.bad_frames_received += 1
                    continue
                if item.type & p.RESPONSE_BIT and item.type < 0xC0:
                    with self._lock:
                        waiter = self._pending.get(item.seq)
                    if waiter is not None:
                        waiter[1].append(item)
                        waiter[0].set()
                else:
                    self._deliver(item)

    def send_raw(self, data: bytes) -> None:
        """Write raw bytes (tests use it to send corrupted frames)."""
        if self._ser is None:
            raise BoardNotFound("link is not open")
        with self._write_lock:
            now = time.monotonic()
            if self._hb_on.is_set() and self._last_tx:
                self.tx_gap_max_s = max(self.tx_gap_max_s, now - self._last_tx)
            self._last_tx = now
            try:
                self._ser.write(data)
            except (serial.SerialException, OSError) as exc:
                self._lost = f"serial port {self._ser.port} lost: {exc}"
                raise BoardNotFound(self._lost) from None

    def request(self, cmd: int, payload: bytes = b"", *, timeout_s: float | None = None, check: bool = True) -> bytes:
        """Send a command; return the response data after the result byte.

        Raises :class:`CommandRefused` (result is not OK, when ``check``), :class:`BoardTimeout`.
        """
        if self._ser is None:
            raise BoardNotFound("link is not open")
        with self._lock:
            self._seq = (self._seq + 1) & 0xFF
            seq = self._seq
            waiter: tuple[threading.Event, list[p.Frame]] = (threading.Event(), [])
            self._pending[seq] = waiter
        try:
            self.send_raw(p.encode_frame(cmd, seq, payload))
            limit = self.timeout_s if timeout_s is None else timeout_s
            if not waiter[0].wait(limit) or not waiter[1]:
                if self._lost:
                    raise BoardNotFound(self._lost)
                name = p.Cmd(cmd).name if cmd in p.Cmd._value2member_map_ else hex(cmd)
                raise BoardTimeout(f"no answer to {name} from {self._ser.port} within {limit} s")
        finally:
            with self._lock:
                self._pending.pop(seq, None)
        resp = waiter[1][0]
        if not resp.payload:
            raise ProtocolError(f"empty response to command 0x{cmd:02x}")
        result = resp.payload[0]
        if check and result != p.Result.OK:
            rname = p.Result(result).name if result in p.Result._value2member_map_ else str(result)
            raise CommandRefused(f"board refused {p.Cmd(cmd).name}: {rname}", result)
        return resp.payload[1:]

    def set_config(self, key: p.ConfigKey, value: int) -> None:
        try:
            self.request(p.Cmd.SET_CONFIG, p.pack_config(key, value))
        except CommandRefused as exc:
            raise CommandRefused(
                f"board refused {key.name} = {value}: {p.Result(exc.result).name}", exc.result
            ) from None

    def get_config(self, key: p.ConfigKey) -> int:
        """The board's value of ``key`` (CommandRefused when this firmware does not know it)."""
        data = self.request(p.Cmd.GET_CONFIG, struct.pack("<B", int(key)))
        if len(data) != 4:
            raise ProtocolError(f"GET_CONFIG {key.name}: {len(data)} data bytes, expected 4")
        return int(struct.unpack("<i", data)[0])

    def status(self) -> p.Status:
        return p.Status.unpack(self.request(p.Cmd.STATUS))

    def wait_event(self, types: set[int], timeout_s: float) -> p.Frame:
        """Next board event whose type is in ``types`` (others are dropped); BoardTimeout if none."""
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise BoardTimeout(f"no {sorted(types)} event within {timeout_s:.1f} s")
            try:
                ev = self.events.get(timeout=min(left, 0.1))
            except queue.Empty:
                if self._lost:
                    raise BoardNotFound(self._lost) from None
                continue
            if ev.type in types:
                return ev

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
        """Stream a schedule in this thread (:func:`~.streaming.stream_segments`); returns once END is sent."""
        return stream_segments(
            self,
            segments,
            queue_capacity,
            poll_s=poll_s,
            progress=progress,
            on_start=on_start,
            ends_us=ends_us,
            start_at=start_at,
        )

    # --- heartbeats ----------------------------------------------------------------------
    @property
    def lost(self) -> str | None:
        """Why the port was lost (its reader or a write failed), or None while it works."""
        return self._lost

    def link_stats(self) -> dict[str, float]:
        """``tx_gap_max_ms``: the longest the board went without a frame while heartbeats were on, since they were
        last started (the watchdog fires past WATCHDOG_MS)."""
        return {"tx_gap_max_ms": round(self.tx_gap_max_s * 1000, 2)}

    def start_heartbeat(self, user: str = "") -> None:
        """Heartbeats on for ``user`` (the default user ``""``: the board's one job — a run, a calibration; a
        recording's probe stream is another), until that user stops them; :meth:`link_stats` counts from here."""
        with self._hb_lock:
            self._hb_users.add(user)
            self.tx_gap_max_s, self._last_tx = 0.0, 0.0
            self._hb_on.set()
            if self._hb is None or not self._hb.is_alive():
                self._hb = threading.Thread(target=self._hb_loop, name="heartbeat", daemon=True)
                self._hb.start()

    def stop_heartbeat(self, user: str = "") -> None:
        """``user`` no longer needs heartbeats; they stop once no user is left."""
        with self._hb_lock:
            self._hb_users.discard(user)
            if self._hb_users:
                return
            self._hb_on.clear()
            if self._hb is not None:
                self._hb.join(timeout=2)
                self._hb = None

    def _hb_loop(self) -> None:
        """HEARTBEAT every ``heartbeat_s`` on a fixed schedule, without waiting for the answers (a slow answer must
        not delay the next beat: the watchdog counts frames the board receives)."""
        next_at = time.monotonic()
        while self._hb_on.is_set() and not self._stop.is_set():
            with self._lock:
                self._seq = (self._seq + 1) & 0xFF
                seq = self._seq
            try:
                self.send_raw(p.encode_frame(p.Cmd.HEARTBEAT, seq))
            except Exception:
                pass
            next_at += self.heartbeat_s
            delay = next_at - time.monotonic()
            if delay < 0:  # late (starved): beat again at once and keep the period from now
                next_at, delay = time.monotonic(), 0.0
            time.sleep(delay)

    def probe_stream(
        self, seconds: float, rate_hz: int = 100, channels: Sequence[int] = (0,), *, timeout_s: float | None = None
    ) -> ProbeSamples:
        """``seconds`` of board time of the probe ADC channels at ``rate_hz`` (:func:`~.probe_stream.probe_stream`);
        ``times, counts = link.probe_stream(...)`` unpacks board times (s) and counts (N, C)."""
        return probe_stream(self, seconds, rate_hz, channels, timeout_s=timeout_s)

    def describe(self) -> dict[str, Any]:
        """JSON-able summary for ``tankside devices`` and the station."""
        return {
            "port": self.info.port if self.info else None,
            "firmware": self.info.firmware if self.info else None,
            "simulated": self.sim is not None,
        }
