"""Security headers on every answer, and the Host check.

:class:`SecurityHeadersMiddleware` adds to every HTTP response (pages, API, errors, 401s):

* ``Content-Security-Policy`` — the station's own pages load only their own scripts and styles (no inline
  script or style anywhere in ``web/``, so no ``'unsafe-inline'``), images from the station, ``blob:``
  (camera previews) and ``data:``; they may frame only the station (the 3D view) and may not be framed
  (``frame-ancestors 'none'``).  Two exceptions, both behind sign-in: the 3D view under ``/viser/`` is
  viser's single-file client (inline module script, injected styles, WebAssembly), so it gets
  ``'unsafe-inline'`` and ``'wasm-unsafe-eval'`` and may be framed by the station's own shell; the API docs
  (``/docs``, ``/redoc``) are FastAPI's pages that load Swagger UI / ReDoc from a CDN with an inline starter.
* ``X-Content-Type-Options: nosniff``, ``Referrer-Policy: no-referrer``, ``X-Frame-Options`` (DENY, or
  SAMEORIGIN for ``/viser/``), ``Cross-Origin-Opener-Policy: same-origin``.

:class:`HostCheckMiddleware` answers 400 to a request whose ``Host`` is not one of the station's names
(loopback names, ``[station] host`` and ``[station] allowed_hosts``): a page on another site whose name was
re-pointed at 127.0.0.1 (DNS rebinding) cannot talk to the station.  Starlette's ``TrustedHostMiddleware`` is
not used: it cuts ``[::1]:8000`` at the first colon.
"""

from __future__ import annotations

import json
from collections.abc import Iterable

from starlette.types import ASGIApp, Message, Receive, Scope, Send

PAGE_CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' blob: data:; "
    "connect-src 'self'; font-src 'self'; media-src 'self' blob:; worker-src 'self'; frame-src 'self'; "
    "object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'"
)
VISER_CSP = (
    "default-src 'self'; script-src 'self' 'unsafe-inline' 'wasm-unsafe-eval' blob:; "
    "style-src 'self' 'unsafe-inline'; img-src 'self' blob: data:; connect-src 'self' blob: data:; "
    "font-src 'self' data:; worker-src 'self' blob:; object-src 'none'; base-uri 'none'; "
    "form-action 'none'; frame-ancestors 'self'"
)
DOCS_CSP = (
    "default-src 'self'; script-src 'self' 'unsafe-inline' https://cdn.jsdelivr.net; "
    "style-src 'self' 'unsafe-inline' https://cdn.jsdelivr.net https://fonts.googleapis.com; "
    "img-src 'self' data: https://fastapi.tiangolo.com https://cdn.redoc.ly; "
    "font-src 'self' https://fonts.gstatic.com; worker-src 'self' blob:; connect-src 'self'; "
    "object-src 'none'; base-uri 'none'; frame-ancestors 'none'"
)
DOCS_PATHS = frozenset({"/docs", "/docs/oauth2-redirect", "/redoc"})
COMMON = [
    (b"x-content-type-options", b"nosniff"),
    (b"referrer-policy", b"no-referrer"),
    (b"cross-origin-opener-policy", b"same-origin"),
]


def headers_for(path: str) -> list[tuple[bytes, bytes]]:
    """The security headers of an answer to ``path``."""
    if path == "/viser" or path.startswith("/viser/"):
        csp, frame = VISER_CSP, b"SAMEORIGIN"
    elif path in DOCS_PATHS:
        csp, frame = DOCS_CSP, b"DENY"
    else:
        csp, frame = PAGE_CSP, b"DENY"
    return [(b"content-security-policy", csp.encode()), (b"x-frame-options", frame), *COMMON]


class SecurityHeadersMiddleware:
    """Pure ASGI middleware: the headers above on every HTTP response (replacing any the app set)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        extra = headers_for(scope.get("path", ""))
        names = {k for k, _ in extra}

        async def with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                kept = [(k, v) for k, v in message.get("headers", []) if k.lower() not in names]
                message = {**message, "headers": kept + extra}
            await send(message)

        await self.app(scope, receive, with_headers)


LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")


def host_of(header: str) -> str:
    """The name part of a ``Host`` header: ``[::1]:8000`` → ``::1``, ``Example.org:80`` → ``example.org``."""
    h = header.strip().lower()
    if h.startswith("["):
        return h[1 : h.find("]")] if "]" in h else h
    return h.rsplit(":", 1)[0] if h.count(":") == 1 else h


class HostCheckMiddleware:
    """Pure ASGI middleware: 400 (HTTP) or close 1008 (WebSocket) unless ``Host`` names the station.

    ``testserver`` (Starlette's in-process TestClient) is accepted only from the TestClient's own transport,
    whose peer is the literal ``testclient``: nothing that arrives over a network has that peer.
    """

    def __init__(self, app: ASGIApp, names: Iterable[str]) -> None:
        self.app = app
        self.names = frozenset(host_of(n) for n in (*LOOPBACK_NAMES, *names) if n and n not in ("0.0.0.0", "::"))

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        raw = dict(scope.get("headers", [])).get(b"host", b"").decode("latin-1")
        host = host_of(raw)
        peer = (scope.get("client") or ("",))[0]
        if host in self.names or (host == "testserver" and peer == "testclient"):
            await self.app(scope, receive, send)
            return
        if scope["type"] == "websocket":
            await receive()  # websocket.connect
            await send({"type": "websocket.close", "code": 1008, "reason": "unknown host"})
            return
        body = json.dumps(
            {
                "detail": f"host {raw[:100]!r} is not one of this station's names; add it to "
                f"[station] allowed_hosts in the rig configuration"
            }
        ).encode()
        await send(
            {
                "type": "http.response.start",
                "status": 400,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())],
            }
        )
        await send({"type": "http.response.body", "body": body})
