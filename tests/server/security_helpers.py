"""A real station under uvicorn on 127.0.0.1 for the security tests, and a requests-based sign-in."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import requests
from live_server import LiveServer
from station_helpers import PASSWORD, ROLES, make_config
from tankside.server.app import create_app
from tankside.server.security.accounts import add_user


@dataclass
class Station:
    base: str
    app: Any

    @property
    def st(self) -> Any:
        return self.app.state.station


@contextmanager
def live_station(data: Path, **station: object) -> Iterator[Station]:
    """``create_app`` on ``data`` with one user per role (named by role, password PASSWORD), under uvicorn."""
    app = create_app(make_config(data, **station))
    for role in ROLES:
        add_user(app.state.station.db, role, role, PASSWORD)
    server = LiveServer(app, log_level="critical")
    server.start()
    try:
        yield Station(server.base, app)
    finally:
        server.stop()


def try_login(s: requests.Session, base: str, name: str, password: str, **headers: str) -> requests.Response:
    """One sign-in attempt (fetching the pre-session CSRF cookie first, as the login page does)."""
    csrf = s.get(f"{base}/api/login", headers=headers).json()["csrf"]
    return s.post(
        f"{base}/api/login", json={"name": name, "password": password}, headers={"X-CSRF-Token": csrf, **headers}
    )


def session_as(base: str, name: str, password: str = PASSWORD) -> requests.Session:
    s = requests.Session()
    r = try_login(s, base, name, password)
    assert r.status_code == 200, r.text
    s.headers["X-CSRF-Token"] = r.json()["csrf"]
    return s


def audit_clients(base: str, action: str) -> list[str]:
    """The client addresses of the newest audit entries with ``action`` (read as admin)."""
    entries = session_as(base, "admin").get(f"{base}/api/audit", params={"limit": 1000}).json()["entries"]
    return [e["client"] for e in entries if e["action"] == action]
