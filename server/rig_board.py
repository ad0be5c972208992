"""The station's rig-controller board: one serial link, the wavemaker and the probe rail on it.

The link opens on first use (``[serial] port``: a device path, or ``"sim"``, which starts the firmware
simulator on a pseudo-terminal).  Opening puts the real drivers into the station's device registry in
place of their simulated placeholders, so the emergency stop (``registry.stop_all``) reaches them:
both send ESTOP to the board, which halts the plunger, the trigger and a probe calibration at once.

The board does one job at a time (a wavemaker run or a probe calibration); :meth:`Board.start_job`
refuses a second one.  Simulator speed (simulated seconds per wall second) comes from
``app.state.board_sim`` (tests) or the environment variable ``TANKSIDE_SIM_SPEED`` (default 1).
"""

from __future__ import annotations

import logging
import os
import threading
from collections.abc import Callable
from typing import Any

from fastapi import HTTPException, Request

from ..drivers import protocol as p
from ..drivers.base import Device, DeviceState
from ..drivers.errors import DeviceStopped, DriverError
from ..drivers.serial_link import SerialLink
from ..drivers.sim_board import SimOptions
from ..drivers.wavemaker import Wavemaker
from ..pipeline.wavemaker_rig import WavemakerRig
from .station import Station, get_station

log = logging.getLogger(__name__)
_create_lock = threading.Lock()


def station_rig(station: Station) -> WavemakerRig:
    """The wavemaker rig (drive and limits) of the station's ``[wavemaker]`` configuration."""
    cfg: Any = station.config.wavemaker  # a model generated from WavemakerRig's fields
    rig = cfg.rig()
    assert isinstance(rig, WavemakerRig)
    return rig


MOTION = frozenset({p.Cmd.ARM, p.Cmd.START, p.Cmd.APPEND, p.Cmd.HOME, p.Cmd.CAL_START})


