"""Browser sessions, roles, CSRF and login rate limiting.

* The session cookie ``tankside_session`` holds a random 256-bit token (HttpOnly, SameSite=Strict,
  Secure when the station runs under TLS); the server keeps the token, its user, its CSRF token and
  its expiry in the database, so signing out or expiry revokes it at once.
* CSRF: every state-changing request (POST, PUT, PATCH, DELETE) of a signed-in browser must carry
  header ``X-CSRF-Token`` equal to its session's CSRF token (the page reads it from the readable
  cookie ``tankside_csrf``).  The login request itself is checked the same way against the
  pre-session ``tankside_csrf`` cookie that ``GET /api/login`` sets (double-submit).
* Roles: ``technician`` moves hardware and records, ``supervisor`` reviews and comments, ``admin``
  manages accounts and configuration.  Missing session → 401, wrong role → 403.  The API schema and its
  pages (``/openapi.json``, ``/docs``, ``/redoc``) need a session too.
* Sign-in limiting (:class:`LoginLimiter`) slows guessing without locking the operator out: backoff per
  (account, client), a station-wide ceiling, and a *device cookie* (``tankside_device``, HttpOnly, sent only to
  ``/api/login``) that a browser receives on a successful sign-in: its later attempts for that account are
  limited on their own, so somebody else's failures never hold it back.
* A full disk or a database that refuses writes does not stop sign-in: the session is then kept in memory
  (until it ends or the station restarts) and an audit entry that cannot be written is reported, not raised
  (:func:`audit`).
"""

from __future__ import annotations

import datetime as dt
import hashlib
import hmac
import logging
import math
import os
import secrets
import threading
import time
import weakref
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fastapi import HTTPException, Request
from sqlalchemy import delete, select
from sqlalchemy.exc import SQLAlchemyError
from starlette.middleware.base import BaseHTTPMiddleware, RequestResponseEndpoint
from starlette.responses import JSONResponse, RedirectResponse, Response
from tankside.server.db import BrowserSession, Database, User, utcnow

log = logging.getLogger(__name__)
SESSION_COOKIE = "tankside_session"
CSRF_COOKIE = "tankside_csrf"
DEVICE_COOKIE = "tankside_device"
CSRF_HEADER = "x-csrf-token"
UNSAFE_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})
LOGIN_PATH = "/api/login"
PUBLIC_API = frozenset({"/api/health", LOGIN_PATH})  # the only /api/ paths answered without a session
API_SCHEMA = frozenset({"/openapi.json"})  # answered 401 without a session
API_PAGES = frozenset({"/docs", "/docs/oauth2-redirect", "/redoc"})  # sent to /login without a session
MAX_BODY_BYTES = 48 * 2**20  # the largest request body a state change may declare (a 20 MiB QTM export as JSON)


@dataclass(frozen=True)
class Principal:
    """The signed-in user behind one request."""

    name: str
    role: str
    token: str
    csrf: str
    expires_at: dt.datetime
    in_memory: bool = False  # the database refused to store it (disk full): it ends with the station


def client_of(request: Request) -> str:
    """The client's address: the peer, or the forwarded client behind a trusted proxy (client_address.py)."""
    return request.client.host if request.client else ""


@dataclass
class _Fallback:
    """Per database: sessions it could not store, and tokens it could not delete (both kept in memory)."""

    sessions: dict[str, tuple[Principal, int]] = field(default_factory=dict)  # token → (principal, user id)
    revoked: set[str] = field(default_factory=set)
    lock: threading.Lock = field(default_factory=threading.Lock)


_FALLBACK: weakref.WeakKeyDictionary[Database, _Fallback] = weakref.WeakKeyDictionary()
_FALLBACK_LOCK = threading.Lock()


def _fallback(db: Database) -> _Fallback:
    with _FALLBACK_LOCK:
        fb = _FALLBACK.get(db)
        if fb is None:
            fb = _FALLBACK[db] = _Fallback()
        return fb


def storage_error(exc: BaseException) -> str:
    """A short reason for a failed database write, e.g. ``database or disk is full``."""
    orig = getattr(exc, "orig", None) or exc
    return f"{type(orig).__name__}: {orig}".splitlines()[0][:200]


def audit(db: Database, user: str, action: str, target: str = "", client: str = "", **detail: Any) -> str:
    """Append an audit entry; never raises.  Returns ``""``, or why it could not be written (disk full…)."""
    try:
        db.audit(user, action, target=target, client=client, **detail)
    except (SQLAlchemyError, OSError) as exc:
        reason = storage_error(exc)
        log.error("audit entry %s by %s not written: %s", action, user, reason)
        return f"audit entry not written: {reason}"
    return ""


