"""Routes of the Review page's motion-capture panel: raw frames, first-pair candidates, marker tracking, decay, power,
comparison with a reference system.

Reading needs a signed-in user (so does comparing the tracks with an uploaded reference: it stores nothing);
starting a tracking job needs a technician or admin (it writes ``tracks.nc`` into the run directory, moves no
hardware).  Tracking runs in a background thread per run (one job per run at a time, 409 for a second); it writes
``tracks.nc`` atomically (:func:`tankside.sessions.wec.tracks_nc.write_tracks`) and records it in the run's products
(``tracks``).  Pixels: origin top-left, pixel centres at integers; world mm; angles in degrees in every response.
Included by :mod:`tankside.server.routes.runs` under ``/api``.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Depends, HTTPException, Query, Request
from fastapi.responses import Response
from pydantic import BaseModel, Field
from tankside.pipeline.errors import PipelineError
from tankside.server.archive_access import find_run, get_archive
from tankside.server.routes.track_analysis import decay_response, power_response, rao_response, tracks_response
from tankside.server.routes.track_compare import CompareRequest, compare_response
from tankside.server.security.auth import Principal, current_user, require_role
from tankside.sessions.archive import run_files as rf
from tankside.sessions.archive.index import Archive
from tankside.sessions.errors import SessionsError

router = APIRouter()  # paths under /api: api_runs includes it under its prefix
staff = require_role("technician", "admin")
REACQUIRE_PX = 30.0  # a click must lie this close to a detected marker (MarkerConfig.reacquire_px)
_lock = threading.Lock()


class TrackRequest(BaseModel):
    markers: int | None = Field(default=None, ge=1, le=64)
    first_match: list[Annotated[list[float], Field(min_length=4, max_length=4)]] | None = Field(
        default=None, max_length=64
    )  # [[uL, vL, uR, vR], …] px, one per marker
    max_residual_px: float = Field(default=1.0, gt=0, le=20)


def _jobs(request: Request) -> dict[int, dict[str, Any]]:
    with _lock:
        if not hasattr(request.app.state, "track_jobs"):
            request.app.state.track_jobs = {}
        jobs: dict[int, dict[str, Any]] = request.app.state.track_jobs
        return jobs


def _run_dir(a: Archive, run_id: int) -> tuple[Any, Path]:
    r, _n = find_run(a, run_id)
    if r.state == "recording":
        raise HTTPException(409, f"run {run_id} is still recording")
    return r, a.run_dir(r)


def _raw_run(a: Archive, run_id: int) -> Path:
    """The run directory of a run that has raw frames, else 404/409 saying why not."""
    r, d = _run_dir(a, run_id)
    if r.mode == "dots":
        raise HTTPException(
            409,
            f"run {run_id} was recorded in dots mode (raw frames kept only every few frames): "
            "marker tracking needs a raw-mode run",
        )
    if not (d / rf.RAW).exists():
        raise HTTPException(404, f"run {run_id} has no raw frames (raw.zarr missing)")
    return d


@router.get(
    "/runs/{run_id}/frames/{frame}/{camera}.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}}},
)
def frame_png(
    run_id: int, frame: int, camera: int, _: Principal = Depends(current_user), a: Archive = Depends(get_archive)
) -> Response:
    """One raw frame of camera 0 (left) or 1 (right) as an 8-bit PNG (16-bit frames scaled by their maximum)."""
    import cv2
    from tankside.sessions.archive.journal import complete_frames
    from tankside.sessions.archive.rawstore import RawReader

    r, d = _run_dir(a, run_id)
    if not (d / rf.RAW).exists():
        raise HTTPException(404, f"run {run_id} has no raw frames (raw.zarr missing)")
    if camera not in (0, 1):
        raise HTTPException(404, f"camera {camera} must be 0 (left) or 1 (right)")
    if frame not in set(complete_frames(d)):
        raise HTTPException(404, f"run {run_id} has no complete frame {frame}")
    reader = RawReader(d / rf.RAW)
    if frame % reader.decimate:
        raise HTTPException(
            409,
            f"run {run_id} was recorded in {r.mode} mode: raw frames are kept every "
            f"{reader.decimate} frames, frame {frame} has none",
        )
    img = np.asarray(reader.frame(frame)[camera])
    if img.dtype != np.uint8:
        img = (img.astype(np.float64) * (255.0 / max(1.0, float(img.max())))).astype(np.uint8)
    ok, png = cv2.imencode(".png", img)
    if not ok:  # pragma: no cover - OpenCV encodes any 2-D uint8 array
        raise HTTPException(500, "PNG encoding failed")
    return Response(png.tobytes(), media_type="image/png", headers={"Cache-Control": "no-store"})


@router.get("/runs/{run_id}/markers/first")
def first_markers(
    run_id: int, _: Principal = Depends(current_user), a: Archive = Depends(get_archive)
) -> dict[str, Any]:
    """Markers detected in the first complete frame pair (per camera, px) and the automatic epipolar match
    (pairs of indices, ordered by u in the left camera) or ``match_error`` saying why there is none."""
    from tankside.sessions.wec.run_tracks import first_pair_candidates, run_rig

    d = _raw_run(a, run_id)
    try:
        out = first_pair_candidates(d)
    except (SessionsError, PipelineError) as exc:
        raise HTTPException(409, f"run {run_id}: {exc}") from None
    body = run_rig(d).get("body")
    out["run_id"] = run_id
    out["body"] = body if isinstance(body, dict) and body else None  # the simulated float's true parameters
    return out


def _check_request(run_id: int, d: Path, body: TrackRequest) -> np.ndarray | None:
    """422 for a first match that cannot work (shape, outside the image, no marker near a click, count)."""
    from tankside.sessions.wec.run_tracks import first_pair_candidates

    try:
        cand = first_pair_candidates(d)
    except (SessionsError, PipelineError) as exc:
        raise HTTPException(409, f"run {run_id}: {exc}") from None
    if body.first_match is None:
        if cand["match"] is None:
            raise HTTPException(
                422, f"automatic first match refused: {cand['match_error']}; give first_match (click the pairs)"
            )
        n = len(cand["match"])
        if body.markers is not None and n != body.markers:
            raise HTTPException(422, f"markers {body.markers} expected but the automatic first match pairs {n}")
        return None
    init = np.asarray(body.first_match, dtype=np.float64) if body.first_match else np.zeros((0, 4))
    if init.ndim != 2 or init.shape[1] != 4 or len(init) == 0:
        raise HTTPException(422, "first_match must be a non-empty list of [uL, vL, uR, vR] in pixels, one per marker")
    if body.markers is not None and len(init) != body.markers:
        raise HTTPException(422, f"markers {body.markers} expected but first_match gives {len(init)} pair(s)")
    for k, row in enumerate(init):
        for c in range(2):
            u, v = row[2 * c], row[2 * c + 1]
            w, h = cand["image_size"][c]
            if not (np.isfinite(u) and np.isfinite(v) and 0 <= u <= w - 1 and 0 <= v <= h - 1):
                raise HTTPException(
                    422,
                    f"first_match[{k}] camera {c}: ({u:g}, {v:g}) px lies outside the "
                    f"{w}×{h} px image (0 ≤ u ≤ {w - 1}, 0 ≤ v ≤ {h - 1})",
                )
            pts = np.asarray(cand["cameras"][c], dtype=np.float64).reshape(-1, 2)
            dist = float(np.min(np.hypot(*(pts - [u, v]).T))) if len(pts) else np.inf
            if dist > REACQUIRE_PX:
                raise HTTPException(
                    422,
                    f"first_match[{k}] camera {c}: no marker within {REACQUIRE_PX:g} px of "
                    f"({u:.1f}, {v:.1f}) px (nearest {dist:.1f} px)",
                )
    return init.reshape(-1, 2, 2)


@router.post("/runs/{run_id}/tracks", status_code=202)
def start_tracking(
    run_id: int, body: TrackRequest, request: Request, p: Principal = Depends(staff), a: Archive = Depends(get_archive)
) -> dict[str, Any]:
    """Track the run's markers in the background; poll ``GET /api/runs/{id}/tracks/status``."""
    from tankside.sessions.wec.run_tracks import store_run_tracks, track_run_dir

    jobs = _jobs(request)
    with _lock:
        job = jobs.get(run_id)
        if job is not None and job["state"] == "running":
            raise HTTPException(
                409,
                f"run {run_id} is being tracked already ({job['done']} of {job['total']} "
                "frame pairs); wait for it to finish",
            )
        d = _raw_run(a, run_id)
        init = _check_request(run_id, d, body)
        job = {"state": "running", "done": 0, "total": 0, "error": "", "seconds": 0.0, "by": p.name}
        jobs[run_id] = job

    def progress(done: int, total: int) -> None:
        job["done"], job["total"] = done, total

    def work() -> None:
        t0 = time.perf_counter()
        try:
            tracks, sha = track_run_dir(
                d, markers=body.markers, initial_uv=init, max_residual_px=body.max_residual_px, progress=progress
            )
            store_run_tracks(a, run_id, tracks, {"calibration_sha256": sha, "run_id": run_id, "tracked_by": p.name})
            job.update(state="done", markers=len(tracks.names), measured_percent=100 * float(tracks.measured.mean()))
        except (SessionsError, PipelineError, OSError, RuntimeError) as exc:
            job.update(state="failed", error=str(exc))
        finally:
            job["seconds"] = round(time.perf_counter() - t0, 3)

    threading.Thread(target=work, name=f"track-run-{run_id}", daemon=True).start()
    return {"run_id": run_id, "state": "running"}


