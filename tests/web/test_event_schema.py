"""The pages and the station agree on the live events (server/live/event_schema.py is the one description).

* every ``on("type", ["field", …], handler)`` in ``web/`` names an event type the station sends and only fields
  that type has (the store delivers only the declared fields, so the list is what the page reads);
* no page listens for events another way (one WebSocket to /api/events, in ``web/lib/station.js``);
* ``web/lib/events.schema.json`` is the schema as exported now (else: the command that writes it again);
* the station's own events pass the schema, and events off it are refused with the type and field named.
"""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

import pytest
from tankside.server.live import event_schema
from tankside.server.live.event_schema import EVENTS, EventSchemaWarning, check_event, fields, validate_event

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
