"""Camera presets of a session for the Setup page: save what the cameras report, apply it back.

* ``GET /api/cameras/presets?session=NAME`` — the session's stored preset (any signed-in user).
* ``POST /api/cameras/presets/save`` ``{"session": NAME}`` (control lease) — stores every camera's settings
  **as read back from it** (exposure_us, gain_db, frame_rate_hz, pixel_format, focus_mm) in the session's
  ``camera_presets`` (:func:`tankside.sessions.archive.presets.save_camera_presets`).
* ``POST /api/cameras/presets/apply`` ``{"session": NAME}`` (control lease) — checks every value against every
  camera's bounds first (a refusal names camera, value and limit, and changes nothing on any camera), then
  applies them; answers with what each camera accepted (read back).

Runs re-apply the same preset before they start (:mod:`tankside.sessions.archive.presets`).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from fastapi import APIRouter, Depends, HTTPException, Query, Request
from pydantic import BaseModel, ConfigDict, Field
from tankside.drivers.errors import DriverError
from tankside.server.archive_access import get_archive
from tankside.server.live.cameras import LiveCameras
from tankside.server.routes.cameras import cameras_dep
from tankside.server.routes.control import require_control
from tankside.server.security.auth import Principal, client_of, current_user
from tankside.server.station import Station, get_station
from tankside.sessions.archive.index import Archive
from tankside.sessions.archive.presets import camera_preset, preset_from_settings, save_camera_presets

router = APIRouter(prefix="/api")


class PresetRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    session: str = Field(min_length=1, max_length=128, pattern=r"^[^/]+$")


def _session_presets(a: Archive, name: str) -> dict[str, Any]:
    return dict(a.find_session(name).camera_presets or {})  # NotFoundError: 404 (server/error_handlers.py)


@router.get("/cameras/presets")
def get_presets(
    session: str = Query(min_length=1, max_length=128),
    _: Principal = Depends(current_user),
    a: Archive = Depends(get_archive),
) -> dict[str, Any]:
    return {"session": session, "presets": _session_presets(a, session)}


@router.post("/cameras/presets/save")
def save_preset(
    body: PresetRequest,
    request: Request,
    p: Principal = Depends(require_control),
    st: Station = Depends(get_station),
    a: Archive = Depends(get_archive),
    live: LiveCameras = Depends(cameras_dep),
) -> dict[str, Any]:
    if not live.cameras:
        raise HTTPException(409, "no camera to save a preset from")
    a.get_or_create_session(body.session)  # a new session from the Setup page: presets come before any run
    doc = preset_from_settings({n: c.settings().as_dict() for n, c in live.cameras.items()}, p.name)
    save_camera_presets(a, body.session, doc)
    st.db.audit(p.name, "camera.preset.save", target=body.session, client=client_of(request))
    return {"session": body.session, "presets": doc}


@router.post("/cameras/presets/apply")
def apply_preset(
    body: PresetRequest,
    request: Request,
    p: Principal = Depends(require_control),
    st: Station = Depends(get_station),
    a: Archive = Depends(get_archive),
    live: LiveCameras = Depends(cameras_dep),
) -> dict[str, Any]:
    presets = _session_presets(a, body.session)
    plan = {n: camera_preset(presets, n) for n in live.cameras}
    plan = {n: v for n, v in plan.items() if v}
    if not plan:
        raise HTTPException(409, f"session {body.session!r} has no camera preset for {', '.join(live.cameras)}")
    for name, changes in plan.items():  # check all cameras before commanding any
        cam = live.cameras[name]
        try:
            cam.validate(cam.describe(), replace(cam.settings(), **changes), changes)
        except (DriverError, TypeError) as exc:
            raise HTTPException(400, f"preset of session {body.session!r} refused: {exc}") from None
    accepted: dict[str, Any] = {}
    for name, changes in plan.items():
        try:
            accepted[name] = live.cameras[name].configure(**changes).as_dict()
        except DriverError as exc:
            raise HTTPException(400, f"preset of session {body.session!r} refused: {exc}") from None
        if "focus_mm" in changes and name in live.previews:
            live.previews[name].history.reset()
    st.db.audit(p.name, "camera.preset.apply", target=body.session, client=client_of(request))
    return {"session": body.session, "requested": plan, "settings": accepted}
