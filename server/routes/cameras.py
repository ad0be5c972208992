"""Camera routes for the Setup page: state, settings (control lease), peaking, sync check, live preview.

* ``GET /api/cameras`` — every camera: description, bounds, read-back settings, statistics, focus.
* ``POST /api/cameras/{name}/settings`` — change exposure_us / gain_db / frame_rate_hz / focus_mm /
  … (technician holding the control lease); out of bounds → 400 naming the bound, nothing changes;
  answers with the settings **read back from the camera**.
* ``POST /api/cameras/{name}/peaking`` — ``{"on": bool, "threshold": DN/px}`` (any signed-in user: the default for
  live sockets that do not say; each socket's ``?peaking=1|0`` is its viewer's own); threshold
  in (0, 4·√2·full scale] (1442 DN/px for Mono8, 23166 for Mono12), else 400 naming value and limit.
* ``POST /api/cameras/{name}/focus`` — ``{"roi": [x, y, w, h] | null}`` px of the camera's image (≥ 16 px a
  side, inside the image, else 400 naming value and limit): where the focus metric is computed.
* ``POST /api/cameras/trigger`` — ``{"source": "board"|"software", "fps_hz": F, "width_us": W}`` (control
  lease): the simulated cameras take one frame per pulse of the rig controller's trigger (started now on the
  station's one board link, observed by :class:`BoardTrigger` on that same link) or of the software pacer.
* ``GET /api/cameras/sync`` — LED binary clock decoded in both cameras' newest frames: times, offset (ms).
* ``WS /api/cameras/{name}/live`` — per frame: a JSON text message (metadata: frame id, capture time,
  focus, histogram, saturation, settings) then the JPEG as a binary message.
"""

from __future__ import annotations

import contextlib
import threading
from typing import Any

import numpy as np
from fastapi import APIRouter, Depends, HTTPException, Request, WebSocket, WebSocketDisconnect
from pydantic import BaseModel, ConfigDict, Field
from tankside.drivers.cameras.sim import SimCamera
from tankside.drivers.cameras.trigger import BoardTrigger, SoftwareTrigger, start_board_train, stop_board_train
from tankside.drivers.errors import DeviceStopped, DriverError
from tankside.pipeline.camsetup.ledclock import LedClockError, decode, inter_camera_offset
from tankside.server.live.cameras import LiveCameras, Preview
from tankside.server.live.websocket import POLICY_VIOLATION, ws_principal
from tankside.server.rig_board import Board, get_board
from tankside.server.routes.control import require_control
from tankside.server.security.auth import Principal, client_of, current_user
from tankside.server.station import Station, get_station

router = APIRouter(prefix="/api")
_lock = threading.Lock()


def get_live(st: Station) -> LiveCameras:
    live: LiveCameras | None = getattr(st, "_live_cameras", None)
    if live is None:
        with _lock:
            live = getattr(st, "_live_cameras", None)
            if live is None:
                live = LiveCameras(st.config.cameras, st.registry)
                st._live_cameras = live
    return live


def cameras_dep(st: Station = Depends(get_station)) -> LiveCameras:
    return get_live(st)


def _preview(live: LiveCameras, name: str) -> Preview:
    p = live.previews.get(name)
    if p is None:
        if name in live.errors:
            raise HTTPException(503, f"camera {name!r} is not available: {live.errors[name]}")
        raise HTTPException(404, f"no camera named {name!r} (known: {', '.join(live.previews)})")
    return p


def _state(p: Preview) -> dict[str, Any]:
    c = p.camera
    return {
        "name": c.name,
        "info": c.describe().as_dict(),
        "settings": c.settings().as_dict(),
        "statistics": c.statistics().as_dict(),
        "health": c.health(),
        "peaking": p.peaking,
        "peaking_threshold": p.peaking_threshold,
        "focus_best": p.history.best,
        "focus_roi": None if p.focus_roi is None else list(p.focus_roi),
        "peaking_threshold_max": max_peaking_threshold(c.settings().pixel_format),
    }


@router.get("/cameras")
def list_cameras(_: Principal = Depends(current_user), live: LiveCameras = Depends(cameras_dep)) -> dict[str, Any]:
    return {
        "cameras": [_state(p) for p in live.previews.values()],
        "unavailable": [{"name": n, "error": e} for n, e in live.errors.items()],
        "trigger": live.trigger_state(),
    }


class TriggerRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    source: str
    fps_hz: float = 20.0
    width_us: int = 1000


