"""Issue 16, item 6: common and patterned passwords are refused with a reason; viser's own port answers only
the station's proxy."""

from __future__ import annotations

from collections.abc import Callable

import httpx
import pytest
import viser
import websockets.sync.client
from fastapi.testclient import TestClient
from station_helpers import login
from tankside.server.errors import AccountError
from tankside.server.security.accounts import check_new


@pytest.mark.parametrize(
    ("password", "why"),
    [
        ("aaaaaaaaaa", "Repeats"),
        ("password123", "common password"),
        ("qwertyuiop", "common password"),
        ("1234567890", "common password"),
        ("technician2024", "too easy"),  # the account's name and a year
        ("short", "at least 10"),
    ],
)
def test_weak_passwords_are_refused_with_the_reason(password: str, why: str) -> None:
    with pytest.raises(AccountError) as e:
        check_new("technician", "technician", password)
    assert why in str(e.value)


@pytest.mark.parametrize("password", ["correct horse battery", "long enough pw", "Tr0ub4dor&3x-kelp"])
def test_strong_passwords_pass(password: str) -> None:
    check_new("rev", "supervisor", password)


def test_admin_api_refuses_a_common_password(as_role: Callable[[str], TestClient]) -> None:
    adm = as_role("admin")
    r = adm.post("/api/users", json={"name": "rev", "role": "supervisor", "password": "password1234"})
    assert r.status_code == 422 and "too easy to guess" in r.json()["detail"], r.text
    assert "rev" not in {u["name"] for u in adm.get("/api/users").json()["users"]}


def test_viser_port_answers_only_the_proxy(app_factory: Callable[..., TestClient]) -> None:
    c = app_factory(viser=True)
    port = c.app.state.station.view.port  # type: ignore[attr-defined]
    direct = httpx.get(f"http://127.0.0.1:{port}/", timeout=10)
    assert direct.status_code == 403 and "/viser/" in direct.text
    with pytest.raises(websockets.exceptions.InvalidStatus) as e:
        websockets.sync.client.connect(
            f"ws://127.0.0.1:{port}/",
            subprotocols=[websockets.Subprotocol(f"viser-v{viser.__version__}")],
            open_timeout=10,
        )
    assert e.value.response.status_code == 403
    login(c, "supervisor")
    page = c.get("/viser/")
    assert page.status_code == 200 and "<html" in page.text.lower()
    with c.websocket_connect("/viser", subprotocols=[f"viser-v{viser.__version__}"]) as ws:
        assert ws.receive_bytes()  # the scene, through the proxy
