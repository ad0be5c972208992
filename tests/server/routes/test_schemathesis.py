"""Schemathesis against the station's own ``/openapi.json``: no generated request gets a 5xx.

The station runs for real (``create_app`` on a temporary data directory under uvicorn on a free
127.0.0.1 port, the way ``tankside serve`` runs it); schemathesis loads the schema from it over HTTP
and, for every operation, sends a bounded number of generated requests — schema-conforming
(positive) and schema-violating (negative) ones, some aimed at things that exist (a recorded run,
a campaign, cam0) — twice:

* without a session: every route but health and login answers 401, whatever the request (never 5xx);
* as a signed-in technician holding the control lease, with the CSRF header: never 5xx.

Besides the generated requests, every operation also gets hostile ones built from its schema (issue 16): a JSON
body whose first field is ``NaN``, ``1e400``, ``-Infinity`` or 300 levels of nesting, and ``nan`` / ``inf`` /
``1e400`` in each query parameter declared a number.  Those must be a 4xx (401 without a session), never a 2xx
or 5xx.  The schema itself needs a session: it is read signed in, then used for both passes.

Excluded from the signed-in pass, because a valid request legitimately starts hardware for a long
time (seconds to an hour of motion or recording) instead of answering: ``POST /api/record`` (starts a
recording run), ``POST /api/wavemaker/start`` (runs the armed plunger plan) and
``POST /api/probes/calibrate`` (moves the probe rail through the calibration routine).  They are still
sent without a session.  Generation is deterministic (hypothesis ``derandomize``, no example database).
"""

from __future__ import annotations

import json
import os
import re
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import requests
import schemathesis
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from live_server import LiveServer
from schemathesis import GenerationMode
from station_helpers import PASSWORD, make_config
from tankside.pipeline.wavemaker import step_schedule, waveforms
from tankside.pipeline.wavemaker.rig import WavemakerRig
from tankside.server.app import create_app
from tankside.server.security.accounts import add_user

# per operation and pass; TANKSIDE_FUZZ_EXAMPLES=200 for a deeper (slower) local hunt
MAX_EXAMPLES = int(os.environ.get("TANKSIDE_FUZZ_EXAMPLES", "15"))
PUBLIC = {("GET", "/api/health"), ("GET", "/api/login"), ("POST", "/api/login")}
LONG_RUNNING = {("POST", "/api/record"), ("POST", "/api/wavemaker/start"), ("POST", "/api/probes/calibrate")}
# Valid bodies mixed in with the generated ones, so the fuzz also walks past the field checks of these
# routes (generated bodies rarely combine a waveform type with the fields it needs, or a campaign matrix).
VALID_BODIES = {
    ("POST", "/api/wavemaker/plan"): {"type": "regular", "freq_hz": 1.0, "amp_mm": 1.0, "cycles": 2},
    ("POST", "/api/wavemaker/arm"): {"type": "regular", "freq_hz": 1.0, "amp_mm": 1.0, "cycles": 2},
    ("POST", "/api/wavemaker/csv"): {"filename": "a.csv", "text": "t_s,x_mm\n0,0\n0.5,1\n1,0\n1.5,-1\n2,0\n"},
    ("POST", "/api/campaigns"): {"session": "fuzz", "name": "n", "matrix": {"wave": {"frequency_hz": [1.5]}}},
}
# Sent last in the signed-in pass, in this order: they drop the lease, latch the e-stop, end the session.
LAST = [("POST", "/api/control/release"), ("POST", "/api/estop"), ("POST", "/api/login"), ("POST", "/api/logout")]


@dataclass
class Live:
    """One station under uvicorn in a thread, at ``base``."""

    base: str
    app: Any
    data: Path


@pytest.fixture
def live(tmp_path: Path) -> Iterator[Live]:
    data = tmp_path / "data"
    (data / "plans").mkdir(parents=True)
    step_schedule.plan(waveforms.regular(2.0, 1.0, 2, 0), WavemakerRig.from_toml(None)).write_csv(
        data / "plans" / "PLAN.csv"
    )
    app = create_app(make_config(data))
    add_user(app.state.station.db, "technician", "technician", PASSWORD)
    server = LiveServer(app, log_level="critical")
    server.start()
    yield Live(server.base, app, data)
    server.stop()


