"""``create_app(config)``: the station's FastAPI application.

Tests build it in-process (``TestClient(create_app(cfg))``); ``tankside serve`` runs it under uvicorn.
The lifespan starts the event hub and the viser 3D view and closes everything on shutdown.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from tankside.server.live import viser_proxy, websocket
from tankside.server.routes import auth, camera_presets, cameras, control, pages, probes, records, runs, wavemaker
from tankside.server.security.auth import MAX_BODY_BYTES, DeviceCookies, LoginLimiter, SessionCsrfMiddleware
from tankside.server.security.body_limit import BodyLimitMiddleware
from tankside.server.security.client_address import TrustedProxyMiddleware
from tankside.server.security.headers import HostCheckMiddleware, SecurityHeadersMiddleware
from tankside.server.security.input_limits import InputLimitsMiddleware

from ..drivers.registry import DeviceRegistry
from .config import RigConfig
from .error_handlers import add_error_handlers
from .station import Station, version


def create_app(config: RigConfig | None = None, registry: DeviceRegistry | None = None) -> FastAPI:
    """The station app for ``config`` (default: the simulated rig) and optional ``registry``."""
    cfg = config or RigConfig()
    station = Station.open(cfg, registry)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        assert station.hub is not None
        await station.hub.start()
        station.start_view()
        if station.view is not None:
            app.state.viser_secret = viser_proxy.lock_view(station.view)  # viser's port answers only the proxy
        try:
            yield
        finally:
            await station.hub.stop()
            station.close()

    app = FastAPI(
        title="Tankside station",
        version=version(),
        description="Stereo-vision water-wave measurement station. Everything but /api/health and "
        "/api/login needs a signed-in session (cookie) and, for state changes, the X-CSRF-Token header.",
        lifespan=lifespan,
    )
    app.state.station = station
    add_error_handlers(app)  # domain error family → status + message (server/error_handlers.py)
    sc = cfg.station
    station.limiter = LoginLimiter(sc.login_attempts, 60.0, ceiling=sc.login_ceiling)
    app.state.devices = DeviceCookies(station.data_dir)  # signs the device cookies of the sign-in limiter
    # middleware, innermost first (docs/security.md): each one's answer passes through the ones added after it
    app.add_middleware(InputLimitsMiddleware, routes_of=app)  # JSON depth, finite numbers, path lengths → 422
    app.add_middleware(SessionCsrfMiddleware, db=station.db)
    app.add_middleware(BodyLimitMiddleware, limit=MAX_BODY_BYTES)  # counts chunked bodies too
    app.add_middleware(TrustedProxyMiddleware, trusted=sc.trusted_proxies)  # X-Forwarded-* from trusted proxies only
    app.add_middleware(HostCheckMiddleware, names=[sc.host, *sc.allowed_hosts])  # DNS rebinding
    app.add_middleware(SecurityHeadersMiddleware)  # outermost: CSP, nosniff, … on every answer
    # runs also holds the Record page's routes (record) and the motion-capture panel's (tracks)
    for r in (cameras, camera_presets, wavemaker, probes, runs, auth, control, records, websocket, viser_proxy, pages):
        app.include_router(r.router)
    return app
