"""``create_app(config)``: the station's FastAPI application.

Tests build it in-process (``TestClient(create_app(cfg))``); ``tankside serve`` runs it under uvicorn.
The lifespan starts the event hub and the viser 3D view and closes everything on shutdown.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI

from ..drivers.registry import DeviceRegistry
from . import api_auth, api_control, api_probes, api_records, api_wavemaker, live, pages, viser_proxy
from .auth import MAX_BODY_BYTES, SessionCsrfMiddleware
from .body_limit import BodyLimitMiddleware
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
    app.add_middleware(SessionCsrfMiddleware, db=station.db)
    app.add_middleware(BodyLimitMiddleware, limit=MAX_BODY_BYTES)  # outermost: counts chunked bodies too
    app.include_router(__import__("tankside.server.api_cameras", fromlist=["router"]).router)  # Setup: cameras
    app.include_router(__import__("tankside.server.api_camera_presets", fromlist=["router"]).router)  # presets
    app.include_router(api_wavemaker.router)
    app.include_router(api_probes.router)
    app.include_router(__import__("tankside.server.api_runs", fromlist=["router"]).router)  # Record, Archive, Review
    for r in (api_auth, api_control, api_records, live, viser_proxy, pages):
        app.include_router(r.router)
    return app
