"""The pages and the station agree on the live events (server/live/event_schema.py is the one description).

* every ``on("type", ["field", …], handler)`` in ``web/`` names an event type the station sends and only fields
  that type has (the store delivers only the declared fields, so the list is what the page reads);
* no page listens for events another way (one WebSocket to /api/events, in ``web/lib/station.js``);
* ``web/lib/events.schema.json`` is the schema as exported now (else: the command that writes it again);
* the station's own events pass the schema, and events off it are refused with the type and field named;
* every event type, nested objects and arrays included, as the real producers send it: a station app driven
  through its API (wavemaker run and probe calibration on the firmware simulator, a recording, an e-stop and its
  acknowledged alarm), its ``/api/events`` stream read and each message validated; a real camera's health;
* the nested shapes that repeat another layer's (the request models, the fit, the camera counters) stay equal to
  it, and a page that reads ``.field.key`` of a typed nested object names a key that object has.
"""

from __future__ import annotations

import asyncio
import dataclasses
import json
import re
import typing
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from station_helpers import PASSWORD, ROLES, login, make_config
from tankside.drivers.cameras.base import CameraStats
from tankside.drivers.cameras.flume_source import FlumeSource
from tankside.drivers.cameras.sim import SimCamera
from tankside.drivers.sim_board import SimOptions
from tankside.pipeline.probes.calibration import ProbeCalibration
from tankside.server.app import create_app
from tankside.server.live import event_schema
from tankside.server.live.event_schema import EVENTS, EventSchemaWarning, check_event, fields, validate_event
from tankside.server.live.events import EventHub
from tankside.server.routes.probes import CalibrateRequest
from tankside.server.routes.wave_request import WaveRequest
from tankside.server.security.accounts import add_user
from typing_extensions import is_typeddict  # typing.is_typeddict misses them on Python < 3.12

WEB = Path(__file__).resolve().parents[2] / "web"
EXPORT = WEB / "lib" / "events.schema.json"
CALL = re.compile(r"(?<![\w.$])on\(")
LITERAL = re.compile(r'(?<![\w.$])on\(\s*"([^"]+)"\s*,\s*\[((?:\s*"[^"]*"\s*,?)*)\s*\]\s*,')


def listeners(text: str) -> list[tuple[str, list[str], int]]:
    """(type, fields, line) of every on(...) call in a module's text; a call not in the literal form fails."""
    out = []
    for m in CALL.finditer(text):
        line = text.count("\n", 0, m.start()) + 1
        if text[text.rfind("\n", 0, m.start()) + 1 : m.start()].lstrip().startswith("//"):
            continue
        if text[max(0, m.start() - 16) : m.start()].endswith("export function "):
            continue  # the definition itself
        lit = LITERAL.match(text, m.start())
        assert lit, f'line {line}: write on("type", ["field", …], handler) with a literal type and field list'
        out.append((lit.group(1), re.findall(r'"([^"]*)"', lit.group(2)), line))
    return out


def page_modules() -> list[Path]:
    return sorted([*WEB.glob("lib/*.js"), *WEB.glob("pages/*.js")])


def test_every_listener_names_a_sent_event_and_its_fields() -> None:
    seen = set()
    problems = []
    for path in page_modules():
        for kind, used, line in listeners(path.read_text()):
            where = f"{path.relative_to(WEB)}:{line}"
            seen.add(kind)
            if kind not in EVENTS:
                problems.append(f"{where}: listens for {kind!r}, which the station never sends ({sorted(EVENTS)})")
                continue
            extra = sorted(set(used) - fields(kind))
            if extra:
                problems.append(f"{where}: reads {extra} of {kind!r}, which has only {sorted(fields(kind))}")
    assert not problems, "\n".join(problems)
    # the shell, the store and the pages hear the events they are built on
    assert {
        "hello",
        "health",
        "lease",
        "run",
        "alarm",
        "alarm_ack",
        "wavemaker",
        "probe_cal",
        "record.progress",
    } <= seen