def create_session(db: Database, user: User, hours: float, client: str) -> Principal:
    """Start a session for ``user`` lasting ``hours``; returns its principal.

    When the database refuses the write (disk full, read-only), the session is kept in memory instead
    (``in_memory=True``): signing in still works, the session ends at sign-out or when the station restarts."""
    token, csrf = secrets.token_urlsafe(32), secrets.token_urlsafe(32)
    expires = utcnow() + dt.timedelta(hours=hours)
    try:
        with db.session() as s:
            s.execute(delete(BrowserSession).where(BrowserSession.expires_at < utcnow()))
            s.add(BrowserSession(token=token, user_id=user.id, csrf=csrf, expires_at=expires, client=client))
    except (SQLAlchemyError, OSError) as exc:
        log.error("session for %s kept in memory only: %s", user.name, storage_error(exc))
        p = Principal(user.name, user.role, token, csrf, expires, in_memory=True)
        fb = _fallback(db)
        with fb.lock:
            fb.sessions[token] = (p, user.id)
        return p
    return Principal(user.name, user.role, token, csrf, expires)


def _memory_session(db: Database, token: str) -> Principal | None:
    fb = _fallback(db)
    with fb.lock:
        got = fb.sessions.get(token)
    if got is None:
        return None
    p, uid = got
    try:
        with db.session() as s:
            user = s.get(User, uid)
            alive = user is not None and user.active
    except (SQLAlchemyError, OSError):
        alive = True  # the account cannot be read back either: the session stands until it expires
    if p.expires_at <= utcnow() or not alive:
        with fb.lock:
            fb.sessions.pop(token, None)
        return None
    return p


def lookup_session(db: Database, token: str | None) -> Principal | None:
    """The principal of a live session token, or None (unknown, expired, signed out or disabled user)."""
    if not token or len(token) > 64:
        return None
    fb = _FALLBACK.get(db)
    if fb is not None and (fb.sessions or fb.revoked):
        if token in fb.revoked:
            return None
        if token in fb.sessions:
            return _memory_session(db, token)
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
            expired = sess.token
        else:
            return Principal(user.name, user.role, sess.token, sess.csrf, sess.expires_at)
    try:
        end_session(db, expired)
    except (SQLAlchemyError, OSError):
        pass
    return None


def end_session(db: Database, token: str) -> None:
    """End a session; when the database cannot delete it, the token is refused from memory instead."""
    fb = _fallback(db)
    with fb.lock:
        fb.sessions.pop(token, None)
    try:
        with db.session() as s:
            s.execute(delete(BrowserSession).where(BrowserSession.token == token))
    except (SQLAlchemyError, OSError) as exc:
        log.error("session end kept in memory only: %s", storage_error(exc))
        with fb.lock:
            fb.revoked.add(token)


def end_sessions_of(db: Database, user_id: int) -> None:
    fb = _fallback(db)
    with fb.lock:
        for tok in [t for t, (_, uid) in fb.sessions.items() if uid == user_id]:
            del fb.sessions[tok]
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
        if principal is None and (
            ((path == "/api" or path.startswith("/api/")) and path not in PUBLIC_API) or path in API_SCHEMA
        ):
            # 401 before anything else looks at the request (a malformed body would otherwise be a 400/422)
            return JSONResponse({"detail": "sign in first"}, status_code=401, headers={"WWW-Authenticate": "Cookie"})
        if principal is None and path in API_PAGES:
            return RedirectResponse("/login", status_code=303)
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
                return JSONResponse(
                    {"detail": f"request body of {int(declared)} bytes exceeds the limit of {MAX_BODY_BYTES} bytes"},
                    status_code=413,
                )
        return await call_next(request)


@dataclass
class _Backoff:
    failures: int = 0
    last: float = 0.0


