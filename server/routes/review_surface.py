"""The Review page's surface playback: a run's reconstructed surface η(time, row, col), decimated for the page.

Reading only (a signed-in user); nothing moves. Included by :mod:`tankside.server.routes.runs` under ``/api``.
The page colours each frame's nodes on one symmetric scale (``limit_mm``) and moves a time line over the series
plots as it plays.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from fastapi import APIRouter, Depends, HTTPException, Query
from tankside.server.archive_access import find_run, get_archive
from tankside.server.security.auth import Principal, current_user
from tankside.sessions.archive import run_files as rf
from tankside.sessions.archive.index import Archive
from tankside.sessions.products.nc_lock import NC_LOCK

router = APIRouter()  # paths under /api: runs.router includes it under its prefix

PLAYBACK_FRAMES_MAX = 400  # frames one answer may hold (evenly decimated in time)
PLAYBACK_CELLS_MAX = 20_000  # nodes per frame one answer may hold (every k-th row and column)
LIMIT_PERCENTILE = 99.5  # the colour limit: this percentile of |η| over the frames sent (a spike does not wash it out)
LIMIT_FLOOR_MM = 0.05


def _mean_axis(v: np.ndarray, axis: tuple[int, int]) -> list[float | None]:
    """Mean node coordinate (mm) of each column (``axis`` = (0, 1): over time and rows) or row, None where no node
    was measured."""
    ok = np.isfinite(v)
    n = ok.sum(axis=axis)
    with np.errstate(all="ignore"):
        m = np.where(n > 0, np.where(ok, v, 0.0).sum(axis=axis) / np.maximum(n, 1), np.nan)
    return [None if not np.isfinite(x) else round(float(x), 2) for x in m]


def _nested(z: np.ndarray) -> list[Any]:
    """(time, row, col) mm → nested lists rounded to 0.001 mm, None where a node was not measured."""
    rounded = np.round(z, 3).astype(object)
    rounded[~np.isfinite(z)] = None
    out: list[Any] = rounded.tolist()
    return out


@router.get("/runs/{run_id}/surface")
def run_surface(
    run_id: int,
    max_frames: int = Query(200, ge=2, le=PLAYBACK_FRAMES_MAX),
    max_cells: int = Query(3000, ge=4, le=PLAYBACK_CELLS_MAX),
    _: Principal = Depends(current_user),
    a: Archive = Depends(get_archive),
) -> dict[str, Any]:
    """The run's surface for playback: ``eta_mm`` (time, row, col) at most ``max_frames`` frames (every
    ``frame_step``-th of ``frames_total``) of at most ``max_cells`` nodes (every ``node_step``-th row and column),
    ``times_s`` of the frames sent, ``x_mm`` (per column) and ``y_mm`` (per row) the mean node positions in the
    world frame (x along the flume), and ``limit_mm`` the colour scale's ± limit. 404 when the run has no surface
    (nothing reconstructed: a motion-capture run, or one that recorded no frame pair)."""
    import xarray as xr

    r, _n = find_run(a, run_id)
    p = a.run_dir(r) / rf.SURFACE
    if not p.exists():
        raise HTTPException(404, f"run {run_id} has no reconstructed surface to play")
    with NC_LOCK, xr.open_dataset(p) as ds:
        n, rows, cols = (int(ds.sizes[d]) for d in ds["z"].dims)
        step = max(1, math.ceil(n / max_frames))
        k = max(1, math.floor(math.sqrt(rows * cols / max_cells)))
        while math.ceil(rows / k) * math.ceil(cols / k) > max_cells:
            k += 1
        sel = {ds["z"].dims[0]: slice(None, None, step), ds["z"].dims[1]: slice(None, None, k)}
        sel[ds["z"].dims[2]] = slice(None, None, k)
        z = ds["z"].isel(sel).values.astype(np.float64)
        x = ds["x"].isel(sel).values.astype(np.float64)
        y = ds["y"].isel(sel).values.astype(np.float64)
        times = ds["time"].values[::step].astype(np.float64)
    finite = np.abs(z[np.isfinite(z)])
    limit = float(np.percentile(finite, LIMIT_PERCENTILE)) if finite.size else 0.0
    return {
        "run_id": run_id,
        "frames_total": n,
        "frame_step": step,
        "node_step": k,
        "shape": list(z.shape),
        "times_s": [round(float(t), 4) for t in times],
        "x_mm": _mean_axis(x, (0, 1)),
        "y_mm": _mean_axis(y, (0, 2)),
        "limit_mm": round(max(limit, LIMIT_FLOOR_MM), 3),
        "eta_mm": _nested(z),
    }
