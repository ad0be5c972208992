"""Bounded inputs: JSON depth, finite numbers only, path and query lengths — refused with a 422 naming the field.

Found from outside: a session whose ``structure`` was nested 300 deep was stored, and from then on
``GET /api/sessions`` answered 500 to everyone (the answer could not be serialised); ``NaN`` and ``1e400`` in a
body were stored the same way (``json.loads`` reads them as nan / inf); a 5 000-character URL path reached the
file system (``File name too long``) and answered 500.  :class:`InputLimitsMiddleware` (pure ASGI, inside the
sign-in check, so an anonymous request is still a plain 401) refuses, before any route sees the request:

* a URL path over :data:`MAX_PATH_CHARS` characters, a path segment over :data:`MAX_SEGMENT_CHARS` (the file
  systems' name limit), a query string over :data:`MAX_QUERY_CHARS`;
* a query value that is not a finite number (``nan``, ``inf``, ``1e400``) for a parameter the app's OpenAPI
  schema declares as a number (a string parameter may well be ``"nan"``);
* a JSON body nested deeper than :data:`MAX_JSON_DEPTH`, or holding ``NaN``, ``Infinity``, a number that
  overflows a float64 (``1e400``) or an integer beyond ±1.8e308.

The answer has FastAPI's validation shape: ``{"detail": [{"type", "loc", "msg", "input"}]}`` with ``loc`` the
field's path (``["body", "structure", "x"]``).  The body's size is bounded before this
(:mod:`tankside.server.security.body_limit`); an accepted body is handed on unchanged.
"""

from __future__ import annotations

import json
import math
import re
from typing import Any
from urllib.parse import parse_qsl, unquote

from starlette.types import ASGIApp, Message, Receive, Scope, Send
from tankside.server.security.body_limit import BodyTooLarge

MAX_JSON_DEPTH = 32  # the deepest legitimate body (a campaign matrix, a session's structure) is < 6
MAX_PATH_CHARS = 2048
MAX_SEGMENT_CHARS = 255  # NAME_MAX of ext4, XFS, APFS, NTFS
MAX_QUERY_CHARS = 16384
_BODY_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})
_MAX_FLOAT = 1.7976931348623157e308


class _Bad:
    """Placeholder the parser leaves where ``NaN``, ``Infinity`` or ``-Infinity`` stood."""

    __slots__ = ("token",)

    def __init__(self, token: str) -> None:
        self.token = token


class InputRefused(Exception):
    def __init__(self, loc: list[str | int], msg: str, kind: str, value: str) -> None:
        super().__init__(msg)
        self.detail = [{"type": kind, "loc": loc, "msg": msg, "input": value}]


def _bad_number(v: Any) -> bool:
    t = type(v)
    if t is float:
        return not math.isfinite(v)
    if t is int:
        return v > _MAX_FLOAT or v < -_MAX_FLOAT
    return t is _Bad


def _clean(obj: Any, limit: int) -> bool:
    """True when ``obj`` nests at most ``limit`` deep and holds only finite numbers (one pass, no paths kept)."""
    stack = [(obj, 1)]
    isfinite = math.isfinite
    while stack:
        o, d = stack.pop()
        if d > limit:
            return False
        for v in o.values() if type(o) is dict else o:
            t = type(v)
            if t is float:
                if not isfinite(v):
                    return False
            elif t is dict or t is list:
                stack.append((v, d + 1))
            elif (t is int and (v > _MAX_FLOAT or v < -_MAX_FLOAT)) or t is _Bad:
                return False
    return True


def _first_problem(obj: Any, limit: int) -> InputRefused:
    """The refusal naming where :func:`_clean` failed (walked again, in document order, keeping paths)."""
    stack: list[tuple[Any, list[str | int], int]] = [(obj, ["body"], 1)]
    while stack:
        o, where, d = stack.pop()
        if d > limit:
            return InputRefused(
                where[:10],
                f"JSON nested more than {limit} levels deep; at most {limit} are accepted",
                "json_too_deep",
                f"depth > {limit}",
            )
        items = list(o.items()) if isinstance(o, dict) else list(enumerate(o))
        for k, v in items:
            if _bad_number(v):
                field = ".".join(str(p) for p in [*where[1:], k])
                token = (
                    v.token
                    if isinstance(v, _Bad)
                    else "a number beyond ±1.8e308"
                    if isinstance(v, float)
                    else f"{str(v)[:12]}… ({len(str(v))} digits)"
                )
                return InputRefused(
                    [*where, k],
                    f"{field}: {token} is not a finite number (JSON numbers must be finite and within ±1.8e308)",
                    "finite_number",
                    token,
                )
        stack.extend((v, [*where, k], d + 1) for k, v in reversed(items) if isinstance(v, dict | list))
    return InputRefused(["body"], "invalid JSON", "json_invalid", "")


def check_json(body: bytes, max_depth: int = MAX_JSON_DEPTH) -> None:
    """Raise :class:`InputRefused` when ``body`` (JSON) nests deeper than ``max_depth`` or holds a number that is
    not finite (``NaN``, ``Infinity``, ``1e400``, an integer beyond ±1.8e308).

    A body that is not valid JSON passes: the route's own parser answers it (422 ``json_invalid``).  Cost: one
    ``json.loads`` (C) and one walk over the containers, about as much again as the route's own parsing."""
    if not body.strip():
        return
    try:
        obj = json.loads(body, parse_constant=_Bad)
    except RecursionError:  # deeper than the interpreter's recursion limit (~1000)
        raise InputRefused(
            ["body"],
            f"JSON nested more than {max_depth} levels deep; at most {max_depth} are accepted",
            "json_too_deep",
            f"depth > {max_depth}",
        ) from None
    except ValueError:
        return
    if isinstance(obj, _Bad):
        raise InputRefused(["body"], f"body: {obj.token} is not a finite number", "finite_number", obj.token)
    if _bad_number(obj) or (isinstance(obj, dict | list) and not _clean(obj, max_depth)):
        if isinstance(obj, dict | list):
            raise _first_problem(obj, max_depth)
        raise InputRefused(
            ["body"], "body: a number beyond ±1.8e308 is not a finite number", "finite_number", repr(obj)[:40]
        )


