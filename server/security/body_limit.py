"""A cap on request bodies as they stream in, whatever the request declares.

:class:`~tankside.server.security.auth.SessionCsrfMiddleware` refuses a state change whose ``Content-Length`` is over
:data:`~tankside.server.security.auth.MAX_BODY_BYTES` before anything is read (after the sign-in and CSRF checks).  A
chunked body (no Content-Length) is counted here as it arrives: the read that passes the limit fails, so the
handler stops before it acts, and its answer is replaced by a 413 that names the limit.

Starlette's own ``RequestBodyLimitMiddleware`` (``FastAPI(max_body_size=...)``) is not used: it turns every
answer to a request that *declares* a long body, the 401 and 403 included, into a plain-text "Content Too Large".
"""

from __future__ import annotations

import json

from starlette.types import ASGIApp, Message, Receive, Scope, Send


class BodyTooLarge(Exception):
    """Raised to the handler reading a body that has passed the limit."""


class BodyLimitMiddleware:
    """Pure ASGI middleware: at most ``limit`` bytes of request body per HTTP request (413 beyond)."""

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        seen = 0
        over = False
        started = False

        async def counted() -> Message:
            nonlocal seen, over
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.limit:
                    over = True
                    raise BodyTooLarge(seen)
            return message

        async def answer(message: Message) -> None:
            nonlocal started
            if over:  # the handler failed on the read; whatever it answers becomes the 413
                if message["type"] == "http.response.start" and not started:
                    started = True
                    body = json.dumps(
                        {
                            "detail": f"request body exceeds the limit of {self.limit} bytes "
                            f"({seen} bytes received before it was refused)"
                        }
                    ).encode()
                    await send(
                        {
                            "type": "http.response.start",
                            "status": 413,
                            "headers": [
                                (b"content-type", b"application/json"),
                                (b"content-length", str(len(body)).encode()),
                            ],
                        }
                    )
                    await send({"type": "http.response.body", "body": body})
                return
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        await self.app(scope, counted, answer)
