"""``/viser/``: the 3D view's HTTP and WebSocket traffic, proxied to viser on 127.0.0.1.

viser has no authentication, so it listens on loopback only and every request here needs a signed-in
station session (HTTP → 401 without one; WebSocket → closed with 1008).  The viser page opens its
WebSocket on its own URL (``/viser``), which lands on :func:`viser_ws`.

Loopback is not private: any program or user on the station's machine could open viser's port directly.  So
at start :func:`lock_view` makes viser's own server refuse (403) every HTTP request and WebSocket handshake
that lacks header :data:`SECRET_HEADER` with a random per-start secret, which only this proxy adds.  What
remains: connections opened in the milliseconds between viser's start and the lock (none in practice; the
lock runs before the station answers anything), and anyone who can read the station process's memory.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import hmac
import http
import logging
import secrets
from typing import Any

import httpx
import websockets
from fastapi import APIRouter, Depends, HTTPException, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import RedirectResponse, Response
from tankside.server.live.view3d import SceneView
from tankside.server.live.websocket import POLICY_VIOLATION, ws_principal
from tankside.server.security.auth import Principal, current_user
from tankside.server.station import Station, get_station

log = logging.getLogger(__name__)
router = APIRouter()
_PASS_HEADERS = ("content-type", "content-encoding", "cache-control", "etag", "last-modified")
SECRET_HEADER = "x-tankside-viser-secret"


def _viser_ws_server(port: int) -> Any:
    """The ``websockets`` server object viser listens with on ``port`` (viser keeps no public handle on it)."""
    from websockets.asyncio.server import Server

    for obj in gc.get_objects():
        if isinstance(obj, Server):
            with contextlib.suppress(Exception):
                if any(sock.getsockname()[1] == port for sock in obj.server.sockets):
                    return obj
    return None


def lock_view(view: SceneView) -> str | None:
    """Make viser's port answer only requests carrying this start's secret; returns the secret (None when
    viser's server could not be found, logged: the port then stays as open as viser makes it)."""
    server = _viser_ws_server(view.port)
    if server is None:
        log.warning("3D view: viser's server on port %d not found; its port is not locked to the proxy", view.port)
        return None
    secret = secrets.token_urlsafe(32)
    inner = server.process_request

    def guarded(connection: Any, request: Any) -> Any:
        if not hmac.compare_digest(request.headers.get(SECRET_HEADER, ""), secret):
            return connection.respond(
                http.HTTPStatus.FORBIDDEN, "the 3D view is reached through the station, at /viser/\n"
            )
        return inner(connection, request) if inner is not None else None

    server.process_request = guarded
    return secret


def _secret_headers(app: Any) -> dict[str, str]:
    secret: str | None = getattr(app.state, "viser_secret", None)
    return {SECRET_HEADER: secret} if secret else {}


def _port(st: Station) -> int:
    if st.view is None:
        raise HTTPException(503, "the 3D view is not running (station.viser = false)")
    return st.view.port


@router.get("/viser", include_in_schema=False)
def viser_root(_: Principal = Depends(current_user)) -> RedirectResponse:
    return RedirectResponse("/viser/", status_code=307)


@router.get("/viser/{path:path}", include_in_schema=False)
async def viser_http(
    path: str, request: Request, _: Principal = Depends(current_user), st: Station = Depends(get_station)
) -> Response:
    port = _port(st)
    headers = {"accept-encoding": request.headers.get("accept-encoding", "identity"), **_secret_headers(request.app)}
    async with httpx.AsyncClient(base_url=f"http://127.0.0.1:{port}", timeout=10.0) as client:
        try:
            req = client.build_request("GET", "/" + path, params=dict(request.query_params), headers=headers)
            r = await client.send(req, stream=True)
            body = b"".join([chunk async for chunk in r.aiter_raw()])  # still encoded (gzip)
            await r.aclose()
        except httpx.HTTPError as exc:
            raise HTTPException(502, f"3D view unreachable: {exc}") from None
    out = {k: v for k, v in r.headers.items() if k.lower() in _PASS_HEADERS}
    return Response(content=body, status_code=r.status_code, headers=out)


async def _proxy_ws(ws: WebSocket) -> None:
    st: Station = ws.app.state.station
    if ws_principal(ws, st) is None or st.view is None:
        await ws.close(POLICY_VIOLATION, "sign in first")
        return
    offered = [s.strip() for s in ws.headers.get("sec-websocket-protocol", "").split(",") if s.strip()]
    try:
        upstream = await websockets.connect(
            f"ws://127.0.0.1:{st.view.port}/",
            subprotocols=[websockets.Subprotocol(s) for s in offered] or None,
            additional_headers=_secret_headers(ws.app),
            max_size=None,
            open_timeout=10,
        )
    except (OSError, websockets.WebSocketException):
        await ws.close(1011, "3D view unreachable")
        return
    await ws.accept(subprotocol=upstream.subprotocol)

    async def down() -> None:
        async for msg in upstream:
            if isinstance(msg, bytes):
                await ws.send_bytes(msg)
            else:
                await ws.send_text(msg)

    async def up() -> None:
        while True:
            m = await ws.receive()
            if m["type"] == "websocket.disconnect":
                return
            if m.get("bytes") is not None:
                await upstream.send(m["bytes"])
            elif m.get("text") is not None:
                await upstream.send(m["text"])

    tasks = [asyncio.create_task(down()), asyncio.create_task(up())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for t in tasks:
            t.cancel()
        for t in tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception, WebSocketDisconnect):
                await t
        await upstream.close()
        with contextlib.suppress(Exception):
            await ws.close()


@router.websocket("/viser")
async def viser_ws(ws: WebSocket) -> None:
    await _proxy_ws(ws)


@router.websocket("/viser/{path:path}")
async def viser_ws_path(ws: WebSocket, path: str) -> None:
    await _proxy_ws(ws)
