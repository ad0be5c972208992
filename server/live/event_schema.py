"""The live events' schema: one typed description of every message on ``/api/events``, for the server and the pages.

Each event type is a :class:`~typing.TypedDict` below; :data:`EVENTS` maps the ``type`` field to it. The station
checks what it sends against them (:func:`check_event`, called by the hub for every event and by the WebSocket for
``hello``), and the pages are checked against them by ``tests/web/test_event_schema.py``: every
``on("type", ["field", …], handler)`` in ``web/`` must name a type listed here and fields that type has, and a
page's ``….field.key`` read of a typed nested object a key that object has; every event type, nested objects and
arrays included, is validated there as the station's real producers send it.
``web/lib/events.schema.json`` is the JSON Schema export the page authors read (and the test compares with
:func:`json_schema`); after changing a type here, write it again with::

    python -m tankside.server.live.event_schema > web/lib/events.schema.json

Times are Unix seconds (``at``, ``since``, ``started_at``, ``finished_at``) unless the name says otherwise.
"""

from __future__ import annotations

import functools
import json
import logging
import sys
import warnings
from typing import Any, Literal, NotRequired

from pydantic import ConfigDict, TypeAdapter, ValidationError, with_config
from typing_extensions import TypedDict  # pydantic needs this one on Python < 3.12

log = logging.getLogger(__name__)
_CLOSED = ConfigDict(extra="forbid")  # a field the schema does not name is an error: add it here first

DeviceStateName = Literal["ok", "busy", "stopped", "degraded", "lost", "closed"]
AlarmLevel = Literal["info", "warning", "error"]


# --- parts --------------------------------------------------------------------------------------------------
# Nested objects are typed too (closed like the events), so a field added or renamed inside one is caught on send.
# Some repeat a shape defined in another layer; tests/web/test_event_schema.py fails when the two part ways:
# CameraStatistics ~ drivers.cameras.base.CameraStats, WaveRequestFields ~ server.routes.wave_request.WaveRequest,
# ProbeCalRequest ~ server.routes.probes.CalibrateRequest, ProbeFit ~ pipeline.probes.calibration.ProbeCalibration.
@with_config(_CLOSED)
class CameraStatistics(TypedDict):
    """A camera's frame counters since its start (:class:`drivers.cameras.base.CameraStats`)."""

    delivered: int
    incomplete: int
    dropped: int


@with_config(_CLOSED)
class DeviceHealth(TypedDict):
    """One device as :meth:`drivers.base.Device.health` reports it (cameras add statistics and backend)."""

    kind: str
    state: DeviceStateName
    detail: str
    since: float
    simulated: bool
    statistics: NotRequired[CameraStatistics]
    backend: NotRequired[str]


@with_config(_CLOSED)
class LeaseState(TypedDict):
    holder: str | None  # the user name holding control, None when free
    since: float | None


@with_config(_CLOSED)
class RunState(TypedDict):
    """The recorder's run as the ``run`` event carries it (and ``hello`` repeats it)."""

    state: str  # idle | recording | complete | aborted | interrupted
    progress: float | None  # frames recorded / planned, 0…1
    run: NotRequired[int]
    frames_recorded: NotRequired[int]
    frames_planned: NotRequired[int]
    frames_dropped: NotRequired[int]
    time_left_s: NotRequired[float]
    reason: NotRequired[str]


@with_config(_CLOSED)
class AlarmState(TypedDict):
    id: int
    level: AlarmLevel
    text: str
    at: float
    acked_by: str | None
    acked_at: float | None


@with_config(_CLOSED)
class LiveSurface(TypedDict):
    """The newest reconstructed surface's figures during a recording (mm)."""

    eta_min_mm: float
    eta_max_mm: float
    eta_rms_mm: float
    eta_centre_mm: float | None
    measured_points: int
    points: int
    surfaces: int
    eta_grid_mm: list[list[float | None]]  # η (rows, cols) mm, every k-th node (≤ 30 × 60): the Record page's map


