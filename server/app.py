"""``create_app(config)``: the station's FastAPI application.

Tests build it in-process (``TestClient(create_app(cfg))``); ``tankside serve`` runs it under uvicorn.
The lifespan starts the event hub and the viser 3D view and closes everything on shutdown.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from tankside.server.live import viser_proxy
from tankside.server.live import websocket as live
from tankside.server.routes import auth as api_auth
from tankside.server.routes import control as api_control
from tankside.server.routes import pages
from tankside.server.routes import probes as api_probes
from tankside.server.routes import records as api_records
from tankside.server.routes import wavemaker as api_wavemaker
from tankside.server.security.auth import MAX_BODY_BYTES, DeviceCookies, LoginLimiter, SessionCsrfMiddleware
from tankside.server.security.body_limit import BodyLimitMiddleware
from tankside.server.security.client_address import TrustedProxyMiddleware
from tankside.server.security.headers import HostCheckMiddleware, SecurityHeadersMiddleware
from tankside.server.security.input_limits import InputLimitsMiddleware

from ..drivers.registry import DeviceRegistry
from .config import RigConfig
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
    app.include_router(__import__("tankside.server.routes.cameras", fromlist=["router"]).router)  # Setup: cameras
    app.include_router(__import__("tankside.server.routes.camera_presets", fromlist=["router"]).router)  # presets
    app.include_router(api_wavemaker.router)
    app.include_router(api_probes.router)
    app.include_router(__import__("tankside.server.routes.runs", fromlist=["router"]).router)  # Record, Archive, Review
    for r in (api_auth, api_control, api_records, live, viser_proxy, pages):
        app.include_router(r.router)
    return app