@router.post("/cameras/trigger")
def set_trigger(
    body: TriggerRequest,
    request: Request,
    p: Principal = Depends(require_control),
    st: Station = Depends(get_station),
    live: LiveCameras = Depends(cameras_dep),
    board: Board = Depends(get_board),
) -> dict[str, Any]:
    """Switch the simulated cameras' trigger between the rig controller's pulses and the software pacer."""
    if body.source not in ("board", "software"):
        raise HTTPException(400, f"trigger source {body.source!r} is not one of 'board', 'software'")
    cams = live.sim_cameras()
    if not cams:
        raise HTTPException(409, "no simulated camera to pace (GenICam cameras free-run in the preview)")
    b = cams[0].describe().bounds["frame_rate_hz"]
    try:
        b.check("trigger", "fps_hz", body.fps_hz)
    except DriverError as exc:
        raise HTTPException(400, str(exc)) from None
    if body.source == "board" or live.trigger_source == "board":
        if board.busy:
            raise HTTPException(409, f"the rig controller is busy with a {board.job_kind}; wait or stop it")
    rate = body.fps_hz
    if body.source == "board":
        board.connect()  # the station's one link (503 naming the port when it cannot open)
        assert board.link is not None
        try:
            rate = start_board_train(board.link, body.fps_hz, body.width_us)
        except DeviceStopped as exc:
            raise HTTPException(409, str(exc)) from None
        except DriverError as exc:
            raise HTTPException(400, str(exc)) from None
        settings = live.use_trigger(BoardTrigger(board.link, rate), rate)
    else:
        if live.trigger_source == "board" and board.link is not None and board.link.info is not None:
            try:
                stop_board_train(board.link)
            except DriverError as exc:
                raise HTTPException(503, f"rig controller: {exc}") from None
        settings = live.use_trigger(SoftwareTrigger(rate_hz=rate), rate)
    st.db.audit(p.name, "camera.trigger", target="cameras", client=client_of(request), source=body.source, fps_hz=rate)
    return {"trigger": live.trigger_state(), "settings": settings}


class SettingsRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    exposure_us: float | None = None
    gain_db: float | None = None
    frame_rate_hz: float | None = None
    focus_mm: float | None = None
    pixel_format: str | None = None


@router.post("/cameras/{name}/settings")
def change_settings(
    name: str,
    body: SettingsRequest,
    request: Request,
    p: Principal = Depends(require_control),
    st: Station = Depends(get_station),
    live: LiveCameras = Depends(cameras_dep),
) -> dict[str, Any]:
    pv = _preview(live, name)
    changes = body.model_dump(exclude_none=True)
    try:
        s = pv.camera.configure(**changes)
    except DriverError as exc:
        raise HTTPException(400, str(exc)) from None
    st.db.audit(p.name, "camera.settings", target=name, client=client_of(request), **changes)
    if "focus_mm" in changes:
        pv.history.reset()
    return {"camera": name, "requested": changes, "settings": s.as_dict()}


class PeakingRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    on: bool
    threshold: float | None = None


def max_peaking_threshold(pixel_format: str) -> float:
    """The largest Sobel magnitude (eq. 2.14, DN/px) an image of ``pixel_format`` can have: 4·√2·full scale."""
    full = 4095.0 if pixel_format == "Mono12" else 255.0
    return float(np.floor(4.0 * np.sqrt(2.0) * full))


def check_threshold(name: str, value: float, pixel_format: str) -> None:
    top = max_peaking_threshold(pixel_format)
    if not np.isfinite(value):
        raise HTTPException(400, f"{name}: peaking threshold {value} DN/px is not a finite number")
    if value <= 0:
        raise HTTPException(400, f"{name}: peaking threshold {value:g} DN/px must be above 0 DN/px")
    if value > top:
        raise HTTPException(
            400,
            f"{name}: peaking threshold {value:g} DN/px exceeds the maximum {top:g} DN/px "
            f"(the largest Sobel magnitude of {pixel_format})",
        )


@router.post("/cameras/{name}/peaking")
def peaking(
    name: str, body: PeakingRequest, _: Principal = Depends(current_user), live: LiveCameras = Depends(cameras_dep)
) -> dict[str, Any]:
    """Peaking on/off and its threshold (DN/px of the camera's image, (0, 4·√2·full scale])."""
    pv = _preview(live, name)
    if body.threshold is not None:
        check_threshold(name, body.threshold, pv.camera.settings().pixel_format)
    pv.peaking = body.on
    if body.threshold is not None:
        pv.peaking_threshold = body.threshold
    return {"camera": name, "peaking": pv.peaking, "threshold": pv.peaking_threshold}


class FocusRoiRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    roi: list[int] | None = Field(default=None, description="[x, y, width, height] px of the camera's image")