@with_config(_CLOSED)
class WaveRequestFields(TypedDict):
    """The waveform the Wavemaker page asked for, every field as sent (``WaveRequest.model_dump()``)."""

    type: Literal["regular", "stokes", "solitary", "jonswap", "csv"]
    freq_hz: float | None
    amp_mm: float | None
    wave_height_mm: float | None
    cycles: int
    ramp_cycles: int
    hs_mm: float | None
    tp_s: float | None
    gamma: float
    duration_s: float | None
    seed: int
    csv_id: str | None
    method: Literal["step-time", "pulse-rate"]
    transfer: Literal["table", "theory"]


@with_config(_CLOSED)
class PlannedAmplitude(TypedDict):
    """A regular wave's plunger amplitude asked for and as the whole micro-steps give it (mm)."""

    requested: float
    planned: float


@with_config(_CLOSED)
class WaveSummary(TypedDict):
    """What the page shows beside the plot (``server.routes.wave_request.summary``): plan size, peaks (mm, mm/s,
    mm/s², Hz)."""

    waveform: str
    method: str
    segments: int
    total_steps: int
    duration_s: float
    step_mm: float
    step_rate_max_hz: float
    position_max_mm: float
    position_min_mm: float
    speed_max_mm_s: float
    accel_max_mm_s2: float
    period_error_max: NotRequired[str]  # a percentage in words ("0.012 %", or why there is none)
    amplitude_mm: NotRequired[PlannedAmplitude]


@with_config(_CLOSED)
class ProbeCalRequest(TypedDict):
    """The calibration routine's settings as asked for (``CalibrateRequest.model_dump()``)."""

    probe: str | None  # None: probe{channel}
    channel: int | None  # the board's probe input; None: input 0 under ``probe``
    step_mm: float
    n_up: int
    n_down: int
    n_up2: int
    move_s: float
    dwell_s: float
    sample_hz: int
    settle: float


@with_config(_CLOSED)
class ProbeFit(TypedDict):
    """The fitted line of a calibration (:class:`pipeline.probes.calibration.ProbeCalibration` less ``meta``)."""

    probe: str
    gain: float  # reading per mm
    offset: float
    r2: float
    points: int
    level_mm: list[float]
    reading: list[float]
    residual_mm: list[float]
    passes: list[str]
    hysteresis_mm: float
    residual_rms_mm: float
    created_unix: float


# one point of the probe calibration ("pass" is a Python keyword: the functional form)
CalPoint = TypedDict("CalPoint", {"index": int, "position_mm": float, "reading": float, "pass": str, "samples": int})
CalPoint.__pydantic_config__ = _CLOSED  # type: ignore[attr-defined]


# --- the events ---------------------------------------------------------------------------------------------
@with_config(_CLOSED)
class Hello(TypedDict):
    """The whole picture, first on every connection: pages replace what they show with it."""

    type: Literal["hello"]
    user: str
    role: str
    health: dict[str, DeviceHealth]
    lease: LeaseState
    run: RunState
    alarms: list[Alarm]  # the kept alarms, as their `alarm` events were sent


@with_config(_CLOSED)
class Health(TypedDict):
    """Every device, whenever one changed state or detail."""

    type: Literal["health"]
    devices: dict[str, DeviceHealth]


@with_config(_CLOSED)
class Lease(TypedDict):
    type: Literal["lease"]
    holder: str | None
    since: float | None


@with_config(_CLOSED)
class Run(RunState):
    type: Literal["run"]


@with_config(_CLOSED)
class RunProducts(TypedDict):
    """A run's products are made (or failed), after its end: in their own process, maybe while the next run
    records, so this is not a ``run`` event (which is the recorder's current run).  The Review page reloads the
    run it shows."""

    type: Literal["run.products"]
    run: int
    products: list[str]  # names of the run's files (surface, probes, analysis, …)
    reason: str  # the run's reason, the products' own failure added


@with_config(_CLOSED)
class RecordProgress(TypedDict):
    """A recording's counters, with the live figures the Record page shows (probe samples since the last event,
    decimated to at most 200; the newest surface)."""

    type: Literal["record.progress"]
    run: int
    frames_recorded: int
    frames_dropped: int
    frames_planned: int
    reconstructed: int
    elapsed_s: float
    time_left_s: float
    recording_s: float
    probe_names: list[str]
    probe_t_s: list[float]
    probe_mm: list[list[float | None]]
    surface: LiveSurface | None


@with_config(_CLOSED)
class Alarm(AlarmState):
    type: Literal["alarm"]