class GuardedLink(SerialLink):
    """The board's link with the station's e-stop latch: once set (by either device's ``stop()``, before
    ESTOP is sent), no command that arms or moves is sent until the devices are re-armed — so a job
    that was between two commands when the e-stop came cannot re-arm the board behind it."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.latched = threading.Event()

    def request(self, cmd: int, payload: bytes = b"", *, timeout_s: float | None = None,
                check: bool = True) -> bytes:
        if cmd in MOTION and self.latched.is_set():
            raise DeviceStopped(f"emergency stop (ESTOP) latched: {p.Cmd(cmd).name} not sent; re-arm the devices first")
        return super().request(cmd, payload, timeout_s=timeout_s, check=check)


class StationWavemaker(Wavemaker):
    """The wavemaker driver as the station holds it: e-stop latch, and closing it closes the link."""

    link: GuardedLink

    def _halt(self) -> None:
        self.link.latched.set()
        super()._halt()

    def rearm(self) -> None:
        super().rearm()
        self.link.latched.clear()

    def close(self) -> None:
        super().close()
        self.link.close()

    def settle(self) -> None:
        """After a run that ended without a board fault (done, or a host-side error): no longer busy."""
        if self.state == DeviceState.BUSY:
            self._set_state(DeviceState.OK)


class ProbeRail(Device):
    """The probe-calibration rail stepper on the same board; ``stop()`` sends ESTOP too."""

    kind = "probes"

    def __init__(self, link: GuardedLink, name: str = "probes") -> None:
        super().__init__(name)
        self.link = link

    def rearm(self) -> None:
        super().rearm()
        self.link.latched.clear()

    @property
    def simulated(self) -> bool:
        return self.link.sim is not None

    def set_busy(self, detail: str) -> None:
        self._set_state(DeviceState.BUSY, detail)

    def set_idle(self) -> None:
        if self.state == DeviceState.BUSY:
            self._set_state(DeviceState.OK)

    def _halt(self) -> None:
        self.link.latched.set()
        if self.link.info is None:
            return
        try:
            self.link.request(p.Cmd.ESTOP, timeout_s=0.5)
        except DriverError:
            pass


class Board:
    """The board of one station (see module docstring)."""

    def __init__(self, station: Station, sim: SimOptions) -> None:
        self.station, self.sim = station, sim
        self._lock = threading.Lock()
        self.link: SerialLink | None = None
        self.wavemaker: StationWavemaker | None = None
        self.rail: ProbeRail | None = None
        self._job: threading.Thread | None = None
        self.job_kind = ""
        self.jobs: dict[str, dict[str, Any]] = {}  # page state per job kind ("wavemaker", "probes")

    def connect(self) -> tuple[StationWavemaker, ProbeRail]:
        """Open the link once (DriverError → HTTP 503 naming the port) and register the drivers."""
        with self._lock:
            if self.wavemaker is not None and self.rail is not None and self.link is not None \
                    and self.link.info is not None:
                return self.wavemaker, self.rail
            cfg = self.station.config
            rig = station_rig(self.station)
            link = GuardedLink(cfg.serial.port, baudrate=cfg.serial.baud, watchdog_ms=rig.watchdog_ms,
                              sim=self.sim)
            try:
                link.open()
            except DriverError as exc:
                link.close()
                raise HTTPException(503, f"rig controller at {cfg.serial.port!r}: {exc}") from None
            self.link = link
            self.wavemaker = StationWavemaker(link, rig)
            try:
                self.wavemaker.board_max_step_rate_hz()  # read once now: planning uses it without I/O
            except DriverError:
                pass  # asked again on the next check, which then reports the link
            self.rail = ProbeRail(link)
            self.station.registry.replace(self.wavemaker)
            self.station.registry.replace(self.rail)
            if self.station.hub is not None:
                self.station.hub.check_health()
            return self.wavemaker, self.rail

    def rig(self) -> WavemakerRig:
        """The limits plans are made and checked against: the station's rig, with the step rate lowered to the
        board's own ceiling once the board is connected (``Wavemaker.limits``)."""
        wm, link = self.wavemaker, self.link
        if wm is not None and link is not None and link.info is not None and wm.board_ceiling_read:
            return wm.limits()
        return station_rig(self.station)

    @property
    def busy(self) -> bool:
        return self._job is not None and self._job.is_alive()

    def start_job(self, kind: str, target: Callable[[], None]) -> None:
        """Run ``target`` in a thread; 409 if the board is already doing something."""
        with self._lock:
            if self.busy:
                raise HTTPException(409, f"the rig controller is busy with a {self.job_kind}; wait or stop it")
            self.job_kind = kind
            self._job = threading.Thread(target=self._guard, args=(target,), name=f"board-{kind}", daemon=True)
            self._job.start()

    def _guard(self, target: Callable[[], None]) -> None:
        try:
            target()
        except Exception:  # the job reports its own errors; this only keeps the log
            log.exception("board job %s failed", self.job_kind)

    def wait(self, timeout_s: float) -> bool:
        """Wait for the running job (tests); True when none is running afterwards."""
        job = self._job
        if job is not None:
            job.join(timeout_s)
        return not self.busy

    def describe(self) -> dict[str, Any]:
        link = self.link
        if link is None or link.info is None:
            return {"connected": False, "port": self.station.config.serial.port}
        return {"connected": True, "port": link.info.port, "firmware": link.info.firmware,
                "time_scale": link.info.time_scale, "simulated": link.sim is not None}


def _sim_options(request: Request) -> SimOptions:
    given = getattr(request.app.state, "board_sim", None)
    if isinstance(given, SimOptions):
        return given
    try:
        speed = float(os.environ.get("TANKSIDE_SIM_SPEED", "1"))
    except ValueError:
        speed = 1.0
    return SimOptions(speed=speed)


def get_board(request: Request) -> Board:
    """Dependency: the station's :class:`Board` (created on first use, not yet connected)."""
    board = getattr(request.app.state, "board", None)
    if board is None:
        with _create_lock:
            board = getattr(request.app.state, "board", None)
            if board is None:
                board = Board(get_station(request), _sim_options(request))
                request.app.state.board = board
    assert isinstance(board, Board)
    return board


def public_state(s: dict[str, Any]) -> dict[str, Any]:
    """A job's page state without its private ``_`` fields (plans, stop events)."""
    return {k: v for k, v in s.items() if not k.startswith("_")}


def publish_job(st: Station, s: dict[str, Any], event_type: str, **changes: Any) -> dict[str, Any]:
    """Apply ``changes`` to a job's state ``s``, bump its revision and tell every page (event ``event_type``).

    Pages keep the highest revision they have seen, so a slow HTTP answer can never overwrite a newer event
    (a fast run may end before its start request is answered)."""
    s.update(changes)
    s["rev"] = int(s.get("rev", 0)) + 1
    st.publish({"type": event_type, **public_state(s)})
    return s