def test_the_checker_catches_an_unknown_event_and_an_unknown_field() -> None:
    bad = 'on("wavemaker", ["state", "stroke_mm"], f);\non("wavemaker.done", [], g);\n'
    found = listeners(bad)
    assert found == [("wavemaker", ["state", "stroke_mm"], 1), ("wavemaker.done", [], 2)]
    assert "stroke_mm" not in fields("wavemaker") and "wavemaker.done" not in EVENTS
    with pytest.raises(AssertionError, match="literal"):
        listeners("const F = ['state'];\non('wavemaker', F, f);\n")


def test_pages_hear_events_only_through_the_store() -> None:
    for path in page_modules():
        text = path.read_text()
        assert "tankside-event" not in text, f"{path.name}: listen with on(...) from lib/station.js"
        if path.name != "station.js":
            assert "/api/events" not in text, f"{path.name}: only lib/station.js opens the event stream"


def test_exported_schema_is_current() -> None:
    want = json.dumps(event_schema.json_schema(), indent=1, sort_keys=True) + "\n"
    assert EXPORT.is_file() and EXPORT.read_text() == want, (
        "web/lib/events.schema.json is stale: run `python -m tankside.server.live.event_schema > "
        "web/lib/events.schema.json`"
    )


def test_events_off_the_schema_are_refused_by_name() -> None:
    ok = {
        "type": "alarm",
        "id": 3,
        "level": "error",
        "text": "wavemaker stopped",
        "at": 1.0,
        "acked_by": None,
        "acked_at": None,
    }
    validate_event(ok)
    with pytest.raises(ValueError, match=r"'alarm'.*colour"):
        validate_event({**ok, "colour": "red"})
    with pytest.raises(ValueError, match=r"'alarm'.*level"):
        validate_event({**ok, "level": "fatal"})
    with pytest.raises(ValueError, match="'alarms' is not in the schema"):
        validate_event({"type": "alarms"})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(EventSchemaWarning, match="frames_planned"):
            check_event({"type": "record.progress", "run": 1})


# --- nested shapes -------------------------------------------------------------------------------------------
def _keys(t: Any) -> set[str]:
    return set(t.__required_keys__ | t.__optional_keys__)


def test_nested_shapes_repeat_their_sources_exactly() -> None:
    assert _keys(event_schema.WaveRequestFields) == set(WaveRequest.model_fields)
    assert _keys(event_schema.ProbeCalRequest) == set(CalibrateRequest.model_fields)
    assert _keys(event_schema.ProbeFit) == {f.name for f in dataclasses.fields(ProbeCalibration)} - {"meta"}
    assert _keys(event_schema.CameraStatistics) == {f.name for f in dataclasses.fields(CameraStats)}
    # every field as the source writes it passes (defaults, and the wave request's Literal choices)
    validate_event(
        {"type": "wavemaker", "state": "armed", "rev": 1, "request": WaveRequest(type="jonswap").model_dump()}
    )
    event = {"type": "probe_cal", "state": "running", "rev": 1, "request": CalibrateRequest(probe="P1").model_dump()}
    validate_event(event)