def _is_number_schema(schema: dict[str, Any]) -> bool:
    if schema.get("type") == "number":
        return True
    return any(_is_number_schema(alt) for alt in schema.get("anyOf", []) + schema.get("oneOf", []))


def number_query_params(openapi: dict[str, Any]) -> list[tuple[re.Pattern[str], str, frozenset[str]]]:
    """(path pattern, method, names of the query parameters declared as numbers) for every operation of the
    app's OpenAPI schema that has such a parameter."""
    out = []
    for path, ops in openapi.get("paths", {}).items():
        pattern = re.compile("^" + re.sub(r"\\\{[^}]+\\\}", "[^/]+", re.escape(path)) + "$")
        for method, op in ops.items():
            names = frozenset(
                p["name"]
                for p in op.get("parameters", [])
                if p.get("in") == "query" and _is_number_schema(p.get("schema", {}))
            )
            if names:
                out.append((pattern, method.upper(), names))
    return out


class InputLimitsMiddleware:
    """Pure ASGI middleware applying the limits above to HTTP requests (``routes_of``: the FastAPI app,
    whose routes say which query parameters are numbers)."""

    def __init__(self, app: ASGIApp, routes_of: Any = None, max_depth: int = MAX_JSON_DEPTH) -> None:
        self.app, self.routes_of, self.max_depth = app, routes_of, max_depth
        self._numbers: list[tuple[re.Pattern[str], str, frozenset[str]]] | None = None

    def _number_params(self, scope: Scope) -> frozenset[str]:
        if self._numbers is None:
            openapi = getattr(self.routes_of, "openapi", None)
            self._numbers = number_query_params(openapi()) if openapi is not None else []
        path, method = scope.get("path", ""), scope.get("method", "")
        for pattern, m, names in self._numbers:
            if m == method and pattern.match(path):
                return names
        return frozenset()

    def _check_url(self, scope: Scope) -> None:
        path: str = scope.get("path", "")
        if len(path) > MAX_PATH_CHARS:
            raise InputRefused(
                ["path"],
                f"URL path of {len(path)} characters exceeds the limit of {MAX_PATH_CHARS}",
                "string_too_long",
                path[:80],
            )
        for seg in path.split("/"):
            if len(seg) > MAX_SEGMENT_CHARS:
                raise InputRefused(
                    ["path"],
                    f"URL path segment of {len(seg)} characters exceeds the limit of {MAX_SEGMENT_CHARS}",
                    "string_too_long",
                    seg[:80],
                )
        qs = scope.get("query_string", b"").decode("latin-1")
        if len(qs) > MAX_QUERY_CHARS:
            raise InputRefused(
                ["query"],
                f"query string of {len(qs)} characters exceeds the limit of {MAX_QUERY_CHARS}",
                "string_too_long",
                qs[:80],
            )
        if not qs:
            return
        odd = []
        for k, v in parse_qsl(qs, keep_blank_values=True):
            try:
                if not math.isfinite(float(v)):
                    odd.append((k, v))
            except ValueError:
                pass
        if odd:
            numbers = self._number_params(scope)
            for k, v in odd:
                if k in numbers:
                    raise InputRefused(
                        ["query", k], f"{k}: {unquote(v)[:40]!r} is not a finite number", "finite_number", v[:40]
                    )

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        try:
            self._check_url(scope)
        except InputRefused as exc:
            if scope["type"] == "websocket":
                await receive()
                await send({"type": "websocket.close", "code": 1008, "reason": str(exc)[:120]})
            else:
                await _refuse(send, 422, {"detail": exc.detail})
            return
        if scope["type"] != "http" or scope.get("method") not in _BODY_METHODS or not _is_json(scope):
            await self.app(scope, receive, send)
            return
        chunks: list[bytes] = []
        try:
            while True:
                message = await receive()
                if message["type"] != "http.request":  # the client went away
                    return
                chunks.append(message.get("body", b""))
                if not message.get("more_body", False):
                    break
        except Exception as exc:  # BodyTooLarge (perhaps in an exception group): body_limit.py makes this its 413
            too_large = isinstance(exc, BodyTooLarge) or (
                isinstance(exc, BaseExceptionGroup) and exc.subgroup(BodyTooLarge) is not None
            )
            await _refuse(
                send,
                413 if too_large else 400,
                {"detail": "request body too large" if too_large else f"request body could not be read: {exc}"},
            )
            return
        body = b"".join(chunks)
        try:
            check_json(body, self.max_depth)
        except InputRefused as exc:
            await _refuse(send, 422, {"detail": exc.detail})
            return
        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


def _is_json(scope: Scope) -> bool:
    ctype = dict(scope.get("headers", [])).get(b"content-type", b"").decode("latin-1").split(";")[0].strip().lower()
    return not ctype or ctype == "application/json" or ctype.endswith("+json")


async def _refuse(send: Send, status: int, payload: dict[str, Any]) -> None:
    body = json.dumps(payload).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())],
        }
    )
    await send({"type": "http.response.body", "body": body})