def check_focus_roi(name: str, roi: list[int], width: int, height: int) -> tuple[int, int, int, int]:
    """``roi`` inside the ``width`` × ``height`` px image, at least :data:`MIN_ROI_PX` px a side."""
    if len(roi) != 4:
        raise HTTPException(400, f"{name}: focus ROI needs 4 numbers [x, y, width, height] px, got {len(roi)}")
    x, y, w, h = (int(v) for v in roi)
    if w < MIN_ROI_PX or h < MIN_ROI_PX:
        raise HTTPException(400, f"{name}: focus ROI {w}x{h} px is below the minimum {MIN_ROI_PX}x{MIN_ROI_PX} px")
    if x < 0 or y < 0:
        raise HTTPException(400, f"{name}: focus ROI origin x={x} y={y} px is below the minimum 0 px")
    if x + w > width or y + h > height:
        raise HTTPException(
            400,
            f"{name}: focus ROI x={x} y={y} {w}x{h} px exceeds the image {width}x{height} px "
            f"(right edge {x + w} px, bottom {y + h} px)",
        )
    return x, y, w, h


MIN_ROI_PX = 16


@router.post("/cameras/{name}/focus")
def focus_roi(
    name: str, body: FocusRoiRequest, _: Principal = Depends(current_user), live: LiveCameras = Depends(cameras_dep)
) -> dict[str, Any]:
    """Where the focus metric (eq. 2.13) is computed: ``roi`` px of the camera's image, ``null`` = whole frame.

    The history and best value restart (values of different ROIs are not comparable)."""
    pv = _preview(live, name)
    if body.roi is None:
        pv.focus_roi = None
    else:
        roi = pv.camera.settings().roi
        pv.focus_roi = check_focus_roi(name, body.roi, int(roi[2]), int(roi[3]))
    pv.history.reset()
    return {"camera": name, "focus_roi": None if pv.focus_roi is None else list(pv.focus_roi)}


SYNC_TOLERANCE_MS = 1.0  # one tick of the LED binary clock


@router.get("/cameras/sync")
def sync_check(_: Principal = Depends(current_user), live: LiveCameras = Depends(cameras_dep)) -> dict[str, Any]:
    """Decode the LED clock in the newest frames of both cameras (same trigger count when triggered)."""
    pv = list(live.previews.values())
    if len(pv) < 2 or pv[0].last is None or pv[1].last is None:
        raise HTTPException(409, "no frames from both cameras yet")
    readings = []
    for p in pv[:2]:
        f = p.last
        cam = p.camera
        assert f is not None
        if not isinstance(cam, SimCamera):
            raise HTTPException(501, "LED positions are only known for the simulated cameras")
        centres = live.source.led_centres(cam.index, f.settings.binning)
        try:
            readings.append((f, decode(f.image, centres, radius_px=1.5)))
        except LedClockError as exc:
            raise HTTPException(422, f"{cam.name}: {exc}") from None
    (fa, ra), (fb, rb) = readings
    offset_ms = 1000 * inter_camera_offset(ra, rb)
    same = fa.trigger_count is not None and fa.trigger_count == fb.trigger_count
    return {
        "cameras": [fa.camera, fb.camera],
        "trigger_counts": [fa.trigger_count, fb.trigger_count],
        "times_s": [ra.time_s, rb.time_s],
        "offset_ms": offset_ms,
        # pass: both frames of one trigger, and their LED clocks within one tick (1 ms) of each other
        "tolerance_ms": SYNC_TOLERANCE_MS,
        "passed": bool(same and abs(offset_ms) <= SYNC_TOLERANCE_MS),
        "same_trigger": same,
        "exposures_us": [fa.settings.exposure_us, fb.settings.exposure_us],
        "note": ""
        if max(fa.settings.exposure_us, fb.settings.exposure_us) <= 1000
        else "the LEDs count during the exposure: use exposures ≤ 1000 µs for millisecond resolution",
    }


@router.websocket("/cameras/{name}/live")
async def live_preview(ws: WebSocket, name: str) -> None:
    st: Station = ws.app.state.station
    if ws_principal(ws, st) is None:
        await ws.close(POLICY_VIOLATION, "sign in first")
        return
    live = get_live(st)
    p = live.previews.get(name)
    if p is None:
        await ws.close(POLICY_VIOLATION, f"no camera {name}")
        return
    # peaking is this viewer's (``?peaking=1|0``; the camera's default without it): a supervisor who unticks it
    # does not take it off the technician's stream
    asked = ws.query_params.get("peaking")
    mine = p.peaking if asked is None else asked.lower() in ("1", "true", "on")
    await ws.accept()
    p.watch(mine, +1)
    seq = 0
    try:
        while True:
            new_seq, _jpeg, meta = await p.next_frame(seq, 1.0)
            if new_seq == seq:
                continue
            seq = new_seq
            await ws.send_json({**meta, "peaking": mine})
            await ws.send_bytes(p.jpeg_for(mine))
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        p.watch(mine, -1)
        with contextlib.suppress(Exception):
            await ws.close()