class LoginLimiter:
    """Failed sign-ins slow the next ones, per (account, client) and station-wide.

    * Per (account, client): ``free`` failures are free; after that each attempt waits ``base_s`` × 2^(n − free)
      after the last failure (1 s, 2 s, 4 s … at most ``max_s``).  A key's count is forgotten ``forget_s`` after
      its last failure, or at a successful sign-in.  A browser holding a valid device cookie for the account is
      its own client (``device:…``), whatever its address.
    * Station-wide: more than ``ceiling`` failures within ``window_s``, all accounts and clients together (from
      any number of addresses), make every attempt *without* a device cookie wait until the window has room.

    An attempt that is refused (429) is not a failure: it never reaches the password check.
    """

    def __init__(
        self,
        free: int = 5,
        window_s: float = 60.0,
        ceiling: int = 30,
        base_s: float = 1.0,
        max_s: float = 300.0,
        forget_s: float = 900.0,
        max_keys: int = 10_000,
    ) -> None:
        self.free, self.window_s, self.ceiling = free, window_s, ceiling
        self.base_s, self.max_s, self.forget_s, self.max_keys = base_s, max_s, forget_s, max_keys
        self._keys: dict[str, _Backoff] = {}
        self._recent: deque[float] = deque()  # station-wide failures (attempts without a device cookie)
        self._lock = threading.Lock()

    @staticmethod
    def key(name: str, client: str, device: str | None = None) -> str:
        return f"device:{device}:{name}" if device else f"client:{client}:{name}"

    def _wait_key(self, b: _Backoff, now: float) -> float:
        if b.failures < self.free:
            return 0.0
        delay = min(self.base_s * 2.0 ** (b.failures - self.free), self.max_s)
        return max(0.0, delay - (now - b.last))

    def retry_after(self, name: str, client: str, device: str | None = None) -> tuple[float, str]:
        """(seconds until an attempt is allowed, why) — (0, "") when allowed now."""
        now = time.monotonic()
        with self._lock:
            b = self._keys.get(self.key(name, client, device))
            wait = self._wait_key(b, now) if b is not None else 0.0
            if wait > 0:
                return wait, f"{b.failures if b else 0} failed sign-ins for {name!r} from this client"
            if device is None:
                while self._recent and now - self._recent[0] > self.window_s:
                    self._recent.popleft()
                if len(self._recent) >= self.ceiling:
                    return (
                        self.window_s - (now - self._recent[0]),
                        f"{len(self._recent)} failed sign-ins at this station in the last {self.window_s:.0f} s "
                        f"(a browser that signed in here before is not held back)",
                    )
            return 0.0, ""

    def failed(self, name: str, client: str, device: str | None = None) -> None:
        now = time.monotonic()
        with self._lock:
            if len(self._keys) >= self.max_keys:  # rotating addresses behind a proxy: keep memory bounded
                for k in [k for k, b in self._keys.items() if now - b.last > self.forget_s] or list(self._keys)[:1]:
                    del self._keys[k]
            k = self.key(name, client, device)
            b = self._keys.setdefault(k, _Backoff())
            if b.failures and now - b.last > self.forget_s:
                b.failures = 0
            b.failures += 1
            b.last = now
            if device is None:
                self._recent.append(now)

    def succeeded(self, name: str, client: str, device: str | None = None) -> None:
        with self._lock:
            self._keys.pop(self.key(name, client, device), None)


def retry_header(wait_s: float) -> str:
    """``Retry-After`` value: whole seconds, at least 1."""
    return str(max(1, math.ceil(wait_s)))


class DeviceCookies:
    """Signed ``tankside_device`` cookies: ``<account>.<random id>.<HMAC-SHA256>`` under a per-station key.

    The key lives in ``<data>/device_key`` (created once, mode 0600); where it cannot be written (disk full,
    read-only) a key for this run only is used, so cookies issued then stop counting at the next start."""

    def __init__(self, data_dir: Path | None) -> None:
        self.key = self._load(data_dir)

    @staticmethod
    def _load(data_dir: Path | None) -> bytes:
        if data_dir is None:
            return secrets.token_bytes(32)
        p = Path(data_dir) / "device_key"
        try:
            got = p.read_bytes()
            if len(got) >= 32:
                return got
        except OSError:
            pass
        key = secrets.token_bytes(32)
        tmp = p.with_name(f".device_key.{os.getpid()}.tmp")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            with os.fdopen(fd, "wb") as f:
                f.write(key)
            os.replace(tmp, p)  # atomic: a crash leaves no half key
        except OSError as exc:
            log.warning("device key not stored (%s): device cookies last until the station restarts", exc)
            tmp.unlink(missing_ok=True)
        return key

    def _sign(self, name: str, ident: str) -> str:
        return hmac.new(self.key, f"{name}.{ident}".encode(), hashlib.sha256).hexdigest()[:43]

    def issue(self, name: str) -> str:
        ident = secrets.token_urlsafe(16)
        return f"{name}.{ident}.{self._sign(name, ident)}"

    def device_of(self, cookie: str | None, name: str) -> str | None:
        """The device id when ``cookie`` is a valid device cookie for account ``name``, else None."""
        if not cookie or len(cookie) > 200:
            return None
        parts = cookie.rsplit(".", 2)
        if len(parts) != 3 or parts[0] != name:
            return None
        _, ident, mac = parts
        return ident if hmac.compare_digest(mac, self._sign(name, ident)) else None
