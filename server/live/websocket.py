"""The live-events WebSocket ``/api/events`` (one per browser; see :mod:`tankside.server.live.events`)."""

from __future__ import annotations

import asyncio
import contextlib
from urllib.parse import urlsplit

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from tankside.server.live.event_schema import check_event
from tankside.server.security.auth import SESSION_COOKIE, Principal, lookup_session
from tankside.server.station import Station

router = APIRouter()

POLICY_VIOLATION = 1008


def same_origin(ws: WebSocket) -> bool:
    """Browsers send Origin on WebSocket handshakes; refuse other sites (cross-site hijacking)."""
    origin = ws.headers.get("origin")
    if origin is None:  # not a browser (scripts, tests): the session cookie still decides
        return True
    return urlsplit(origin).netloc == ws.headers.get("host", "")


def ws_principal(ws: WebSocket, st: Station) -> Principal | None:
    if not same_origin(ws):
        return None
    return lookup_session(st.db, ws.cookies.get(SESSION_COOKIE))


@router.websocket("/api/events")
async def events(ws: WebSocket) -> None:
    st: Station = ws.app.state.station
    p = ws_principal(ws, st)
    if p is None or st.hub is None:
        await ws.close(POLICY_VIOLATION, "sign in first")
        return
    await ws.accept()
    hub = st.hub
    q = hub.subscribe()
    try:
        hello = {
            "type": "hello",
            "user": p.name,
            "role": p.role,
            "health": st.registry.health(),
            "lease": st.lease.snapshot(),
            "run": hub.run,
            "alarms": list(hub.alarms),
        }
        check_event(hello)  # the schema the pages are checked against (server/live/event_schema.py)
        await ws.send_json(hello)
        recv = asyncio.create_task(_drain(ws))
        while True:
            get = asyncio.create_task(q.get())
            done, _ = await asyncio.wait({get, recv}, return_when=asyncio.FIRST_COMPLETED)
            if recv in done:
                get.cancel()
                break
            event = get.result()
            if event is None:  # station shutting down
                break
            await ws.send_json(event)
        recv.cancel()
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        hub.unsubscribe(q)
        with contextlib.suppress(Exception):
            await ws.close()


async def _drain(ws: WebSocket) -> None:
    """Read (and ignore) what the page sends, so a closed socket is noticed."""
    with contextlib.suppress(WebSocketDisconnect):
        while True:
            await ws.receive_text()
