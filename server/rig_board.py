"""The rig's controller board: one serial link, the wavemaker and the probe rail on it — for the station and the CLI.

The link opens on first use (``[serial] port``: a device path, or ``"sim"``, which starts the firmware
simulator on a Unix-socket cable) in its own process (:class:`~tankside.drivers.link_process.ProcessLink`), so
heartbeats and segment streaming never wait for the HTTP server, previews or the live reconstruction.
Opening puts the real drivers into the rig's device registry in place of their simulated placeholders, so
the emergency stop (``registry.stop_all``) reaches them: both send ESTOP to the board, which halts the
plunger, the trigger and a probe calibration at once.  A placeholder that was e-stopped hands its state on:
the driver that takes its place starts stopped, and nothing moves until the devices are re-armed.

The board does one job at a time (a wavemaker run, a probe calibration, homing, a recording's wave);
:meth:`Board.start_job` refuses a second one.  Simulator speed (simulated seconds per wall second) comes
from ``app.state.board_sim`` (tests) or the environment variable ``TANKSIDE_SIM_SPEED`` (default 1).
The station builds one :class:`Board` (``Station.board``); ``tankside record`` and ``tankside wavemaker
run`` build one from the same rig TOML (:meth:`Board.for_config`).
"""

from __future__ import annotations

import dataclasses
import logging
import os
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fastapi import HTTPException, Request
from tankside.pipeline.wavemaker.rig import WavemakerRig

from ..drivers import protocol as p
from ..drivers.base import Device, DeviceState
from ..drivers.errors import DeviceStopped, DriverError
from ..drivers.link_process import ProcessLink
from ..drivers.probe_stream import ProbeStreamer
from ..drivers.registry import DeviceRegistry
from ..drivers.sim_board import SimOptions
from ..drivers.wavemaker import Wavemaker
from .config import RigConfig
from .station import Station, get_station

if TYPE_CHECKING:
    from tankside.sessions.recording.runner import RunDevices

log = logging.getLogger(__name__)
_create_lock = threading.Lock()


def config_rig(config: RigConfig) -> WavemakerRig:
    """The wavemaker rig (drive and limits) of a rig TOML's ``[wavemaker]`` table."""
    cfg: Any = config.wavemaker  # a model generated from WavemakerRig's fields
    rig = cfg.rig()
    assert isinstance(rig, WavemakerRig)
    return rig


class BoardUnavailable(DriverError):
    """The board could not be opened (the message names the port)."""


MOTION = frozenset({p.Cmd.ARM, p.Cmd.START, p.Cmd.APPEND, p.Cmd.HOME, p.Cmd.CAL_START})