def _operations(base: str) -> list[Any]:
    spec = _sign_in(base).get(f"{base}/openapi.json").json()  # the schema is for signed-in users only
    schema = schemathesis.openapi.from_dict(spec)
    ops = [r.ok() for r in schema.get_all_operations()]
    order = {k: i for i, k in enumerate(LAST)}
    return sorted(ops, key=lambda op: order.get((op.method.upper(), op.path), -1))


def _key(op: Any) -> tuple[str, str]:
    return op.method.upper(), op.path


def _fuzz(
    op: Any, session: requests.Session, base: str, known: dict[str, Any], allowed: set[int] | None, bad: list[str]
) -> list[int]:
    """Send up to MAX_EXAMPLES generated requests for ``op``; return the status codes and append one line
    per unexpected status (5xx, or outside ``allowed``) to ``bad``."""
    strategies = [op.as_strategy(generation_mode=GenerationMode.POSITIVE)]
    try:
        strategies.append(op.as_strategy(generation_mode=GenerationMode.NEGATIVE))
    except Exception:  # nothing in this operation can be made invalid (no parameters, no body)
        pass
    names = re.findall(r"\{(\w+)", op.path)
    path = {k: known[k] for k in names if k in known}
    if path:
        strategies.append(op.as_strategy(generation_mode=GenerationMode.POSITIVE, path_parameters=path))
    if _key(op) in VALID_BODIES:
        strategies.append(op.as_strategy(body=VALID_BODIES[_key(op)]))
    if _key(op) == ("GET", "/api/compare"):
        strategies.append(op.as_strategy(query={"a": known["run_id"], "b": known["run_id"]}))
    codes: list[int] = []

    @settings(
        max_examples=MAX_EXAMPLES,
        derandomize=True,
        database=None,
        deadline=None,
        phases=[Phase.explicit, Phase.generate],
        suppress_health_check=list(HealthCheck),
    )
    @given(case=st.one_of(strategies))
    def run(case: Any) -> None:
        r = case.call(base_url=base, session=session, timeout=60)
        code = r.status_code
        if (code >= 500 or (allowed is not None and code not in allowed)) and code not in codes:
            bad.append(f"{op.method.upper()} {op.path} → {code} {r.text[:300]!r}\n    {case.as_curl_command()}")
        codes.append(code)

    run()
    return codes


def _deep(n: int) -> dict[str, Any]:
    root: dict[str, Any] = {}
    cur = root
    for _ in range(n):
        cur["a"] = {}
        cur = cur["a"]
    return root


def _is_number(schema: dict[str, Any]) -> bool:
    return schema.get("type") == "number" or any(_is_number(a) for a in schema.get("anyOf", []))


def _hostile(
    op: Any, session: requests.Session, base: str, known: dict[str, Any], allowed: set[int] | None, bad: list[str]
) -> int:
    """Send the hostile requests of ``op`` (module docstring); append one line per wrong answer to ``bad``
    (a 5xx, a 2xx/3xx, or outside ``allowed``); return how many were sent."""
    path = re.sub(r"\{(\w+)[^}]*\}", lambda m: str(known.get(m.group(1), 1)), op.path)
    url, method, sent = base + path, op.method.upper(), 0

    def check(what: str, r: requests.Response) -> None:
        nonlocal sent
        sent += 1
        if not 400 <= r.status_code < 500 or (allowed is not None and r.status_code not in allowed):
            bad.append(f"{method} {op.path} {what} → {r.status_code} {r.text[:200]!r}")

    bodies = [b for b in op.body if b.media_type == "application/json"]
    if bodies:
        try:
            props = list(bodies[0].resolved_schema.get("properties", {}))
        except Exception:
            props = []
        field = props[0] if props else "x"
        for raw in (
            f'{{"{field}": NaN}}',
            f'{{"{field}": 1e400}}',
            f'{{"{field}": -Infinity}}',
            json.dumps({field: _deep(300)}),
        ):
            check(
                f"body {raw[:40]}",
                session.request(method, url, data=raw, timeout=60, headers={"Content-Type": "application/json"}),
            )
    for q in op.query:
        if _is_number(q.definition.get("schema", {})):
            for v in ("nan", "inf", "1e400"):
                check(f"?{q.name}={v}", session.request(method, url, params={q.name: v}, timeout=60))
    return sent


