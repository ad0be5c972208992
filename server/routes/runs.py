"""Routes of the Archive and Review pages; the Record page's (:mod:`.record`) are included at the end.

Reading needs a signed-in user; recording (moves the wavemaker and arms the cameras) needs the control lease
(:func:`require_control`); creating sessions/campaigns and starting reprocessing need a technician or admin.
The archive is :class:`tankside.sessions.archive.index.Archive` on the station's data directory and database URL.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from fastapi import APIRouter, Depends, HTTPException, Query, Request
from fastapi.responses import FileResponse, Response
from pydantic import BaseModel, Field
from sqlalchemy import select
from tankside.pipeline.errors import PipelineError
from tankside.server.archive_access import archive_lifespan, find_run, get_archive, reference_products
from tankside.server.db import Comment
from tankside.server.routes import record, review_surface, tracks
from tankside.server.security.auth import Principal, client_of, current_user, require_role
from tankside.server.station import Station, get_station
from tankside.sessions.archive import run_files as rf
from tankside.sessions.archive.index import Archive, SessionRow, run_record, run_subject
from tankside.sessions.errors import SessionsError
from tankside.sessions.products import review_maps
from tankside.sessions.products.nc_lock import NC_LOCK

router = APIRouter(prefix="/api", lifespan=archive_lifespan)  # opens the archive at station start
staff = require_role("technician", "admin")


class NewSession(BaseModel):
    name: str = Field(min_length=1, max_length=128, pattern=r"^[^/]+$")
    water_depth_mm: float | None = Field(default=None, gt=0, le=10_000)
    structure: dict[str, Any] = Field(default_factory=dict)
    notes: str = Field(default="", max_length=10_000)
    tags: list[str] = Field(default_factory=list, max_length=50)


class NewComment(BaseModel):
    text: str = Field(min_length=1, max_length=10_000)


@router.get("/sessions")
def list_sessions(_: Principal = Depends(current_user), a: Archive = Depends(get_archive)) -> dict[str, Any]:
    with a.session() as s:
        rows = s.scalars(select(SessionRow).order_by(SessionRow.name)).all()
        out = [
            {
                "id": r.id,
                "name": r.name,
                "created": r.created.isoformat() + "Z",
                "water_depth_mm": r.water_depth_mm,
                "structure": r.structure,
                "notes": r.notes,
                "tags": r.tags,
            }
            for r in rows
        ]
    return {"sessions": out}


@router.post("/sessions", status_code=201)
def add_session(body: NewSession, _: Principal = Depends(staff), a: Archive = Depends(get_archive)) -> dict[str, Any]:
    row = a.get_or_create_session(
        body.name, water_depth_mm=body.water_depth_mm, structure=body.structure, notes=body.notes, tags=body.tags
    )
    return {"id": row.id, "name": row.name}


@router.get("/runs")
def list_runs(
    session: str | None = Query(None, max_length=128),
    state: str | None = Query(None, max_length=16),
    waveform: str | None = Query(None, max_length=64),
    tag: str | None = Query(None, max_length=64),
    since: str | None = Query(None, max_length=32),
    until: str | None = Query(None, max_length=32),
    q: str | None = Query(None, max_length=200),
    _: Principal = Depends(current_user),
    a: Archive = Depends(get_archive),
) -> dict[str, Any]:
    """Runs filtered by session, state, waveform, tag, start date range (ISO) and free text."""
    recs = [run_record(r, n) for r, n in a.runs(session, state)]
    if waveform:
        recs = [r for r in recs if r["waveform"] == waveform]
    if tag:
        recs = [r for r in recs if tag in r["tags"]]
    if since:
        recs = [r for r in recs if (r["started"] or "") >= since]
    if until:
        recs = [r for r in recs if r["started"] and r["started"] <= until + "~"]
    if q:
        recs = [r for r in recs if q.lower() in f"{r['session']} {r['reason']} {r['operator']} {r['factors']}".lower()]
    return {"runs": recs}


@router.get("/runs/{run_id}")
def get_run(run_id: int, _: Principal = Depends(current_user), a: Archive = Depends(get_archive)) -> dict[str, Any]:
    r, n = find_run(a, run_id)
    rec = run_record(r, n)
    rec["camera_settings"] = r.camera_settings
    rec["plan"] = r.plan.get("header", {})
    files = sorted(p.name for p in a.run_dir(r).glob("*") if p.is_file()) if a.run_dir(r).exists() else []
    rec["files"] = files
    return rec


@router.get("/runs/{run_id}/series")
def run_series(
    run_id: int,
    max_points: int = Query(2000, ge=10, le=20000),
    _: Principal = Depends(current_user),
    a: Archive = Depends(get_archive),
) -> dict[str, Any]:
    """Elevation (centre node, grid mean) and probe time series, decimated to ``max_points``; mm and s."""
    from tankside.sessions.archive.export import load_series

    r, _n = find_run(a, run_id)
    s = load_series(a.run_dir(r))

    def dec(v: Any) -> list[float | None]:
        arr = np.asarray(v, dtype=np.float64)
        step = max(1, len(arr) // max_points)
        return [None if not np.isfinite(x) else round(float(x), 5) for x in arr[::step]]

    out: dict[str, Any] = {"t": [], "eta_centre": [], "eta_mean": [], "probes": {}}
    if "t" in s:
        out.update(t=dec(s["t"]), eta_centre=dec(s["eta_centre"]), eta_mean=dec(s["eta_mean"]))
    out["probe_t"] = dec(s["probe_t"])
    out["probes"] = {name: dec(s["probe_mm"][:, k]) for k, name in enumerate(s["probe_names"])}
    with np.errstate(all="ignore"):
        out["amplitude_mm"] = None if "t" not in s else float(np.sqrt(2) * np.nanstd(s["eta_centre"]))
    return out


def _grid(v: Any) -> list[list[float | None]]:
    arr = np.asarray(v, dtype=np.float64)
    return [[None if not np.isfinite(x) else round(float(x), 4) for x in row] for row in arr]


@router.get("/runs/{run_id}/maps")
def run_maps(run_id: int, _: Principal = Depends(current_user), a: Archive = Depends(get_archive)) -> dict[str, Any]:
    """Amplitude (mm) and phase (rad) maps (row, col), an XTZ slice η(time, col) mm along the centre row, and
    the RAO map (thesis eq. 3.2, :func:`_rao`: what ``tankside rao`` computes) when the run has a reference whose
    grid can be matched to its own (else ``rao`` is null; the RAO figure says why)."""
    import xarray as xr

    r, p = _products(a, run_id)
    with NC_LOCK, xr.open_dataset(p) as ds:
        amp, phase, eta, t = ds["amplitude"].values, ds["phase"].values, ds["eta"].values, ds["time"].values
        freq = float(ds.attrs.get("freq_hz", 0.0))
    step = max(1, len(t) // 200)
    out: dict[str, Any] = {
        "freq_hz": freq,
        "amplitude_mm": _grid(amp),
        "phase_rad": _grid(phase),
        "xtz": {"t": [round(float(x), 4) for x in t[::step]], "eta_mm": _grid(eta[::step, eta.shape[1] // 2, :])},
        "rao": None,
    }
    try:
        rao = _rao(a, r, p, freq)
    except (PipelineError, SessionsError):
        rao = None
    if rao is not None:
        out["rao"] = _grid(rao["rao"].values)
    return out


MAP_FIGURES = review_maps.MAP_FIGURES


@router.get("/runs/{run_id}/maps/{kind}.png", response_class=Response, responses={200: {"content": {"image/png": {}}}})
def run_map_figure(
    run_id: int, kind: str, request: Request, _: Principal = Depends(current_user), a: Archive = Depends(get_archive)
) -> Response:
    """One of the run's maps (``kind`` in :data:`MAP_FIGURES`) as a PNG drawn by matplotlib
    (:mod:`tankside.sessions.products.figures`) from ``PRODUCTS.nc``: amplitude (mm) and unwrapped phase contours (rad)
    over the node positions, the XTZ slice η(x, t) along the centre row, and the RAO against the reference run.
    ``kind`` is checked against the fixed list and the run id is an integer: no path is built from user text.
    Drawn once per analysis (and reference), then served from the run's ``maps/`` cache
    (:mod:`tankside.sessions.products.map_cache`) with an ``ETag`` the browser revalidates (304)."""
    from tankside.sessions.products import map_cache

    if kind not in MAP_FIGURES:
        raise HTTPException(404, f"map {kind!r} is not one of {', '.join(MAP_FIGURES)}")
    r, p = _products(a, run_id)
    ref = reference_products(a, r) if kind == "rao" else None
    sources = [p] if ref is None else [p, ref]
    key = map_cache.map_key(kind, sources)
    headers = {"ETag": f'"{key}"', "Cache-Control": "private, no-cache"}
    if request.headers.get("if-none-match") == f'"{key}"':
        return Response(status_code=304, headers=headers)
    png = map_cache.cached_map(a.run_dir(r), kind, key)
    if png is not None:
        return Response(png, media_type="image/png", headers=headers)
    rds = _rao_or_404(a, r, p, run_id) if kind == "rao" else None
    png = review_maps.draw_map(kind, p, rds)
    map_cache.store_map(a.run_dir(r), kind, key, png)
    return Response(png, media_type="image/png", headers=headers)


def _products(a: Archive, run_id: int) -> tuple[Any, Path]:
    """(run row, its PRODUCTS.nc path); 404 naming what makes them when the run has none."""
    r, _n = find_run(a, run_id)
    p = a.run_dir(r) / rf.PRODUCTS
    if not p.exists():
        raise HTTPException(
            404, f"run {run_id} has no analysis products (regular-wave plan needed; tankside reprocess makes them)"
        )
    return r, p


def _rao_or_404(a: Archive, r: Any, products: Path, run_id: int) -> Any:
    """The RAO of :func:`_rao` at the products' own frequency (:func:`~tankside.sessions.products.review_maps.
    rao_of`); HTTP 404 saying why when the run has no RAO."""
    ref = reference_products(a, r)
    try:
        rds = review_maps.rao_of(products, ref) if ref is not None and ref.exists() else None
    except (PipelineError, SessionsError) as exc:
        raise HTTPException(404, f"run {run_id}: no RAO against its reference run: {exc}") from exc
    if rds is None:
        raise HTTPException(404, f"run {run_id} has no reference run with analysis products: no RAO")
    return rds


def _rao(a: Archive, r: Any, products: Path, freq_hz: float) -> Any:
    """RAO dataset of run ``r`` (its ``products``) against its reference run, by
    :func:`tankside.sessions.products.wave_analysis.rao_files` — the function ``tankside rao`` calls — or None
    when the run has no reference or the reference has no products.  Grids that cannot be matched raise
    :class:`~tankside.pipeline.errors.AnalysisError`; a reference at another frequency
    :class:`~tankside.sessions.errors.ProductError`."""
    from tankside.sessions.products.wave_analysis import rao_files

    rp = reference_products(a, r)
    if rp is None or not rp.exists():
        return None
    return rao_files(products, rp, freq_hz)


VIEW_FRAMES_MAX = 400  # a run's animation in the 3D view holds at most this many frames (decimated evenly)


@router.post("/runs/{run_id}/view")
def show_in_view(
    run_id: int,
    frame: int = Query(0, ge=0),
    what: str = Query("surface", pattern="^(surface|rao)$"),
    _: Principal = Depends(current_user),
    st: Station = Depends(get_station),
    a: Archive = Depends(get_archive),
) -> dict[str, Any]:
    """Show the run in the 3D view (viewing only: no hardware moves).  ``surface``: its reconstructed surface as
    an animation (at most :data:`VIEW_FRAMES_MAX` frames, a time slider and Play in every viewer) and frame
    ``frame`` as the live surface; ``rao``: its RAO map against its reference run as a coloured mesh."""
    import xarray as xr

    r, _n = find_run(a, run_id)
    if what == "rao":  # the same RAO as the Review page's map and `tankside rao` (_rao)
        r, p = _products(a, run_id)
        rds = _rao_or_404(a, r, p, run_id)
        if st.view is not None:
            st.view.show_rao_map(
                f"run{run_id}",
                rds["x0"].values,
                rds["y0"].values,
                rds["rao"].values,
                label=f"RAO of run {run_id} / reference run {r.reference_run_id}",
            )
        return {"run_id": run_id, "what": "rao", "shown": st.view is not None}
    p = a.run_dir(r) / rf.SURFACE
    if not p.exists():
        raise HTTPException(404, f"run {run_id} has no surface")
    with NC_LOCK, xr.open_dataset(p) as ds:
        n = ds.sizes["time"]
        if frame >= n:
            raise HTTPException(422, f"frame {frame} is beyond the run's {n} frames")
        step = max(1, -(-n // VIEW_FRAMES_MAX))
        x, y, z = (ds[v].values[frame] for v in ("x", "y", "z"))
        xs, ys, zs = (ds[v].values[::step] for v in ("x", "y", "z"))
        times = ds["time"].values[::step]
    if st.view is not None:
        ok = np.isfinite(xs) & np.isfinite(ys)
        count = np.maximum(ok.sum(axis=0), 1)
        gx = np.where(ok.any(axis=0), np.where(ok, xs, 0.0).sum(axis=0) / count, np.nan)  # mean node position
        gy = np.where(ok.any(axis=0), np.where(ok, ys, 0.0).sum(axis=0) / count, np.nan)
        st.view.show_animation(gx, gy, zs, times, title=f"run {run_id}", start=frame // step)
        st.view.update_surface(x, y, z)
    return {"run_id": run_id, "what": "surface", "frame": frame, "frames": len(times), "shown": st.view is not None}


@router.get("/compare")
def compare(
    a_id: int = Query(..., alias="a"),
    b_id: int = Query(..., alias="b"),
    p: Principal = Depends(current_user),
    a: Archive = Depends(get_archive),
) -> dict[str, Any]:
    """Two runs side by side and the amplitude ratio b / a (an RAO when a is b's reference)."""
    sa, sb = run_series(a_id, 2000, p, a), run_series(b_id, 2000, p, a)
    amp_a, amp_b = sa["amplitude_mm"], sb["amplitude_mm"]
    ratio = amp_b / amp_a if amp_a and amp_b else None
    return {
        "a": {"run": get_run(a_id, p, a), "series": sa},
        "b": {"run": get_run(b_id, p, a), "series": sb},
        "amplitude_ratio": ratio,
    }


@router.get("/runs/{run_id}/comments")
def comments(
    run_id: int,
    _: Principal = Depends(current_user),
    st: Station = Depends(get_station),
    a: Archive = Depends(get_archive),
) -> dict[str, Any]:
    """A run's comments: the station's one comment store (``/api/comments``), subject ``run/<id>``."""
    find_run(a, run_id)
    with st.db.session() as s:
        q = select(Comment).where(Comment.subject == run_subject(run_id)).order_by(Comment.id)
        return {
            "comments": [
                {"id": c.id, "at": c.at.isoformat() + "Z", "user": c.user, "subject": c.subject, "text": c.text}
                for c in s.scalars(q).all()
            ]
        }


@router.post("/runs/{run_id}/comments", status_code=201)
def add_comment(
    run_id: int,
    body: NewComment,
    request: Request,
    p: Principal = Depends(current_user),
    st: Station = Depends(get_station),
    a: Archive = Depends(get_archive),
) -> dict[str, Any]:
    """Any signed-in user may comment on a run (supervisors review by commenting); audited like /api/comments."""
    find_run(a, run_id)
    with st.db.session() as s:
        c = Comment(user=p.name, subject=run_subject(run_id), text=body.text)
        s.add(c)
        s.flush()
        cid = c.id
    st.db.audit(p.name, "comment.add", target=run_subject(run_id), client=client_of(request))
    return {"id": cid}


@router.get("/runs/{run_id}/export/{fmt}")
def export_run(run_id: int, fmt: str, _: Principal = Depends(current_user), a: Archive = Depends(get_archive)) -> Any:
    from tankside.sessions.archive.export import FORMATS, export_cached

    if fmt not in FORMATS:
        raise HTTPException(404, f"export format {fmt!r} is not one of {', '.join(FORMATS)}")
    r, _n = find_run(a, run_id)
    ext = {"netcdf": "nc", "csv": "csv", "png": "png", "rrd": "rrd"}[fmt]
    out = a.run_dir(r) / "exports" / f"run{run_id}.{ext}"
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        export_cached(a, run_id, fmt, out)  # made once per version of the run, then served as a file
    except SessionsError as exc:
        raise HTTPException(422, str(exc)) from None
    return FileResponse(out, filename=out.name)


router.include_router(record.router)
router.include_router(tracks.router)  # the motion-capture panel
router.include_router(review_surface.router)  # the Review page's surface playback