@router.get("/runs/{run_id}/tracks/status")
def tracking_status(
    run_id: int, request: Request, _: Principal = Depends(current_user), a: Archive = Depends(get_archive)
) -> dict[str, Any]:
    """``state``: none | running | done | failed, with frame pairs ``done`` of ``total``, ``error``, ``seconds``."""
    from tankside.sessions.wec.run_tracks import TRACKS_FILE

    _r, d = _run_dir(a, run_id)
    job = _jobs(request).get(run_id)
    if job is not None:
        return {"run_id": run_id, **{k: v for k, v in job.items() if k != "by"}}
    return {"run_id": run_id, "state": "done" if (d / TRACKS_FILE).exists() else "none"}


def _tracks_path(a: Archive, run_id: int) -> Path:
    """The run's tracks.nc, 404 when it has none yet."""
    from tankside.sessions.wec.run_tracks import TRACKS_FILE

    _r, d = _run_dir(a, run_id)
    p = d / TRACKS_FILE
    if not p.exists():
        raise HTTPException(404, f"run {run_id} has no marker tracks yet (POST /api/runs/{run_id}/tracks makes them)")
    return p


def _tracks(a: Archive, run_id: int, path: Path | None = None) -> Any:
    """The run's marker tracks (read from ``path`` when the caller has looked it up already)."""
    from tankside.sessions.wec.tracks_nc import read_tracks

    try:
        return read_tracks(path or _tracks_path(a, run_id))
    except SessionsError as exc:
        raise HTTPException(409, f"run {run_id}: {exc}") from None


