"""Who is asking: the real peer, or the address a *trusted* reverse proxy forwarded.

uvicorn believes ``X-Forwarded-For`` from 127.0.0.1 by default, and every client of a loopback-only
station is 127.0.0.1: rotating that header dodged the per-address sign-in limit and forged the address in
the audit log.  So the station runs uvicorn with its proxy handling off (:func:`uvicorn_config`, used by
``tankside serve`` and the tests' live server) and decides here instead:

* the peer's address is in ``[station] trusted_proxies`` (addresses or CIDR networks, empty by default):
  the client is the right-most ``X-Forwarded-For`` entry that is not itself a trusted proxy, and
  ``X-Forwarded-Proto: https`` makes the request's scheme https (cookies get ``Secure``);
* any other peer: both headers are ignored; the client is the peer.

The peer itself stays readable as ``scope["tankside.peer"]``.
"""

from __future__ import annotations

import ipaddress
from collections.abc import Sequence
from typing import Any

import uvicorn
from starlette.types import ASGIApp, Receive, Scope, Send

Network = ipaddress.IPv4Network | ipaddress.IPv6Network


def _ip(text: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address | None:
    try:
        return ipaddress.ip_address(text.strip().strip("[]"))
    except ValueError:
        return None


class TrustedProxyMiddleware:
    """Pure ASGI middleware: ``scope["client"]`` becomes the forwarded client only behind a trusted proxy."""

    def __init__(self, app: ASGIApp, trusted: Sequence[str] = ()) -> None:
        self.app = app
        self.trusted: list[Network] = [ipaddress.ip_network(t, strict=False) for t in trusted]

    def is_trusted(self, host: str) -> bool:
        ip = _ip(host)
        return ip is not None and any(ip in net for net in self.trusted)

    def forwarded_client(self, peer: str, forwarded_for: str) -> str:
        """The client behind ``peer`` given its ``X-Forwarded-For`` value (``peer`` when not trusted)."""
        if not self.is_trusted(peer) or not forwarded_for:
            return peer
        hops = [h.strip() for h in forwarded_for.split(",") if h.strip()]
        client = peer
        for hop in reversed(hops):  # right-most first: the entry our trusted proxy appended
            if _ip(hop) is None:  # garbage in the chain: stop at the last hop we could believe
                break
            client = str(_ip(hop))
            if not self.is_trusted(client):
                break
        return client

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        peer = scope.get("client") or ("", 0)
        scope = dict(scope)
        scope["tankside.peer"] = peer[0]
        if self.trusted and self.is_trusted(peer[0]):
            headers = {k.lower(): v for k, v in scope.get("headers", [])}
            xff = headers.get(b"x-forwarded-for", b"").decode("latin-1")
            scope["client"] = (self.forwarded_client(peer[0], xff), peer[1])
            proto = headers.get(b"x-forwarded-proto", b"").decode("latin-1").strip().lower()
            if proto in ("https", "http"):
                secure = proto == "https"
                scope["scheme"] = ("wss" if secure else "ws") if scope["type"] == "websocket" else proto
        await self.app(scope, receive, send)


def uvicorn_config(app: Any, host: str, port: int, **options: Any) -> uvicorn.Config:
    """The uvicorn configuration the station runs under: uvicorn's own proxy-header handling off (the app
    decides, above) and no ``Server: uvicorn`` header; ``options`` go to :class:`uvicorn.Config`."""
    return uvicorn.Config(
        app, host=host, port=port, proxy_headers=False, forwarded_allow_ips="", server_header=False, **options
    )