def test_a_wrong_nested_field_is_refused_with_its_path() -> None:
    summary = {
        "waveform": "regular", "method": "step-time", "segments": 3, "total_steps": 12, "duration_s": 1.5,
        "step_mm": 0.01, "step_rate_max_hz": 900.0, "position_max_mm": 3.0, "position_min_mm": 0.0,
        "speed_max_mm_s": 18.8, "accel_max_mm_s2": 237.0, "amplitude_mm": {"requested": 1.5, "planned": 1.5},
    }  # fmt: skip
    validate_event({"type": "wavemaker", "state": "armed", "rev": 2, "summary": summary})
    with pytest.raises(ValueError, match=r"summary\.stroke_mm"):
        validate_event({"type": "wavemaker", "state": "armed", "rev": 2, "summary": {**summary, "stroke_mm": 3.0}})
    with pytest.raises(ValueError, match=r"summary\.amplitude_mm\.planned"):
        validate_event({"type": "wavemaker", "state": "armed", "rev": 2, "summary": {**summary, "amplitude_mm": {}}})
    with pytest.raises(ValueError, match=r"devices\.cam0\.statistics\.delivered"):
        cam = {"kind": "camera", "state": "ok", "detail": "", "since": 0.0, "simulated": True, "statistics": {}}
        validate_event({"type": "health", "devices": {"cam0": cam}})
    with pytest.raises(ValueError, match=r"points\.0\.reading"):
        point = {"index": 0, "position_mm": 0.0, "reading": "high", "pass": "up", "samples": 3}
        validate_event({"type": "probe_cal", "state": "running", "rev": 3, "points": [point]})
    with pytest.raises(ValueError, match=r"state"):
        validate_event({"type": "wavemaker", "state": "exploded", "rev": 1})


def _nested(kind: str) -> dict[str, set[str]]:
    """Fields of event ``kind`` that hold one typed object (optionally None): field -> that object's keys."""
    out = {}
    for name, hint in typing.get_type_hints(EVENTS[kind]).items():  # NotRequired[...] stripped
        if typing.get_origin(hint) in (list, dict):
            continue  # a list or a map of objects: read by index or key, not by a name here
        for t in (hint, *typing.get_args(hint)):  # X, or X | None
            if is_typeddict(t):
                out[name] = _keys(t)
    return out


def test_pages_read_only_keys_the_nested_objects_have() -> None:
    """``….summary.duration_s`` in a page whose ``on("wavemaker", [..., "summary"], …)`` takes the summary must
    name a WaveSummary key (a read through another name, ``const f = ev.fit; f.gain``, is not followed)."""
    problems, checked = [], 0
    for path in page_modules():
        text = path.read_text()
        taken = {(k, f) for k, used, _ in listeners(text) if k in EVENTS for f in used}
        for kind in {k for k, _ in taken}:
            for field, keys in _nested(kind).items():
                if (kind, field) not in taken:
                    continue
                for m in re.finditer(rf"\.{field}\??\.(\w+)", text):
                    checked += 1
                    if m.group(1) not in keys:
                        line = text.count("\n", 0, m.start()) + 1
                        problems.append(f"{path.relative_to(WEB)}:{line}: {field}.{m.group(1)} of {kind!r}: "
                                        f"{field} has only {sorted(keys)}")  # fmt: skip
    assert not problems, "\n".join(problems)
    assert checked >= 2  # the Wavemaker page's summary.duration_s and summary.total_steps at least


# --- every event as the station sends it -----------------------------------------------------------------------
SHORT = {"type": "regular", "freq_hz": 0.5, "amp_mm": 0.5, "cycles": 2}  # 4 s simulated, 0.4 s at 10×
QUICK_CAL = {"probe": "P1", "n_up": 2, "n_down": 2, "n_up2": 0, "move_s": 0.5, "dwell_s": 0.5}


class Stream:
    """The ``/api/events`` messages of one connection, each validated against the schema as it arrives."""

    def __init__(self, ws: Any) -> None:
        self.ws, self.seen = ws, []  # type: ignore[var-annotated]

    def until(self, want: Callable[[dict[str, Any]], bool], limit: int = 5000) -> dict[str, Any]:
        for _ in range(limit):
            ev = self.ws.receive_json()
            validate_event(ev)  # raises naming the type and the nested field
            self.seen.append(ev)
            if want(ev):
                return dict(ev)
        raise AssertionError(f"no such event in {limit}: last {self.seen[-3:]}")


@pytest.fixture
def station(tmp_path: Path, simulator: None) -> Iterator[TestClient]:
    app = create_app(make_config(tmp_path / "data"))
    for role in ROLES:
        add_user(app.state.station.db, role, role, PASSWORD)
    with TestClient(app) as c:
        c.app.state.board_sim = SimOptions(speed=10.0)  # type: ignore[attr-defined]
        login(c, "technician")
        yield c


