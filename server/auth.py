"""Browser sessions, roles, CSRF and login rate limiting.

* The session cookie ``tankside_session`` holds a random 256-bit token (HttpOnly, SameSite=Strict,
  Secure when the station runs under TLS); the server keeps the token, its user, its CSRF token and
  its expiry in the database, so signing out or expiry revokes it at once.
* CSRF: every state-changing request (POST, PUT, PATCH, DELETE) of a signed-in browser must carry
  header ``X-CSRF-Token`` equal to its session's CSRF token (the page reads it from the readable
  cookie ``tankside_csrf``).  The login request itself is checked the same way against the
  pre-session ``tankside_csrf`` cookie that ``GET /api/login`` sets (double-submit).
* Roles: ``technician`` moves hardware and records, ``supervisor`` reviews and comments, ``admin``
  manages accounts and configuration.  Missing session → 401, wrong role → 403.
"""

from __future__ import annotations

import datetime as dt
import hmac
import secrets
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from fastapi import HTTPException, Request
from sqlalchemy import delete, select
from starlette.middleware.base import BaseHTTPMiddleware, RequestResponseEndpoint
from starlette.responses import JSONResponse, Response

from .db import BrowserSession, Database, User, utcnow

SESSION_COOKIE = "tankside_session"
CSRF_COOKIE = "tankside_csrf"
CSRF_HEADER = "x-csrf-token"
UNSAFE_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})
LOGIN_PATH = "/api/login"
PUBLIC_API = frozenset({"/api/health", LOGIN_PATH})  # the only /api/ paths answered without a session
MAX_BODY_BYTES = 48 * 2**20  # the largest request body a state change may declare (a 20 MiB QTM export as JSON)


@dataclass(frozen=True)
class Principal:
    """The signed-in user behind one request."""

    name: str
    role: str
    token: str
    csrf: str
    expires_at: dt.datetime


def client_of(request: Request) -> str:
    return request.client.host if request.client else ""


def create_session(db: Database, user: User, hours: float, client: str) -> Principal:
    """Start a session for ``user`` lasting ``hours``; returns its principal."""
    token, csrf = secrets.token_urlsafe(32), secrets.token_urlsafe(32)
    expires = utcnow() + dt.timedelta(hours=hours)
    with db.session() as s:
        s.execute(delete(BrowserSession).where(BrowserSession.expires_at < utcnow()))
        s.add(BrowserSession(token=token, user_id=user.id, csrf=csrf, expires_at=expires, client=client))
    return Principal(user.name, user.role, token, csrf, expires)


def lookup_session(db: Database, token: str | None) -> Principal | None:
    """The principal of a live session token, or None (unknown, expired or disabled user)."""
    if not token or len(token) > 64:
        return None
    with db.session() as s:
        row = s.execute(
            select(BrowserSession, User)
            .join(User, User.id == BrowserSession.user_id)
            .where(BrowserSession.token == token)
        ).first()
        if row is None:
            return None
        sess, user = row
        if sess.expires_at <= utcnow() or not user.active:
            s.delete(sess)
            return None
        return Principal(user.name, user.role, sess.token, sess.csrf, sess.expires_at)


def end_session(db: Database, token: str) -> None:
    with db.session() as s:
        s.execute(delete(BrowserSession).where(BrowserSession.token == token))


def end_sessions_of(db: Database, user_id: int) -> None:
    with db.session() as s:
        s.execute(delete(BrowserSession).where(BrowserSession.user_id == user_id))


def principal_of(request: Request) -> Principal | None:
    """The principal the middleware found for this request (or None)."""
    return getattr(request.state, "principal", None)


def current_user(request: Request) -> Principal:
    """Dependency: the signed-in user, else 401."""
    p = principal_of(request)
    if p is None:
        raise HTTPException(401, "sign in first", headers={"WWW-Authenticate": "Cookie"})
    return p


def require_role(*roles: str) -> Callable[[Request], Principal]:
    """Dependency factory: the signed-in user if their role is one of ``roles``, else 401/403."""

    def dep(request: Request) -> Principal:
        p = current_user(request)
        if p.role not in roles:
            raise HTTPException(403, f"role {p.role!r} may not do this (needs {' or '.join(roles)})")
        return p

    return dep


class SessionCsrfMiddleware(BaseHTTPMiddleware):
    """Resolves the session cookie to a principal and enforces CSRF on state-changing requests."""

    def __init__(self, app: object, db: Database) -> None:
        super().__init__(app)  # type: ignore[arg-type]
        self.db = db

    async def dispatch(self, request: Request, call_next: RequestResponseEndpoint) -> Response:
        principal = lookup_session(self.db, request.cookies.get(SESSION_COOKIE))
        request.state.principal = principal
        path = request.url.path
        if principal is None and (path == "/api" or path.startswith("/api/")) and path not in PUBLIC_API:
            # 401 before anything else looks at the request (a malformed body would otherwise be a 400/422)
            return JSONResponse({"detail": "sign in first"}, status_code=401, headers={"WWW-Authenticate": "Cookie"})
        if request.method in UNSAFE_METHODS:
            sent = request.headers.get(CSRF_HEADER, "")
            if principal is not None:
                expected = principal.csrf
            elif request.url.path == LOGIN_PATH:
                expected = request.cookies.get(CSRF_COOKIE, "")
            else:
                expected = None  # no session: answered 401 above (or a public path)
            if expected is not None and not (sent and expected and hmac.compare_digest(sent, expected)):
                return JSONResponse({"detail": "CSRF token missing or wrong"}, status_code=403)
            declared = request.headers.get("content-length", "")
            if declared.isdigit() and int(declared) > MAX_BODY_BYTES:  # refused before the body is read
                return JSONResponse({"detail": f"request body of {int(declared)} bytes exceeds the limit of "
                                               f"{MAX_BODY_BYTES} bytes"}, status_code=413)
        return await call_next(request)


class LoginLimiter:
    """At most ``limit`` failed logins per ``window_s`` per client address and per user name."""

    def __init__(self, limit: int = 5, window_s: float = 60.0) -> None:
        self.limit, self.window_s = limit, window_s
        self._fails: dict[str, deque[float]] = {}
        self._lock = threading.Lock()

    def _recent(self, key: str, now: float) -> deque[float]:
        q = self._fails.setdefault(key, deque())
        while q and now - q[0] > self.window_s:
            q.popleft()
        return q

    def retry_after(self, *keys: str) -> float:
        """Seconds until another attempt is allowed (0 when allowed now)."""
        now = time.monotonic()
        with self._lock:
            wait = 0.0
            for k in keys:
                q = self._recent(k, now)
                if len(q) >= self.limit:
                    wait = max(wait, self.window_s - (now - q[0]))
            return wait

    def failed(self, *keys: str) -> None:
        now = time.monotonic()
        with self._lock:
            for k in keys:
                self._recent(k, now).append(now)

    def succeeded(self, *keys: str) -> None:
        with self._lock:
            for k in keys:
                self._fails.pop(k, None)