@router.get("/runs/{run_id}/tracks")
def get_tracks(
    run_id: int,
    max_points: int = Query(2000, ge=10, le=20000),
    _: Principal = Depends(current_user),
    a: Archive = Depends(get_archive),
) -> dict[str, Any]:
    """Marker trajectories (mm, decimated to ≤ ``max_points``, null = not measured), % measured and median residual
    per marker; body roll/pitch/yaw (deg, relative to the first fully measured frame) with ≥ 3 markers, the
    distance of the first two markers (mm) with 2."""
    return tracks_response(_tracks(a, run_id), max_points)


@router.get("/runs/{run_id}/tracks/decay")
def tracks_decay(
    run_id: int,
    quantity: str = Query("pitch", max_length=16),
    marker: int = Query(0, ge=0, le=63),
    inertia: float | None = Query(None),
    stiffness: float | None = Query(None),
    start: float | None = Query(None),
    prominence: float | None = Query(None),
    max_points: int = Query(2000, ge=10, le=20000),
    _: Principal = Depends(current_user),
    a: Archive = Depends(get_archive),
) -> dict[str, Any]:
    """Free decay of one quantity (thesis §4.4.2): ζ, f_n, f_d, extrema used (times and values, for plotting),
    critical damping 2√(I k) when inertia (kg·m²) and stiffness (N·m/rad) are given; plus the trace."""
    return decay_response(_tracks(a, run_id), quantity, marker, inertia, stiffness, start, prominence, max_points)


@router.get("/runs/{run_id}/tracks/power")
def tracks_power(
    run_id: int,
    damping: float = Query(...),
    quantity: str = Query("pitch", max_length=16),
    marker: int = Query(0, ge=0, le=63),
    stiffness: float = Query(0.0),
    scale: float = Query(10.0),
    window: str | None = Query(None, max_length=64),
    max_points: int = Query(2000, ge=10, le=20000),
    _: Principal = Depends(current_user),
    a: Archive = Depends(get_archive),
) -> dict[str, Any]:
    """Absorbed power P(t) = c θ̇² + k θ θ̇ (W, eq. 4.11–4.13), its mean over ``window`` (t0:t1 s) at model scale and
    Froude-scaled to full scale (λ = ``scale``)."""
    return power_response(_tracks(a, run_id), quantity, marker, damping, stiffness, scale, window, max_points)


@router.get("/runs/{run_id}/tracks/rao")
def tracks_rao(
    run_id: int,
    quantity: str = Query("pitch", max_length=16),
    probe: str | None = Query(None, max_length=64),
    window: str | None = Query(None, max_length=64),
    freq_hz: float | None = Query(None),
    scale: float = Query(10.0),
    zero: str = Query("first", max_length=8),
    max_points: int = Query(2000, ge=10, le=20000),
    _: Principal = Depends(current_user),
    a: Archive = Depends(get_archive),
) -> dict[str, Any]:
    """Regular-wave response (eq. 4.10): motion amplitude over the front probe's wave amplitude at the plan's
    frequency (or ``freq_hz``, or the probe's dominant one), by harmonic fit over ``window`` (t0:t1 s); model and
    full scale (λ = ``scale``)."""
    run_dir = _tracks_path(a, run_id).parent  # 404 when the run has no tracks yet; run_test reads them
    return rao_response(run_dir, quantity, probe, window, freq_hz, scale, zero, max_points)


@router.post("/runs/{run_id}/tracks/compare")
def tracks_compare(
    run_id: int, body: CompareRequest, _: Principal = Depends(current_user), a: Archive = Depends(get_archive)
) -> dict[str, Any]:
    """The run's tracks against an uploaded reference (QTM 3D/6D TSV or CSV trace, sent as text; nothing is stored):
    mean and SD of the % difference (eq. 4.5–4.6), RMSE (eq. 4.7), lag, offset, space fit, the aligned series."""
    path = _tracks_path(a, run_id)
    return compare_response(path, _tracks(a, run_id, path).xyz.shape[1], body)