def _sign_in(base: str) -> requests.Session:
    s = requests.Session()
    csrf = s.get(f"{base}/api/login").json()["csrf"]
    r = s.post(f"{base}/api/login", json={"name": "technician", "password": PASSWORD}, headers={"X-CSRF-Token": csrf})
    assert r.status_code == 200, r.text
    s.headers["X-CSRF-Token"] = r.json()["csrf"]
    return s


def _seed(s: requests.Session, base: str) -> dict[str, Any]:
    """A short recorded run and a campaign for the generated requests to find; returns known path values."""
    assert s.post(f"{base}/api/control/take", json={}).status_code == 200
    r = s.post(
        f"{base}/api/record",
        json={"session": "fuzz", "plan_path": "plans/PLAN.csv", "duration_s": 0.5, "fps": 20, "preroll_s": 0},
    )
    assert r.status_code == 202, r.text
    rid = r.json()["run_id"]
    end = time.monotonic() + 60
    while (st_ := s.get(f"{base}/api/record").json())["running"] or st_["run"]["state"] in ("planned", "recording"):
        assert time.monotonic() < end, "seed recording did not finish"
        time.sleep(0.1)
    matrix = {"wave": {"frequency_hz": [1, 2]}, "structure": {"shape": ["cyl"]}}
    c = s.post(f"{base}/api/campaigns", json={"session": "fuzz", "name": "m", "matrix": matrix})
    assert c.status_code == 201, c.text
    files = s.get(f"{base}/api/runs/{rid}").json()["files"]
    return {
        "run_id": rid,
        "campaign_id": c.json()["id"],
        "name": "cam0",
        "probe": "P1",
        "fmt": "csv",
        "path": f"{rid}/{sorted(files)[0]}" if files else "x",
    }


def test_no_session_gets_401_never_5xx(live: Live) -> None:
    bad: list[str] = []
    codes: Counter[int] = Counter()
    hostile = 0
    for op in _operations(live.base):
        allowed = None if _key(op) in PUBLIC else {401}
        codes.update(_fuzz(op, requests.Session(), live.base, {"run_id": 1}, allowed, bad))
        hostile += _hostile(op, requests.Session(), live.base, {"run_id": 1}, allowed, bad)
    assert sum(codes.values()) > 300 and hostile > 100, hostile
    assert not bad, f"{len(bad)} unexpected answers:\n" + "\n".join(bad)


def test_technician_with_lease_never_5xx(live: Live) -> None:
    s = _sign_in(live.base)
    known = _seed(s, live.base)
    bad: list[str] = []
    answered: dict[tuple[str, str], list[int]] = {}
    hostile = 0
    for op in _operations(live.base):
        hostile += _hostile(op, s, live.base, known, None, bad)  # refused at the door, long-running ones too
        if _key(op) not in LONG_RUNNING:
            answered[_key(op)] = _fuzz(op, s, live.base, known, None, bad)
    assert hostile > 100, hostile
    assert not bad, f"{len(bad)} 5xx (or, for hostile requests, non-4xx) answers:\n" + "\n".join(bad)
    # the requests reached the routes: most operations said yes at least once (not all refused at the door)
    ok = [k for k, v in answered.items() if any(200 <= c < 300 for c in v)]
    assert len(ok) >= 0.6 * len(answered), sorted(set(answered) - set(ok))
    assert set(VALID_BODIES) <= set(ok), sorted(set(VALID_BODIES) - set(ok))
