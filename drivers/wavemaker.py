"""The stepper-plunger wavemaker on the rig-controller firmware.

``Wavemaker.run(plan)`` checks the plan against the rig limits again (nothing that failed a check is
ever sent), configures the firmware's own limits from the rig, preloads the ring buffer, starts the
motion (and the camera trigger, on the same tick), streams the rest with flow control while
heartbeats feed the watchdog, and waits for the board to report the end of the run or a fault.
"""

from __future__ import annotations

import math
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from tankside.pipeline.wavemaker.plan_limits import check_plan
from tankside.pipeline.wavemaker.rig import WavemakerRig
from tankside.pipeline.wavemaker.step_schedule import StepPlan

from . import protocol as p
from .base import Device, DeviceState
from .errors import BoardFault, BoardNotFound, BoardTimeout, CommandRefused, DeviceStopped, DriverError, ProtocolError
from .serial_link import SerialLink
from .streaming import StreamReport, segment_ends_us

if TYPE_CHECKING:
    from .link_process import ProcessLink


#: Failures on the host's side of the link (no answer, a bad frame, the link gone): not the board's faults, not a
#: refusal; the device's state says so after a run that ended by one (:meth:`Wavemaker._link_failed`).
LINK_FAILURES = (BoardTimeout, ProtocolError, BoardNotFound)


@dataclass(frozen=True)
class TriggerSettings:
    """Camera trigger: frame rate (Hz) and pulse width (µs); ``max_pulses`` 0 = until stopped."""

    fps_hz: float = 125.0
    width_us: int = 1000
    max_pulses: int = 0


@dataclass(frozen=True)
class TriggerTiming:
    psc: int
    arr: int
    actual_hz: float
    width_ticks: int


@dataclass(frozen=True)
class RunReport:
    """What the board reported: steps executed, final position (micro-steps), board times (µs)."""

    executed_steps: int
    final_position_steps: int
    start_us: int
    last_step_us: int
    trigger_pulses: int
    trigger: TriggerTiming | None


