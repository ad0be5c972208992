"""Issue 16, items 1–2: forwarded addresses believed only from trusted proxies; sign-in limiting that slows
attackers without locking the operator out.  Through uvicorn on loopback, where headers and peers are real."""

from __future__ import annotations

import time
from pathlib import Path

import requests
from security_helpers import audit_clients, live_station, session_as, try_login
from station_helpers import PASSWORD

DEVICE_COOKIE = "tankside_device"


def test_rotating_x_forwarded_for_is_ignored_and_gets_429(tmp_path: Path) -> None:
    """12 failed sign-ins, each with a new forged X-Forwarded-For: throttled, and the audit log shows the real
    peer, never a forged address."""
    with live_station(tmp_path / "d") as live:
        codes = []
        for i in range(12):
            r = try_login(
                requests.Session(),
                live.base,
                "technician",
                "wrong password here",
                **{"X-Forwarded-For": f"198.51.100.{i + 1}"},
            )
            codes.append(r.status_code)
        assert 429 in codes, codes
        assert codes[:5] == [401] * 5, codes
        r = try_login(
            requests.Session(), live.base, "technician", "wrong password here", **{"X-Forwarded-For": "198.51.100.99"}
        )
        assert r.status_code == 429 and int(r.headers["Retry-After"]) >= 1
        clients = set(audit_clients(live.base, "login.failed")) | set(audit_clients(live.base, "login.throttled"))
        assert clients == {"127.0.0.1"}, clients


def test_forwarded_address_and_scheme_believed_from_a_trusted_proxy(tmp_path: Path) -> None:
    with live_station(tmp_path / "d", trusted_proxies=["127.0.0.0/8"]) as live:
        s = requests.Session()
        csrf = s.get(f"{live.base}/api/login").json()["csrf"]  # plain http: a cookie requests sends back
        h = {"X-Forwarded-For": "203.0.113.9, 127.0.0.5", "X-Forwarded-Proto": "https", "X-CSRF-Token": csrf}
        r = s.post(f"{live.base}/api/login", json={"name": "supervisor", "password": PASSWORD}, headers=h)
        assert r.status_code == 200, r.text
        cookies = [v for k, v in r.raw.headers.items() if k.lower() == "set-cookie"]
        assert cookies and all("Secure" in c for c in cookies), cookies  # the proxy said the client used https
        assert audit_clients(live.base, "login")[-1] == "203.0.113.9"  # oldest entry: the supervisor's


def test_forwarded_client_chain() -> None:
    from tankside.server.security.client_address import TrustedProxyMiddleware, uvicorn_config

    mw = TrustedProxyMiddleware(None, ["10.0.0.0/8", "127.0.0.1"])  # type: ignore[arg-type]
    assert mw.forwarded_client("127.0.0.1", "203.0.113.9") == "203.0.113.9"
    assert mw.forwarded_client("127.0.0.1", "1.2.3.4, 203.0.113.9, 10.0.0.2") == "203.0.113.9"  # forged left part
    assert mw.forwarded_client("192.0.2.1", "203.0.113.9") == "192.0.2.1"  # untrusted peer: header ignored
    assert mw.forwarded_client("127.0.0.1", "not-an-ip") == "127.0.0.1"
    assert uvicorn_config(None, "127.0.0.1", 1).proxy_headers is False  # what `tankside serve` runs with


def test_failures_by_someone_else_do_not_lock_out_a_known_browser(tmp_path: Path) -> None:
    """The operator's browser signed in before (device cookie); an attacker on the same machine then fails 12
    times on the same account: the operator still signs in at once, the attacker waits."""
    with live_station(tmp_path / "d") as live:
        operator = requests.Session()
        assert try_login(operator, live.base, "technician", PASSWORD).status_code == 200
        assert operator.cookies.get(DEVICE_COOKIE, path="/api/login")
        operator.post(f"{live.base}/api/logout", headers={"X-CSRF-Token": operator.cookies["tankside_csrf"]})
        for _ in range(12):
            try_login(requests.Session(), live.base, "technician", "wrong password here")
        fresh = try_login(requests.Session(), live.base, "technician", PASSWORD)
        assert fresh.status_code == 429  # a browser new to the station waits
        r = try_login(operator, live.base, "technician", PASSWORD)
        assert r.status_code == 200, r.text
        # the technician reaches the e-stop
        assert operator.post(f"{live.base}/api/estop", headers={"X-CSRF-Token": r.json()["csrf"]}).status_code == 200


def test_station_wide_ceiling_holds_back_many_addresses_but_not_a_known_browser(tmp_path: Path) -> None:
    """Behind a trusted proxy an attacker has many real addresses: each is a new client, so the per-client backoff
    does not bite; the station-wide ceiling does."""
    with live_station(tmp_path / "d", trusted_proxies=["127.0.0.1"], login_ceiling=8) as live:
        operator = session_as(live.base, "technician")
        codes = [
            try_login(
                requests.Session(), live.base, name, "wrong password here", **{"X-Forwarded-For": f"198.51.100.{i}"}
            ).status_code
            for i, name in enumerate(["admin", "supervisor", "technician", "nobody"] * 3)
        ]
        assert codes[:8] == [401] * 8 and set(codes[8:]) == {429}, codes
        r = try_login(requests.Session(), live.base, "admin", PASSWORD, **{"X-Forwarded-For": "192.0.2.200"})
        assert r.status_code == 429 and "station" in r.json()["detail"], r.text
        assert try_login(operator, live.base, "technician", PASSWORD).status_code == 200


def test_backoff_doubles_per_account_and_client_and_forgives_on_success() -> None:
    from tankside.server.security.auth import LoginLimiter

    lim = LoginLimiter(free=2, base_s=0.2, max_s=1.0)
    for _ in range(2):
        assert lim.retry_after("tech", "1.1.1.1")[0] == 0
        lim.failed("tech", "1.1.1.1")
    w1 = lim.retry_after("tech", "1.1.1.1")[0]
    assert 0.1 < w1 <= 0.2
    assert lim.retry_after("tech", "2.2.2.2")[0] == 0  # another client is not held back
    assert lim.retry_after("admin", "1.1.1.1")[0] == 0  # nor another account
    time.sleep(w1)
    lim.failed("tech", "1.1.1.1")
    assert 0.3 < lim.retry_after("tech", "1.1.1.1")[0] <= 0.4  # twice as long
    for _ in range(5):
        lim.failed("tech", "1.1.1.1")
    assert lim.retry_after("tech", "1.1.1.1")[0] <= 1.0  # capped at max_s
    lim.succeeded("tech", "1.1.1.1")
    assert lim.retry_after("tech", "1.1.1.1")[0] == 0
