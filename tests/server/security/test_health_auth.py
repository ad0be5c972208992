"""Health is public; everything else needs a session; cookies, CSRF, rate limit, expiry, audit."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

from fastapi.testclient import TestClient
from httpx import Response
from station_helpers import PASSWORD, login
from tankside.server.security.auth import CSRF_COOKIE, SESSION_COOKIE

PUBLIC = {("GET", "/api/health"), ("GET", "/api/login"), ("POST", "/api/login")}


def _post_login(c: TestClient, name: str, password: str, csrf: str | None = None) -> Response:
    token = csrf if csrf is not None else c.get("/api/login").json()["csrf"]
    return c.post("/api/login", json={"name": name, "password": password}, headers={"X-CSRF-Token": token})


def _routes(client: TestClient) -> list[tuple[str, str]]:
    spec = client.app.openapi()  # type: ignore[attr-defined]  # (over HTTP it needs a session)
    out = []
    for path, ops in spec["paths"].items():
        for method in ops:
            concrete = re.sub(r"\{[^}]+\}", "x", path)
            out.append((method.upper(), concrete))
    return out


def test_health_reports_version_and_every_device_without_auth(client: TestClient) -> None:
    r = client.get("/api/health")
    assert r.status_code == 200
    body = r.json()
    assert body["status"] == "ok"
    assert re.match(r"^\d+\.\d+", body["version"])
    st = client.app.state.station  # type: ignore[attr-defined]
    assert set(body["devices"]) == {d.name for d in st.registry} == {"cam0", "cam1", "wavemaker", "trigger", "probes"}
    assert all(d["state"] == "ok" for d in body["devices"].values())


def test_every_other_route_needs_a_session(client: TestClient) -> None:
    routes = _routes(client)
    assert len(routes) >= 15
    for method, path in routes:
        if (method, path) in PUBLIC:
            continue
        r = client.request(method, path, json={})
        assert r.status_code == 401, (method, path, r.status_code)
    # pages and the 3D view too (not in the schema)
    assert client.get("/", follow_redirects=False).status_code == 303
    assert client.get("/static/app.js").status_code == 401
    assert client.get("/viser/").status_code == 401
    for public in ("/static/pages/login.js", "/static/lib/api.js", "/static/style.css", "/favicon.ico"):
        assert client.get(public).status_code == 200, public  # what the sign-in page loads
    assert client.get("/static/pages/shell.js").status_code == 401


def test_login_sets_httponly_samesite_cookie_and_me_works(client: TestClient) -> None:
    csrf = client.get("/api/login").json()["csrf"]
    r = client.post("/api/login", json={"name": "technician", "password": PASSWORD}, headers={"X-CSRF-Token": csrf})
    assert r.status_code == 200
    cookies = [v for k, v in r.headers.multi_items() if k == "set-cookie"]
    session = next(c for c in cookies if c.startswith(SESSION_COOKIE + "="))
    assert "HttpOnly" in session and "SameSite=strict" in session and "Secure" not in session
    assert "Max-Age=" in session
    me = client.get("/api/me").json()
    assert me["name"] == "technician" and me["role"] == "technician" and me["has_control"] is False


def test_secure_cookie_under_tls(app_factory) -> None:  # type: ignore[no-untyped-def]
    c = app_factory(tls=True)
    c.base_url = "https://testserver"  # the Secure CSRF cookie only comes back over https
    r = _post_login(c, "admin", PASSWORD)
    assert r.status_code == 200, r.text
    cookies = [v for k, v in r.headers.multi_items() if k == "set-cookie"]
    assert cookies and all("Secure" in v for v in cookies)


def test_wrong_password_is_401_and_audited(client: TestClient) -> None:
    csrf = client.get("/api/login").json()["csrf"]
    r = client.post("/api/login", json={"name": "technician", "password": "nope" * 3}, headers={"X-CSRF-Token": csrf})
    assert r.status_code == 401
    assert SESSION_COOKIE not in r.cookies
    login(client, "admin")
    actions = [(e["user"], e["action"]) for e in client.get("/api/audit").json()["entries"]]
    assert ("technician", "login.failed") in actions and ("admin", "login") in actions


def test_csrf_required_on_login_and_on_every_state_change(client: TestClient) -> None:
    client.get("/api/login")
    r = client.post("/api/login", json={"name": "technician", "password": PASSWORD})
    assert r.status_code == 403 and "CSRF" in r.json()["detail"]
    r = client.post("/api/login", json={"name": "technician", "password": PASSWORD}, headers={"X-CSRF-Token": "forged"})
    assert r.status_code == 403
    login(client, "technician")
    good = client.headers.pop("X-CSRF-Token")
    for path in ("/api/control/take", "/api/estop", "/api/logout", "/api/comments"):
        assert client.post(path, json={}).status_code == 403, path
        assert client.post(path, json={}, headers={"X-CSRF-Token": "x" + good[1:]}).status_code == 403, path
    # the pre-session cookie value is not accepted once signed in
    assert (
        client.post(
            "/api/control/take", json={}, headers={"X-CSRF-Token": client.cookies[CSRF_COOKIE] + "x"}
        ).status_code
        == 403
    )
    assert client.app.state.station.lease.holder is None  # type: ignore[attr-defined]
    assert client.post("/api/control/take", json={}, headers={"X-CSRF-Token": good}).status_code == 200


def test_login_rate_limited(app_factory) -> None:  # type: ignore[no-untyped-def]
    c = app_factory(login_attempts=3)
    csrf = c.get("/api/login").json()["csrf"]
    h = {"X-CSRF-Token": csrf}
    codes = [
        c.post("/api/login", json={"name": "admin", "password": "wrong-pass-x"}, headers=h).status_code
        for _ in range(4)
    ]
    assert codes == [401, 401, 401, 429]
    r = c.post("/api/login", json={"name": "admin", "password": PASSWORD}, headers=h)
    assert r.status_code == 429 and int(r.headers["Retry-After"]) > 0  # even the right password waits


def test_logout_ends_the_session_server_side(client: TestClient) -> None:
    login(client, "supervisor")
    token = client.cookies[SESSION_COOKIE]
    assert client.post("/api/logout").status_code == 200
    other = TestClient(client.app)
    other.cookies.set(SESSION_COOKIE, token)
    assert other.get("/api/me").status_code == 401


def test_session_expires(app_factory) -> None:  # type: ignore[no-untyped-def]
    c = app_factory(session_hours=1e-9)
    csrf = c.get("/api/login").json()["csrf"]
    assert (
        c.post("/api/login", json={"name": "admin", "password": PASSWORD}, headers={"X-CSRF-Token": csrf}).status_code
        == 200
    )
    assert c.get("/api/me").status_code == 401


def test_openapi_served_to_signed_in_users(client: TestClient) -> None:
    assert client.get("/openapi.json").status_code == 401
    login(client, "supervisor")
    spec = client.get("/openapi.json").json()
    assert spec["info"]["title"] == "Tankside station"
    assert "/api/health" in spec["paths"] and "/api/estop" in spec["paths"]


def test_oversized_request_body_refused_before_reading(client: TestClient) -> None:
    from tankside.server.security.auth import MAX_BODY_BYTES

    login(client, "technician")
    big = b"x" * (MAX_BODY_BYTES + 1)
    r = client.post("/api/control/take", content=big, headers={"Content-Type": "application/json"})
    assert r.status_code == 413 and f"{MAX_BODY_BYTES + 1} bytes exceeds the limit" in r.json()["detail"]
    assert client.app.state.station.lease.holder is None  # type: ignore[attr-defined]
    assert client.post("/api/control/take", json={}).status_code == 200  # an ordinary body still passes


def _chunks(total: int, size: int = 2**20) -> Iterator[bytes]:
    sent = 0
    while sent < total:
        n = min(size, total - sent)
        yield b" " * n
        sent += n


def test_a_chunked_body_over_the_limit_is_refused_as_it_streams(client: TestClient) -> None:
    """No Content-Length (chunked transfer): the body is counted as it arrives; 413, and nothing changes."""
    from tankside.server.security.auth import MAX_BODY_BYTES

    login(client, "technician")
    r = client.post(
        "/api/control/take", content=_chunks(MAX_BODY_BYTES + 1), headers={"Content-Type": "application/json"}
    )
    assert "content-length" not in {k.lower() for k in r.request.headers}  # really sent chunked
    assert r.status_code == 413 and f"limit of {MAX_BODY_BYTES} bytes" in r.json()["detail"], r.text
    assert client.app.state.station.lease.holder is None  # type: ignore[attr-defined]
    r = client.post("/api/control/take", content=_chunks(2, 1), headers={"Content-Type": "application/json"})
    assert r.status_code == 422  # a small chunked body is read and judged as usual ("  " is not JSON)


def test_a_chunked_body_over_the_limit_is_refused_by_the_real_server(tmp_path: Path) -> None:
    """The same through uvicorn on loopback, streamed in 1 MiB chunks by ``requests``."""
    import requests
    from live_server import LiveServer
    from station_helpers import make_config
    from tankside.server.app import create_app
    from tankside.server.security.accounts import add_user
    from tankside.server.security.auth import MAX_BODY_BYTES

    app = create_app(make_config(tmp_path / "data"))
    add_user(app.state.station.db, "technician", "technician", PASSWORD)
    server = LiveServer(app, log_level="critical")
    server.start()
    try:
        s = requests.Session()
        csrf = s.get(f"{server.base}/api/login").json()["csrf"]
        me = s.post(
            f"{server.base}/api/login",
            json={"name": "technician", "password": PASSWORD},
            headers={"X-CSRF-Token": csrf},
        ).json()
        s.headers["X-CSRF-Token"] = me["csrf"]
        r = s.post(
            f"{server.base}/api/control/take",
            data=_chunks(MAX_BODY_BYTES + 2**20),
            headers={"Content-Type": "application/json"},
        )
        assert r.request.headers.get("Transfer-Encoding") == "chunked"
        assert r.status_code == 413 and f"limit of {MAX_BODY_BYTES} bytes" in r.json()["detail"], r.text
        assert app.state.station.lease.holder is None
        assert s.post(f"{server.base}/api/control/take", json={}).status_code == 200
    finally:
        server.stop()
