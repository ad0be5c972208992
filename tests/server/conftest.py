"""Fixtures: a station app on a temporary data directory, and signed-in clients per role."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from station_helpers import PASSWORD, ROLES, login, make_config
from tankside.server.app import create_app
from tankside.server.security.accounts import add_user


@pytest.fixture
def app_factory(tmp_path: Path) -> Iterator[Callable[..., TestClient]]:
    """``app_factory(**station)`` → a started TestClient with one user per role (named by role)."""
    clients: list[TestClient] = []

    def make(**station: object) -> TestClient:
        app = create_app(make_config(tmp_path / f"data{len(clients)}", **station))
        for role in ROLES:
            add_user(app.state.station.db, role, role, PASSWORD)
        c = TestClient(app)
        c.__enter__()
        clients.append(c)
        return c

    yield make
    for c in clients:
        c.__exit__(None, None, None)


@pytest.fixture
def client(app_factory: Callable[..., TestClient]) -> TestClient:
    return app_factory()


@pytest.fixture
def as_role(client: TestClient) -> Callable[[str], TestClient]:
    """``as_role("technician")`` → a second client on the same app, signed in with that role."""

    def make(role: str) -> TestClient:
        c = TestClient(client.app)  # shares the app (and its started lifespan) with ``client``
        login(c, role)
        return c

    return make