class Wavemaker(Device):
    """A wavemaker on a :class:`SerialLink`; ``stop()`` (the station's e-stop) sends ESTOP."""

    kind = "wavemaker"

    def __init__(self, link: SerialLink | ProcessLink, rig: WavemakerRig, name: str = "wavemaker") -> None:
        super().__init__(name)
        self.link, self.rig = link, rig
        self._board_ceiling_hz: float | None = None  # read from the board on first use
        self.last_stream: StreamReport | None = None  # flow-control figures of the last run (queue level)
        self._halted = threading.Event()
        self._ready: tuple[StepPlan, TriggerTiming | None] | None = None  # the plan ready() armed the board for
        self.last_link_stats: dict[str, float] = {}  # the link's figures over the last run (longest gap between frames)
        self._prepared: tuple[StepPlan, list[tuple[int, ...]], list[int]] | None = None  # last plan's segments, ends
        self.runs_started = 0  # plans this device has started to play, for any caller (a page's Start, a recording)

    @property
    def simulated(self) -> bool:
        return self.link.sim is not None

    def board_max_step_rate_hz(self) -> float:
        """The board's own step-rate ceiling (Hz; 0 = none, or firmware that does not report one)."""
        if self._board_ceiling_hz is None:
            try:
                self._board_ceiling_hz = float(max(self.link.get_config(p.ConfigKey.BOARD_MAX_STEP_RATE_HZ), 0))
            except CommandRefused:
                self._board_ceiling_hz = 0.0
        return self._board_ceiling_hz

    @property
    def board_ceiling_read(self) -> bool:
        """Whether :meth:`board_max_step_rate_hz` has been read from the board (so :meth:`limits` needs no I/O)."""
        return self._board_ceiling_hz is not None

    def limits(self) -> WavemakerRig:
        """The rig's limits with the step rate lowered to the board's ceiling when that is slower."""
        ceiling = self.board_max_step_rate_hz()
        if ceiling and ceiling < self.rig.max_step_rate_hz:
            return replace(self.rig, max_step_rate_hz=ceiling)
        return self.rig

    def check(self, plan: StepPlan) -> None:
        """:func:`check_plan` against :meth:`limits` (PlanLimitError naming the board when its ceiling binds)."""
        lim = self.limits()
        check_plan(
            plan,
            lim,
            "step rate" if lim is self.rig else f"step rate (this board steps at most {lim.max_step_rate_hz:g} Hz)",
        )

    def configure(self) -> None:
        """Send the rig's limits to the firmware (it enforces them again on its own); the step-rate limit is
        the slower of the rig's and the board's ceiling (:meth:`limits`)."""
        r, s = self.limits(), self.rig.step_mm
        self.link.set_config(p.ConfigKey.MAX_STEP_RATE_HZ, math.floor(r.max_step_rate_hz))
        self.link.set_config(p.ConfigKey.TRAVEL_MIN_STEPS, math.ceil(r.travel_min_mm / s - 1e-9))
        self.link.set_config(p.ConfigKey.TRAVEL_MAX_STEPS, math.floor(r.travel_max_mm / s + 1e-9))
        self.link.set_config(p.ConfigKey.HOMING_INTERVAL_US, max(1, round(s / r.homing_speed_mm_s * 1e6)))
        self.link.set_config(p.ConfigKey.HOMING_MAX_STEPS, round(r.homing_max_travel_mm / s))

    def arm(self) -> None:
        """Clear a board fault and allow motion; refused while the e-stop input is active."""
        try:
            self.link.request(p.Cmd.ARM)
        except CommandRefused as exc:
            if exc.result == p.Result.ESTOP_ACTIVE:
                self._set_state(DeviceState.STOPPED, "e-stop input active")
                raise DeviceStopped("wavemaker: the e-stop input is active; release it, then re-arm") from None
            raise
        self._set_state(DeviceState.OK)

    def home(self, timeout_s: float = 120.0) -> int:
        """Home against the limit switch; returns the position after homing (0)."""
        self.link.start_heartbeat()
        try:
            self.link.request(p.Cmd.HOME)
            ev = self.link.wait_event({p.Evt.HOME_DONE, p.Evt.FAULT}, timeout_s)
        finally:
            self.link.stop_heartbeat()
        self._raise_if_fault(ev)
        return int(struct.unpack_from("<i", ev.payload, 1)[0])

    def set_trigger(self, t: TriggerSettings | None) -> TriggerTiming | None:
        """Arm the camera trigger to start with the next START (eq. 2.12 timing from the board)."""
        enable = 0 if t is None else 1
        fps_mhz = 0 if t is None else round(t.fps_hz * 1000)
        width = 0 if t is None else t.width_us
        payload = struct.pack("<IIBI", fps_mhz, width, enable, 0 if t is None else t.max_pulses)
        try:
            data = self.link.request(p.Cmd.TRIGGER, payload)
        except CommandRefused as exc:
            raise DriverError(
                f"trigger {t} refused by the board: {p.Result(exc.result).name} "
                "(pulse width must be shorter than the frame period)"
            ) from None
        if t is None:
            return None
        psc, arr, mhz, ticks = struct.unpack("<HHII", data)
        return TriggerTiming(psc, arr, mhz / 1000.0, ticks)

    def _raise_if_fault(self, ev: p.Frame) -> None:
        if ev.type == p.Evt.FAULT:
            code = p.Fault(ev.payload[0])
            self._set_state(DeviceState.STOPPED, f"board fault {code.name}")
            raise BoardFault(
                f"wavemaker stopped by the board: {code.name} at position "
                f"{struct.unpack_from('<i', ev.payload, 1)[0]} steps",
                code,
            )

    def run(
        self,
        plan: StepPlan,
        trigger: TriggerSettings | None = None,
        progress: Callable[[int, int], None] | None = None,
        timeout_s: float | None = None,
        on_start: Callable[[int, float], None] | None = None,
        start_at: float | None = None,
    ) -> RunReport:
        """Play ``plan``; returns the board's report or raises BoardFault / PlanLimitError / DeviceStopped.
        ``on_start(start_us, at)`` is called once the board has started (board µs; ``time.monotonic()`` s of the
        START answer); ``start_at``
        (``time.monotonic()`` s) starts it on that tick, armed and preloaded beforehand."""
        if self._ready is not None and self._ready[0] is plan:
            segs, timing = self.prepare(plan), self._ready[1]
        else:
            segs, timing = self.ready(plan, trigger)
        self._ready = None
        link = self.link
        while not link.events.empty():
            link.events.get_nowait()
        capacity = link.info.queue_capacity if link.info else 512
        self._halted.clear()
        link.start_heartbeat()
        self._set_state(DeviceState.BUSY, "running a plan")
        self.runs_started += 1
        try:
            try:
                assert self._prepared is not None
                self.last_stream = link.play(
                    segs, capacity, progress=progress, on_start=on_start, ends_us=self._prepared[2], start_at=start_at
                )
            except BoardFault as exc:
                self._set_state(DeviceState.STOPPED, f"board fault {p.Fault(exc.fault).name}")
                raise
            except LINK_FAILURES as exc:
                self._link_failed(exc)
                raise
            except DriverError:  # DeviceStopped (a STOP), a refusal: the run is over, the device usable
                self._idle()
                raise
            start_us = self.last_stream.start_us
            scale = link.info.time_scale if link.info else 1.0
            late = max(0.0, (start_at or 0.0) - time.monotonic())
            wait = timeout_s if timeout_s is not None else plan.duration_us / 1e6 / scale + 5.0 + late
            try:
                ev = self._wait_end(wait)
                self._raise_if_fault(ev)
                executed, pos, last = struct.unpack("<IiQ", ev.payload)
                pulses = link.status().trigger_pulses
            except LINK_FAILURES as exc:  # no end of run heard, or the link went meanwhile
                self._link_failed(exc)
                raise
        finally:
            self.last_link_stats = self._stats()
            link.stop_heartbeat()
        self._idle()
        return RunReport(executed, pos, start_us, last, pulses, timing)

    def ready(
        self, plan: StepPlan, trigger: TriggerSettings | None = None
    ) -> tuple[list[tuple[int, ...]], TriggerTiming | None]:
        """Everything before the motion: check, segments, the board's limits, an empty queue, the start position,
        ARM, the trigger.  :meth:`run` of the same plan then only streams (a recording readies the board before
        its pre-roll so the motion starts on the tick)."""
        self.check(plan)
        segs = self.prepare(plan)
        if not segs:
            raise DriverError("plan has no segments")
        link = self.link
        try:
            self.configure()
            link.request(p.Cmd.STOP)
            link.request(p.Cmd.CLEAR)
            self._check_start(plan, link.status().position_steps)
            self.arm()
            timing = self.set_trigger(trigger)
        except LINK_FAILURES as exc:
            self._link_failed(exc)
            raise
        self._ready = (plan, timing)
        return segs, timing

    def _check_start(self, plan: StepPlan, at_steps: int) -> None:
        """Plans move relative to where the plunger is; refuse one that would leave the travel from here (after a
        fault the plunger may be off its home) before anything is queued."""
        if plan.position_steps.size == 0:
            return
        r, s = self.limits(), self.rig.step_mm
        lo = (at_steps + int(plan.position_steps.min())) * s
        hi = (at_steps + int(plan.position_steps.max())) * s
        for name, value, limit, bad in (
            ("travel_max_mm", hi, r.travel_max_mm, hi > r.travel_max_mm + 1e-9),
            ("travel_min_mm", lo, r.travel_min_mm, lo < r.travel_min_mm - 1e-9),
        ):
            if bad:
                raise DriverError(
                    f"wavemaker: the plunger is at {at_steps * s:.3f} mm, so the plan would reach "
                    f"{value:.3f} mm, beyond {name} = {limit:g} mm: home it first (Home on the "
                    "Wavemaker page), nothing was sent"
                )

    def prepare(self, plan: StepPlan) -> list[tuple[int, ...]]:
        """The plan's APPEND segments (fitting them takes about a second per 10 s of plan): made once per plan
        and kept, so a run started later (the end of a recording's pre-roll, the page's Start) starts at once."""
        cached = self._prepared
        if cached is not None and cached[0] is plan:
            return cached[1]
        segs = [tuple(s) for s in plan.segments()]
        self._prepared = (plan, segs, segment_ends_us(segs))
        return segs

    def _stats(self) -> dict[str, float]:
        try:
            return self.link.link_stats()
        except DriverError:
            return {}

    def _idle(self) -> None:
        if self.state == DeviceState.BUSY:  # an e-stop that came meanwhile keeps STOPPED
            self._set_state(DeviceState.OK)

    def _link_failed(self, exc: DriverError) -> None:
        """A run or its preparation ended by the host's side of the link, not by the board (no answer in time, an
        undecodable frame, the link gone): the device says so (LOST when the link is gone, DEGRADED otherwise)
        until the next ARM succeeds. An e-stop that came meanwhile keeps STOPPED."""
        if self.state in (DeviceState.STOPPED, DeviceState.CLOSED):
            return
        lost = isinstance(exc, BoardNotFound)
        self._set_state(DeviceState.LOST if lost else DeviceState.DEGRADED, f"last run failed: {exc}")

    def _wait_end(self, wait_s: float) -> p.Frame:
        """The board's RUN_DONE or FAULT event; DeviceStopped once :meth:`halt` has stopped the run."""
        deadline = time.monotonic() + wait_s
        while True:
            try:
                return self.link.wait_event(
                    {p.Evt.RUN_DONE, p.Evt.FAULT}, min(0.2, max(deadline - time.monotonic(), 0.01))
                )
            except BoardTimeout:
                if self._halted.is_set():
                    self._idle()
                    raise DeviceStopped("wavemaker run stopped by the host (STOP) before the plan's end") from None
                if time.monotonic() >= deadline:
                    raise BoardTimeout(f"no end of the run from the board within {wait_s:.1f} s") from None

    def halt(self) -> None:
        """Stop a run now without an emergency stop (board STOP: no fault, the device stays usable), e.g. at the
        end of a recording shorter than its plan; :meth:`run` then raises DeviceStopped."""
        self._halted.set()
        try:
            self.link.request(p.Cmd.STOP, timeout_s=1.0)
        except DriverError:
            pass

    def _halt(self) -> None:
        try:
            self.link.request(p.Cmd.ESTOP, timeout_s=0.5)
        except DriverError:
            pass
