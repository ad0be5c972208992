"""Helpers shared by the station tests (config, sign-in, a station on the simulator with a plan, waiting)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient
from tankside.drivers.sim_board import SimOptions
from tankside.pipeline.wavemaker.step_schedule import StepPlan
from tankside.server.config import RigConfig, parse_config

PASSWORD = "correct horse battery"
ROLES = ("technician", "supervisor", "admin")


def make_config(data: Path, **station: object) -> RigConfig:
    return parse_config({"station": {"data_dir": str(data), "viser": False, **station}}, "test")


def signed_in(app: Any, name: str) -> TestClient:
    """A new client on ``app`` signed in as ``name`` (see :func:`login`)."""
    c = TestClient(app)
    login(c, name)
    return c


def login(client: TestClient, name: str, password: str = PASSWORD) -> dict[str, object]:
    """Sign ``client`` in as ``name``; afterwards it sends the CSRF header on every request."""
    csrf = client.get("/api/login").json()["csrf"]
    r = client.post("/api/login", json={"name": name, "password": password}, headers={"X-CSRF-Token": csrf})
    assert r.status_code == 200, r.text
    me = r.json()
    client.headers["X-CSRF-Token"] = str(me["csrf"])
    return me


def plan_station(data: Path, plan: StepPlan, name: str = "technician") -> Iterator[TestClient]:
    """A station app on the firmware simulator (real time) with ``plan`` at ``plans/PLAN.csv`` under ``data``,
    ``name`` signed in as a technician holding control (use as a fixture body: ``yield from``)."""
    from tankside.server.app import create_app
    from tankside.server.security.accounts import add_user

    (data / "plans").mkdir(parents=True)
    plan.write_csv(data / "plans" / "PLAN.csv")
    app = create_app(make_config(data))
    app.state.board_sim = SimOptions(speed=1.0)
    add_user(app.state.station.db, name, "technician", PASSWORD)
    with TestClient(app) as c:
        login(c, name)
        assert c.post("/api/control/take", json={}).status_code == 200
        yield c


def journal_of(run_dir: Path) -> list[dict[str, Any]]:
    """The entries of a run's journal so far (none before it exists)."""
    from tankside.sessions.archive.journal import Journal

    path = run_dir / "journal.jsonl"
    return list(Journal.read(path)) if path.exists() else []


def wait_until(cond: Callable[[], Any], timeout_s: float, what: str) -> None:
    """Poll ``cond`` every 20 ms; AssertionError naming ``what`` when it is still false after ``timeout_s``."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return
        time.sleep(0.02)
    raise AssertionError(f"{what} not within {timeout_s} s")