class GuardedLink(ProcessLink):
    """The board's link with the station's e-stop latch: once set (by either device's ``stop()``, before
    ESTOP is sent), no command that arms or moves is sent until the devices are re-armed — so a job
    that was between two commands when the e-stop came cannot re-arm the board behind it."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.latched = threading.Event()

    def request(self, cmd: int, payload: bytes = b"", *, timeout_s: float | None = None, check: bool = True) -> bytes:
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
        """After a run that ended without a board fault: no longer busy (a host-side error has already left it
        degraded or lost, drivers/wavemaker.py)."""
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
    """The board of one rig (see module docstring)."""

    def __init__(
        self, config: RigConfig, registry: DeviceRegistry, sim: SimOptions, on_change: Callable[[], None] | None = None
    ) -> None:
        self.config, self.registry, self.sim, self.on_change = config, registry, sim, on_change
        self._lock = threading.Lock()
        self.link: GuardedLink | None = None
        self.wavemaker: StationWavemaker | None = None
        self.rail: ProbeRail | None = None
        self._job: threading.Thread | None = None
        self._released: threading.Thread | None = None  # a job that freed the board before its thread ended
        self.job_kind = ""
        self.jobs: dict[str, dict[str, Any]] = {}  # page state per job kind ("wavemaker", "probes")

    @classmethod
    def for_config(
        cls, config: RigConfig, sim: SimOptions | None = None, port: str | None = None, usb: str | None = None
    ) -> Board:
        """A board with its own registry, as the CLI builds it from ``--config`` (``None`` options: speed 1);
        ``port`` or ``usb`` (``VID:PID[:SERIAL]``) name the board instead of the rig file's ``[serial] port``."""
        if port is not None or usb is not None:
            serial = config.serial.model_copy(update={"port": port if port is not None else f"usb:{usb}"})
            config = config.model_copy(update={"serial": serial})
        return cls(config, DeviceRegistry(), sim or SimOptions())

    def open(self) -> tuple[StationWavemaker, ProbeRail]:
        """Open the link once (:class:`BoardUnavailable` naming the port) and register the drivers."""
        with self._lock:
            if (
                self.wavemaker is not None
                and self.rail is not None
                and self.link is not None
                and self.link.info is not None
            ):
                return self.wavemaker, self.rail
            cfg = self.config
            rig = config_rig(cfg)
            port = cfg.serial.port
            usb = port[4:] if port.startswith("usb:") else None  # "usb:VID:PID[:SERIAL]": find it by identity
            sim = self.sim
            if cfg.serial.sim_trigger_out:  # the simulated board's trigger line wired to simulated cameras
                sim = dataclasses.replace(sim, trigger_out=tuple(cfg.serial.sim_trigger_out))
            link = GuardedLink(
                None if usb else port, usb=usb, baudrate=cfg.serial.baud, watchdog_ms=rig.watchdog_ms, sim=sim
            )
            try:
                link.open()
            except DriverError as exc:
                link.close()
                raise BoardUnavailable(f"rig controller at {cfg.serial.port!r}: {exc}") from None
            self.link = link
            self.wavemaker = StationWavemaker(link, rig)
            try:
                self.wavemaker.board_max_step_rate_hz()  # read once now: planning uses it without I/O
            except DriverError:
                pass  # asked again on the next check, which then reports the link
            self.rail = ProbeRail(link)
            for dev in (self.wavemaker, self.rail):
                old = self.registry.replace(dev)
                if old is not None and old.state == DeviceState.STOPPED:
                    dev.stop()  # e-stopped before the board was connected: stays stopped until re-armed
            if self.on_change is not None:
                self.on_change()
            return self.wavemaker, self.rail

    def connect(self) -> tuple[StationWavemaker, ProbeRail]:
        """:meth:`open` for a route: HTTP 503 naming the port when the board cannot be opened."""
        try:
            return self.open()
        except BoardUnavailable as exc:
            raise HTTPException(503, str(exc)) from None

    def close(self) -> None:
        """Close the link (its process and a simulator it started end with it)."""
        with self._lock:
            if self.link is not None:
                self.link.close()
            self.link = None

    def run_devices(
        self, wavemaker: bool, cameras: Callable[[Any], Any] | None = None, interlock: Callable[[], str] | None = None
    ) -> RunDevices:
        """The devices a recording drives on this rig (:class:`BoardUnavailable` when the board cannot open):
        this board's wavemaker when ``wavemaker``, the given camera source (``None``: the virtual flume's), the
        rig's e-stop as the interlock (``interlock``, or this board's own :meth:`stopped`) and, when the run uses
        the board, its probe stream as the run's probes (:func:`board_probe_source`)."""
        from tankside.sessions.recording.runner import RunDevices

        wm = self.open()[0] if wavemaker else None
        link = self.link
        pid = link.sim.pid if wm is not None and link is not None and link.sim is not None else None
        streaming = link if wm is not None else None  # a run without the board's job keeps off its link

        def probes(water: Any, data_dir: Path) -> Any:
            return board_probe_source(streaming, water, data_dir)

        return RunDevices(
            wavemaker=wm,
            cameras=cameras,
            interlock=interlock or self.stopped,
            board_pid=pid,
            release=self.release_job,
            probes=probes,
        )

    def home(
        self,
        done: Callable[[str, str], None],
        timeout_s: float = 120.0,
        before_start: Callable[[], None] | None = None,
    ) -> None:
        """Home the axis against its limit switch as the board's job (409 while another job runs): a fault
        (UNDERRUN, WATCHDOG, TRAVEL…) is cleared on the board, the drivers leave STOPPED, and the position is 0
        again, so a new routine starts without restarting the station.  ``done(state, message)`` reports the
        end: ``homed`` or ``failed``; ``before_start()`` runs once the job is accepted, before it can end.  The
        caller refuses it while the emergency stop is latched."""
        wm, rail = self.open()

        def job() -> None:
            try:
                wm.rearm()
                rail.rearm()
                wm.configure()
                wm.arm()
                pos = wm.home(timeout_s)
            except DriverError as exc:
                done("failed", f"homing failed: {exc}")
                return
            finally:
                wm.settle()
            done("homed", f"homed: position {pos} steps")

        self.start_job("homing", job, before_start)

    def stopped(self) -> str:
        """What is e-stopped on this board (``""`` when nothing is): motion must not start."""
        for dev in (self.wavemaker, self.rail):
            if dev is not None and dev.state == DeviceState.STOPPED:
                return f"{dev.name} is stopped ({dev.health()['detail']})"
        return ""

    def rig(self) -> WavemakerRig:
        """The limits plans are made and checked against: the station's rig, with the step rate lowered to the
        board's own ceiling once the board is connected (``Wavemaker.limits``)."""
        wm, link = self.wavemaker, self.link
        if wm is not None and link is not None and link.info is not None and wm.board_ceiling_read:
            return wm.limits()
        return config_rig(self.config)

    @property
    def job_thread(self) -> threading.Thread | None:
        """The thread of the job started last."""
        return self._job

    @property
    def busy(self) -> bool:
        job = self._job
        return job is not None and job.is_alive() and job is not self._released

    def release_job(self) -> None:
        """Called from the running job's own thread: the board is free although the thread goes on (a recording
        making its products after the motion and the trigger ended)."""
        with self._lock:
            if self._job is threading.current_thread():
                self._released = self._job

    def start_job(self, kind: str, target: Callable[[], None], before_start: Callable[[], None] | None = None) -> None:
        """Run ``target`` in a thread; 409 if the board is already doing something.  ``before_start()`` runs once
        the job is accepted and before its thread starts (a page's "started" state can never follow its end)."""
        with self._lock:
            if self.busy:
                raise HTTPException(409, f"the rig controller is busy with a {self.job_kind}; wait or stop it")
            if before_start is not None:
                before_start()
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
            return {"connected": False, "port": self.config.serial.port}
        return {
            "connected": True,
            "port": link.info.port,
            "firmware": link.info.firmware,
            "time_scale": link.info.time_scale,
            "simulated": link.sim is not None,
            "link_pid": link.pid,
            "link_nice": link.priority,
        }