def test_every_event_the_station_sends_matches_the_schema(station: TestClient) -> None:
    c = station
    with c.websocket_connect("/api/events") as ws:
        s = Stream(ws)
        s.until(lambda e: e["type"] == "hello")
        assert c.post("/api/control/take", json={}).status_code == 200
        s.until(lambda e: e["type"] == "lease" and e["holder"] == "technician")
        # the wavemaker: arm (request, summary), run to its end
        assert c.post("/api/wavemaker/arm", json=SHORT).status_code == 200, "arm"
        armed = s.until(lambda e: e["type"] == "wavemaker" and e["state"] == "armed")
        assert armed["request"]["freq_hz"] == 0.5 and armed["summary"]["total_steps"] > 0
        assert c.post("/api/wavemaker/start").status_code == 200
        s.until(lambda e: e["type"] == "wavemaker" and e["state"] not in ("armed", "running"))
        # a probe calibration: points one by one, then the fit
        r = c.post("/api/probes/calibrate", json=QUICK_CAL)
        assert r.status_code == 200, r.text
        cal = s.until(lambda e: e["type"] == "probe_cal" and e["state"] != "running")
        assert cal["state"] == "fitted", cal.get("message")
        assert cal["fit"]["points"] == len(cal["points"]) >= 4 and cal["request"]["n_down"] == 2
        # a recording: progress with probe samples and the live surface, the run's states
        r = c.post("/api/record", json={"session": "S", "duration_s": 1.0, "fps": 20.0, "preroll_s": 0.0})
        assert r.status_code == 202, r.text
        s.until(lambda e: e["type"] == "run" and e["state"] not in ("recording", "planned"))
        made = s.until(lambda e: e["type"] == "run.products")  # its products, made after its end
        assert made["run"] == r.json()["run_id"] and "surface" in made["products"], made
        # the e-stop: an alarm, every device's health; the alarm acknowledged; re-armed
        assert c.post("/api/estop").status_code == 200
        alarm = s.until(lambda e: e["type"] == "alarm" and "EMERGENCY STOP" in e["text"])
        s.until(lambda e: e["type"] == "health")
        assert c.post(f"/api/alarms/{alarm['id']}/ack").status_code == 200
        s.until(lambda e: e["type"] == "alarm_ack" and e["id"] == alarm["id"])
        assert c.post("/api/devices/rearm").status_code == 200
        s.until(lambda e: e["type"] == "heartbeat")
    kinds = {e["type"] for e in s.seen}
    assert kinds == set(EVENTS), f"not seen: {sorted(set(EVENTS) - kinds)}"
    progress = [e for e in s.seen if e["type"] == "record.progress"]
    # the nested parts were there to check: the live surface (its η grid) and probe samples (a 0.5 s run at
    # load ~20: 1 of 4 progress events had a surface, 1 had 50 probe samples; this run is 1 s)
    assert any(e["surface"] is not None for e in progress) and any(e["probe_t_s"] for e in progress)


def test_a_real_cameras_health_matches_the_schema() -> None:
    """The station's default devices report no counters; a drivers/cameras camera does (statistics, backend)."""
    cam = SimCamera("cam0", 0, FlumeSource(phases=2))

    async def first_health() -> dict[str, Any]:
        hub = EventHub(lambda: {cam.name: cam.health()})
        q = hub.subscribe()
        hub.check_health()  # its own check on send warns (an error here) when the event is off the schema
        ev = await asyncio.wait_for(q.get(), 10.0)
        assert ev is not None
        return ev

    try:
        ev = asyncio.run(first_health())
    finally:
        cam.close()
    validate_event(ev)
    assert ev["devices"]["cam0"]["statistics"] == {"delivered": 0, "incomplete": 0, "dropped": 0}
    assert ev["devices"]["cam0"]["backend"] == "sim"