@with_config(_CLOSED)
class AlarmAck(TypedDict):
    type: Literal["alarm_ack"]
    id: int
    by: str
    at: float


@with_config(_CLOSED)
class Heartbeat(TypedDict):
    type: Literal["heartbeat"]
    at: float


@with_config(_CLOSED)
class Wavemaker(TypedDict):
    """The Wavemaker page's job (``GET /api/wavemaker/state`` has the same fields, less ``type``); ``rev`` grows
    with every change, so a page keeps the newest."""

    type: Literal["wavemaker"]
    state: Literal["idle", "armed", "running", "done", "stopped", "failed", "homing"]
    rev: int
    plan_path: NotRequired[str]
    plan_file: NotRequired[str]
    request: NotRequired[WaveRequestFields]
    summary: NotRequired[WaveSummary]
    executed_steps: NotRequired[int]
    position_steps: NotRequired[int]
    message: NotRequired[str]
    started_at: NotRequired[float | None]
    finished_at: NotRequired[float | None]
    time_scale: NotRequired[float]
    min_queue_s: NotRequired[float | None]


@with_config(_CLOSED)
class ProbeCal(TypedDict):
    """The probe auto-calibration (``GET /api/probes/calibration`` has the same fields, less ``type``)."""

    type: Literal["probe_cal"]
    state: Literal["idle", "running", "fitted", "accepted", "stopped", "failed", "homing"]
    rev: int
    points: NotRequired[list[CalPoint]]
    probe: NotRequired[str]
    channel: NotRequired[int]  # the board's probe input the routine samples
    request: NotRequired[ProbeCalRequest]
    expected: NotRequired[int]
    fit: NotRequired[ProbeFit | None]
    started_at: NotRequired[float | None]
    finished_at: NotRequired[float | None]
    duration_s: NotRequired[float]
    message: NotRequired[str]
    time_scale: NotRequired[float]
    file: NotRequired[str]


EVENTS: dict[str, Any] = {  # type field -> its TypedDict
    "hello": Hello,
    "health": Health,
    "lease": Lease,
    "run": Run,
    "record.progress": RecordProgress,
    "run.products": RunProducts,
    "alarm": Alarm,
    "alarm_ack": AlarmAck,
    "heartbeat": Heartbeat,
    "wavemaker": Wavemaker,
    "probe_cal": ProbeCal,
}
_logged: set[str] = set()  # problems already logged (an event sent ten times a second is logged once)


@functools.cache
def _adapter(kind: str) -> TypeAdapter[Any]:
    return TypeAdapter(EVENTS[kind])


class EventSchemaWarning(UserWarning):
    """The station was about to send an event its schema does not describe."""


def validate_event(event: dict[str, Any]) -> None:
    """Raise ``ValueError`` naming the event type and the fields when ``event`` does not match its schema."""
    kind = event.get("type")
    if not isinstance(kind, str) or kind not in EVENTS:
        raise ValueError(f"event type {kind!r} is not in the schema (server/live/event_schema.py: {sorted(EVENTS)})")
    try:
        _adapter(kind).validate_python(event)
    except ValidationError as exc:
        problems = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors()[:5])
        raise ValueError(f"event {kind!r} does not match its schema: {problems}") from None


def check_event(event: dict[str, Any]) -> None:
    """What the hub calls before sending: an event off the schema is sent anyway (a page may still use it), but
    warned about (:class:`EventSchemaWarning`, an error under the tests) and logged."""
    try:
        validate_event(event)
    except ValueError as exc:
        if str(exc) not in _logged:
            _logged.add(str(exc))
            log.error("%s", exc)
        warnings.warn(str(exc), EventSchemaWarning, stacklevel=3)


def fields(kind: str) -> frozenset[str]:
    """The top-level fields of event ``kind`` (``type`` included)."""
    t = EVENTS[kind]
    return frozenset(t.__required_keys__ | t.__optional_keys__)


def json_schema() -> dict[str, Any]:
    """Every event's JSON Schema, by type (what ``web/lib/events.schema.json`` holds)."""
    return {name: _adapter(name).json_schema() for name in EVENTS}


if __name__ == "__main__":
    json.dump(json_schema(), sys.stdout, indent=1, sort_keys=True)
    sys.stdout.write("\n")