def board_probe_source(link: Any, water: Any, data_dir: Path) -> Any:
    """A recording's probes from this board's stream (:class:`~tankside.sessions.recording.board_probes.BoardProbes`):
    counts in mm by the station's current probe calibrations under ``data_dir``, the simulator's probes in the run's
    simulated ``water`` (simulation only), the host-side model on the same water when the board cannot stream or
    ``link`` is None (a run that does not use the board: no plan), which the run then says."""
    from tankside.sessions.recording.board_probes import BoardProbes, channel_calibrations
    from tankside.sessions.recording.sim_rig import PROBE_POSITIONS_MM, SimProbes

    return BoardProbes(
        None if link is None or link.info is None else ProbeStreamer(link),
        calibrations=channel_calibrations(data_dir, len(PROBE_POSITIONS_MM)),
        water=water,
        positions_mm=PROBE_POSITIONS_MM,
        fallback=SimProbes(water, list(PROBE_POSITIONS_MM)),
    )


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
                st = get_station(request)
                board = st.board
                if board is None:
                    hub = st.hub
                    board = Board(
                        st.config,
                        st.registry,
                        _sim_options(request),
                        on_change=hub.check_health if hub is not None else None,
                    )
                    st.board = board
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


def start_homing(st: Station, board: Board, publish: Callable[..., Any], **starting: Any) -> None:
    """The Home button of a page: 409 while e-stopped (or the board busy), else the board's homing job.  Its start
    (``state="homing"`` and ``starting``) and its end (``idle`` when homed, ``failed`` otherwise) are published
    through the page's ``publish(**changes)``, in that order: the start before the job can end."""
    if st.estop_reason:
        raise HTTPException(409, f"{st.estop_reason}: re-arm the devices on the Setup page first")
    board.connect()

    def done(state: str, message: str) -> None:
        publish(state="idle" if state == "homed" else "failed", message=message, finished_at=time.time())
        if st.hub is not None:
            st.hub.check_health()

    board.home(done, before_start=lambda: publish(state="homing", started_at=time.time(), **starting))
