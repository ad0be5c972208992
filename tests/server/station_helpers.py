"""Helpers shared by the station tests (config, sign-in)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient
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
