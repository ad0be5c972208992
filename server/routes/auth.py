"""``/api/login``, ``/api/logout``, ``/api/me`` and the public ``/api/health``."""

from __future__ import annotations

import secrets
import time
from typing import Any

from fastapi import APIRouter, Depends, HTTPException, Request, Response
from pydantic import BaseModel, Field
from tankside.server.security import accounts
from tankside.server.security.auth import (
    CSRF_COOKIE,
    DEVICE_COOKIE,
    LOGIN_PATH,
    SESSION_COOKIE,
    DeviceCookies,
    Principal,
    audit,
    client_of,
    create_session,
    current_user,
    end_session,
    retry_header,
)
from tankside.server.station import Station, get_station, version

router = APIRouter(prefix="/api")
DEVICE_COOKIE_DAYS = 365
_throttle_logged: dict[str, float] = {}  # limiter key → when its last login.throttled entry was written


class Credentials(BaseModel):
    name: str = Field(min_length=1, max_length=64)
    password: str = Field(min_length=1, max_length=1024)


def _secure(request: Request, st: Station) -> bool:
    return st.config.station.tls or request.url.scheme == "https"


def _devices(request: Request) -> DeviceCookies:
    devices: DeviceCookies | None = getattr(request.app.state, "devices", None)
    if devices is None:  # an app built without create_app's wiring: cookies for this run only
        devices = request.app.state.devices = DeviceCookies(None)
    return devices


def _storage_alarm(st: Station, text: str) -> None:
    st.publish({"type": "alarm", "level": "error", "text": text})


def _me(p: Principal, st: Station) -> dict[str, Any]:
    return {
        "name": p.name,
        "role": p.role,
        "csrf": p.csrf,
        "expires_at": p.expires_at.isoformat() + "Z",
        "has_control": st.lease.held_by(p.name),
    }


@router.get("/health")
def health(st: Station = Depends(get_station)) -> dict[str, Any]:
    """Station version and the state of every device (no sign-in needed)."""
    return {"status": "ok", "version": version(), "devices": st.registry.health()}


@router.get("/login")
def login_form(request: Request, response: Response, st: Station = Depends(get_station)) -> dict[str, str]:
    """Issue the pre-session CSRF cookie the login request must echo in ``X-CSRF-Token``."""
    token = request.cookies.get(CSRF_COOKIE) or secrets.token_urlsafe(32)
    response.set_cookie(CSRF_COOKIE, token, samesite="strict", secure=_secure(request, st), path="/")
    return {"csrf": token}


@router.post("/login")
def login(
    creds: Credentials, request: Request, response: Response, st: Station = Depends(get_station)
) -> dict[str, Any]:
    """Sign in; sets the HttpOnly session cookie. Too many failures → 429 with Retry-After.

    Failures slow further attempts per (account, client) and station-wide; a browser that signed in here
    before (device cookie) is limited on its own.  The emergency stop never depends on this: the rig
    controller's e-stop input stops the plunger and the trigger without the station (README)."""
    client = client_of(request)
    devices = _devices(request)
    device = devices.device_of(request.cookies.get(DEVICE_COOKIE), creds.name)
    wait, why = st.limiter.retry_after(creds.name, client, device)
    if wait > 0:
        key = st.limiter.key(creds.name, client, device)
        now = time.monotonic()
        if now - _throttle_logged.get(key, -1e9) > 60:  # one entry a minute per key: a flood cannot fill the log
            if len(_throttle_logged) > 10_000:
                _throttle_logged.clear()
            _throttle_logged[key] = now
            audit(st.db, creds.name, "login.throttled", client=client, reason=why)
        raise HTTPException(
            429,
            f"too many failed sign-ins ({why}); try again in {retry_header(wait)} s",
            headers={"Retry-After": retry_header(wait)},
        )
    user = accounts.verify(st.db, creds.name, creds.password)
    if user is None:
        st.limiter.failed(creds.name, client, device)
        audit(st.db, creds.name, "login.failed", client=client, known_device=device is not None)
        raise HTTPException(401, "wrong user name or password")
    st.limiter.succeeded(creds.name, client, device)
    p = create_session(st.db, user, st.config.station.session_hours, client)
    secure = _secure(request, st)
    max_age = int(st.config.station.session_hours * 3600)
    response.set_cookie(
        SESSION_COOKIE, p.token, max_age=max_age, httponly=True, samesite="strict", secure=secure, path="/"
    )
    response.set_cookie(CSRF_COOKIE, p.csrf, max_age=max_age, samesite="strict", secure=secure, path="/")
    if device is None:
        response.set_cookie(
            DEVICE_COOKIE,
            devices.issue(p.name),
            max_age=DEVICE_COOKIE_DAYS * 86400,
            httponly=True,
            samesite="strict",
            secure=secure,
            path=LOGIN_PATH,
        )
    audit_error = audit(st.db, p.name, "login", client=client, role=p.role)
    out = _me(p, st)
    problems = []
    if p.in_memory:
        problems.append(
            "this sign-in could not be stored (the station's database or disk is full): it lasts "
            "until you sign out or the station restarts"
        )
    if audit_error:
        problems.append(audit_error)
    if problems:
        out["warning"] = "; ".join(problems)
        _storage_alarm(st, f"storage failing: {out['warning']}")
    return out


@router.post("/logout")
def logout(
    request: Request,
    response: Response,
    p: Principal = Depends(current_user),
    st: Station = Depends(get_station),
) -> dict[str, str]:
    """Sign out (ends the session server-side, clears the session and CSRF cookies, releases control if held)."""
    end_session(st.db, p.token)
    if st.lease.release(p.name):
        audit(st.db, p.name, "control.release", client=client_of(request), reason="sign-out")
        st.publish({"type": "lease", **st.lease.snapshot()})
    response.delete_cookie(SESSION_COOKIE, path="/")
    response.delete_cookie(CSRF_COOKIE, path="/")
    audit(st.db, p.name, "logout", client=client_of(request))
    return {"status": "signed out"}


@router.get("/me")
def me(p: Principal = Depends(current_user), st: Station = Depends(get_station)) -> dict[str, Any]:
    """Who is signed in, their role, CSRF token and whether they hold control."""
    return _me(p, st)
