"""Issue 16, item 4: security headers on every answer, the Host check, the API schema and docs behind sign-in,
secrets redacted from /api/config, the CSRF cookie cleared at sign-out.  Through uvicorn: real headers."""

from __future__ import annotations

import http.client
from pathlib import Path

import requests
from security_helpers import live_station, session_as
from tankside.server.config import parse_config


def _raw_get(base: str, path: str, host: str) -> tuple[int, str]:
    """GET with an arbitrary Host header (what a page on a re-pointed DNS name sends)."""
    hostport = base.removeprefix("http://")
    conn = http.client.HTTPConnection(hostport, timeout=10)
    conn.putrequest("GET", path, skip_host=True)
    conn.putheader("Host", host)
    conn.endheaders()
    r = conn.getresponse()
    body = r.read().decode()
    conn.close()
    return r.status, body


def test_every_answer_carries_the_security_headers(tmp_path: Path) -> None:
    with live_station(tmp_path / "d") as live:
        anon = requests.Session()
        answers = {
            "/": anon.get(f"{live.base}/", allow_redirects=False),
            "/login": anon.get(f"{live.base}/login"),
            "/api/health": anon.get(f"{live.base}/api/health"),
            "/api/me (401)": anon.get(f"{live.base}/api/me"),
            "/static/pages/login.js": anon.get(f"{live.base}/static/pages/login.js"),
            "/nowhere (404)": anon.get(f"{live.base}/nowhere"),
        }
        assert answers["/"].status_code == 303 and answers["/api/me (401)"].status_code == 401
        assert "e-stop button" in answers["/login"].text  # the stop that needs no sign-in, said where it matters
        for what, r in answers.items():
            csp = r.headers.get("Content-Security-Policy", "")
            assert "frame-ancestors 'none'" in csp and "script-src 'self'" in csp, (what, csp)
            assert "unsafe-inline" not in csp and "style-src 'self'" in csp, (what, csp)
            assert r.headers.get("X-Content-Type-Options") == "nosniff", what
            assert r.headers.get("Referrer-Policy") == "no-referrer", what
            assert r.headers.get("X-Frame-Options") == "DENY", what
            assert "server" not in {k.lower() for k in r.headers}, what  # no "uvicorn" banner
        s = session_as(live.base, "technician")
        page = s.get(f"{live.base}/")
        assert page.status_code == 200 and "frame-ancestors 'none'" in page.headers["Content-Security-Policy"]
        assert "<script>" not in page.text and " style=" not in page.text  # why no 'unsafe-inline' is needed


def test_unknown_host_names_are_refused(tmp_path: Path) -> None:
    with live_station(tmp_path / "d", allowed_hosts=["tankside.lab.example.org"]) as live:
        port = live.base.rsplit(":", 1)[1]
        status, body = _raw_get(live.base, "/api/health", f"rebind.attacker.example:{port}")
        assert status == 400 and "allowed_hosts" in body
        for host in (f"127.0.0.1:{port}", f"localhost:{port}", "tankside.lab.example.org", f"[::1]:{port}"):
            assert _raw_get(live.base, "/api/health", host)[0] == 200, host


def test_api_schema_and_docs_need_a_session(tmp_path: Path) -> None:
    with live_station(tmp_path / "d") as live:
        anon = requests.Session()
        assert anon.get(f"{live.base}/openapi.json").status_code == 401
        for page in ("/docs", "/redoc"):
            r = anon.get(f"{live.base}{page}", allow_redirects=False)
            assert r.status_code == 303 and r.headers["Location"] == "/login", page
        s = session_as(live.base, "supervisor")
        assert "/api/estop" in s.get(f"{live.base}/openapi.json").json()["paths"]
        for page in ("/docs", "/redoc"):
            assert s.get(f"{live.base}{page}").status_code == 200


def test_config_redacts_the_database_password_and_logout_clears_the_csrf_cookie(tmp_path: Path) -> None:
    with live_station(tmp_path / "d") as live:
        url = "postgresql+psycopg://tankside:s3cret-pw@db.lab/tankside"
        cfg = live.st.config
        live.st.config = parse_config(cfg.model_dump() | {"station": cfg.station.model_dump() | {"database_url": url}})
        s = session_as(live.base, "supervisor")
        r = s.get(f"{live.base}/api/config")
        assert "s3cret-pw" not in r.text
        assert r.json()["config"]["station"]["database_url"] == "postgresql+psycopg://tankside:***@db.lab/tankside"
        assert s.cookies.get("tankside_csrf")
        out = s.post(f"{live.base}/api/logout")
        assert out.status_code == 200
        cleared = [v for k, v in out.raw.headers.items() if k.lower() == "set-cookie"]
        assert any(c.startswith("tankside_csrf=") and "Max-Age=0" in c for c in cleared), cleared
        assert s.cookies.get("tankside_csrf") is None and s.cookies.get("tankside_session") is None
