"""Export a run: one NetCDF file, a CSV of time series, a PNG figure, or a Rerun ``.rrd`` recording.

* ``netcdf`` — the surface (x, y, z (time, row, col) mm, counts) plus probe samples (``probe_time`` s,
  ``eta_probe`` (probe_time, probe) mm) and the run's metadata as attributes (JSON strings);
* ``csv`` — ``t_s, eta_centre_mm, eta_mean_mm, n_measured, <probe>_mm…`` per frame (probes interpolated onto
  the frame times);
* ``png`` — elevation and probe time series;
* ``rrd`` — a Rerun recording written to a file (no viewer): on the ``frame`` (sequence) and ``time`` (s)
  timelines, ``tank/cam{k}/image`` raw frames, ``tank/cam{k}/dots`` the indexed centroids (stored ones in dots
  mode, measured points reprojected otherwise), ``world/surface`` the measured grid as a mesh (mm, Z up),
  ``series/elevation/*`` and ``series/probe/*`` scalars; the world frame is logged once as right-handed Z-up.
Every file is written to a temporary name and renamed into place.
"""

from __future__ import annotations

import json
import os
import threading
from collections import OrderedDict
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from tankside.sessions.archive import run_files as rf
from tankside.sessions.archive.index import Archive, run_record
from tankside.sessions.archive.journal import probe_table, unique_tmp
from tankside.sessions.archive.rawstore import RawReader
from tankside.sessions.errors import ArchiveError, OutputError
from tankside.sessions.products.map_cache import map_key
from tankside.sessions.products.nc_lock import NC_LOCK

FORMATS = ("netcdf", "csv", "png", "rrd")


def _tmp(out: Path) -> Path:
    return unique_tmp(out)


SERIES_CACHE_RUNS = 8  # runs whose series stay in memory (a 60 s, 100 fps run at 27×50: ~65 MB of z)
_series: OrderedDict[tuple[str, str], dict[str, Any]] = OrderedDict()
_series_lock = threading.Lock()
_series_making: dict[tuple[str, str], threading.Lock] = {}


def load_series(run_dir: Path) -> dict[str, Any]:
    """Frame times s, centre and mean elevation mm, measured counts, probes (names, t s, mm).

    Read once per version of the run's files (surface and journal: name, size, mtime) and then served from
    memory, arrays read-only: 20 clients reading a 60 s run's series and exports during a recording each parsed
    the whole journal and surface per request, and the station stopped answering within 30 s (soak)."""
    d = Path(run_dir)
    key = (str(d.resolve()), map_key("series", [d / rf.SURFACE, d / rf.JOURNAL]))
    with _series_lock:
        hit = _series.get(key)
        if hit is not None:
            _series.move_to_end(key)
            return hit
        one = _series_making.setdefault(key, threading.Lock())
    with one:  # one reader reads a version; the others wait for it (twenty at once each read it: timeouts)
        with _series_lock:
            hit = _series.get(key)
        if hit is not None:
            return hit
        out = _load_series(d)
        for v in out.values():
            if isinstance(v, np.ndarray):
                v.setflags(write=False)
        with _series_lock:
            _series[key] = out
            _series_making.pop(key, None)
            while len(_series) > SERIES_CACHE_RUNS:
                _series.popitem(last=False)
    return out


def _load_series(run_dir: Path) -> dict[str, Any]:
    import xarray as xr

    out: dict[str, Any] = {}
    surf = run_dir / rf.SURFACE
    if surf.exists():
        with NC_LOCK, xr.open_dataset(surf) as ds:
            z = ds["z"].values
            out.update(t=ds["time"].values, z=z, x=ds["x"].values, y=ds["y"].values)
        rows, cols = z.shape[1:]
        out["eta_centre"] = z[:, rows // 2, cols // 2]
        with np.errstate(all="ignore"):
            out["eta_mean"] = np.nanmean(z.reshape(len(z), -1), axis=1) if len(z) else np.zeros(0)
        out["n_measured"] = np.isfinite(z).reshape(len(z), -1).sum(axis=1)
    names, table = probe_table(run_dir)
    out["probe_names"], out["probe_t"], out["probe_mm"] = names, table[:, 0], table[:, 1:]
    return out


_export_locks: dict[str, threading.Lock] = {}
_export_locks_lock = threading.Lock()


def export_cached(archive: Archive, run_id: int, fmt: str, out: str | Path) -> Path:
    """:func:`export` to ``out`` unless ``out`` already holds this export of the run's current files and record
    (its key kept beside it in ``OUT.key``); concurrent requests for one file wait for one writer."""
    out = Path(out)
    run = archive.get_run(run_id)
    d = archive.run_dir(run)
    session = next((n for r, n in archive.runs() if r.id == run_id), "")
    sources = [d / rf.SURFACE, d / rf.JOURNAL, d / rf.RUN_JSON, d / rf.PROBES]
    key = map_key(fmt + json.dumps(run_record(run, session), sort_keys=True, default=str), sources)
    keyfile = out.with_name(out.name + ".key")
    with _export_locks_lock:
        lock = _export_locks.setdefault(str(out.resolve()), threading.Lock())
    with lock:
        try:
            if out.exists() and keyfile.read_text() == key:
                return out
        except OSError:
            pass
        keyfile.unlink(missing_ok=True)
        export(archive, run_id, fmt, out)
        tmp = _tmp(keyfile)
        tmp.write_text(key)
        os.replace(tmp, keyfile)
    return out


def export(archive: Archive, run_id: int, fmt: str, out: str | Path) -> Path:
    if fmt not in FORMATS:
        raise ArchiveError(f"export format {fmt!r} is not one of {', '.join(FORMATS)}")
    run = archive.get_run(run_id)
    d = archive.run_dir(run)
    session = next((n for r, n in archive.runs() if r.id == run_id), "")
    meta = run_record(run, session)
    out = Path(out)
    if not out.parent.is_dir():
        raise OutputError(f"{out}: output folder {out.parent} does not exist")
    s = load_series(d)
    if fmt != "rrd" and "t" not in s:
        raise ArchiveError(f"run {run_id} has no surface yet (tankside reprocess --session {session})")
    tmp = _tmp(out)
    try:
        {"netcdf": _netcdf, "csv": _csv, "png": _png, "rrd": _rrd}[fmt](d, s, meta, tmp)
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return out


def _netcdf(d: Path, s: dict[str, Any], meta: dict[str, Any], tmp: Path) -> None:
    import xarray as xr

    with NC_LOCK, xr.open_dataset(d / rf.SURFACE) as ds:
        ds = ds.load()
    ds = ds.assign_coords(probe_time=("probe_time", s["probe_t"]), probe=("probe", s["probe_names"]))
    ds["eta_probe"] = (("probe_time", "probe"), s["probe_mm"])
    ds["eta_probe"].attrs.update(units="mm", long_name="wave probe elevation")
    ds["probe_time"].attrs.update(units="s", long_name="probe sample time since the trigger start")
    ds.attrs.update(
        {
            f"run_{k}": json.dumps(v) if not isinstance(v, str | int | float) else v
            for k, v in meta.items()
            if v is not None
        }
    )
    with NC_LOCK:
        ds.to_netcdf(tmp, format="NETCDF4")


def _csv(d: Path, s: dict[str, Any], meta: dict[str, Any], tmp: Path) -> None:
    t = s["t"]
    cols = [t, s["eta_centre"], s["eta_mean"], s["n_measured"]]
    head = ["t_s", "eta_centre_mm", "eta_mean_mm", "n_measured"]
    for k, name in enumerate(s["probe_names"]):
        cols.append(np.interp(t, s["probe_t"], s["probe_mm"][:, k]) if len(s["probe_t"]) else np.full(len(t), np.nan))
        head.append(f"{name}_mm")
    body = np.column_stack(cols)
    with open(tmp, "w") as fh:
        fh.write(f"# run {meta['id']} session {meta['session']} state {meta['state']}\n")
        fh.write(",".join(head) + "\n")
        np.savetxt(fh, body, delimiter=",", fmt="%.6g")


def _png(d: Path, s: dict[str, Any], meta: dict[str, Any], tmp: Path) -> None:
    from matplotlib.figure import Figure  # no pyplot: request threads may draw at the same time

    fig = Figure(figsize=(9, 5))
    ax = fig.subplots(2, 1, sharex=True)
    ax[0].plot(s["t"], s["eta_centre"], label="centre node")
    ax[0].plot(s["t"], s["eta_mean"], label="grid mean")
    ax[0].set_ylabel("η (mm)")
    ax[0].legend(loc="upper right")
    for k, name in enumerate(s["probe_names"]):
        ax[1].plot(s["probe_t"], s["probe_mm"][:, k], label=name)
    ax[1].set_ylabel("probe η (mm)")
    ax[1].set_xlabel("time since trigger start (s)")
    ax[1].legend(loc="upper right")
    fig.suptitle(f"run {meta['id']} ({meta['session']}, {meta['state']})")
    fig.savefig(tmp, format="png", dpi=90)


def _faces(rows: int, cols: int) -> NDArray[np.uint32]:
    idx = np.arange(rows * cols).reshape(rows, cols)
    a, b, c, e = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    return np.concatenate([np.stack([a, c, b], 1), np.stack([b, c, e], 1)]).astype(np.uint32)


def _rrd(d: Path, s: dict[str, Any], meta: dict[str, Any], tmp: Path, max_frames: int = 500) -> None:
    import rerun as rr
    from tankside.pipeline.calibration.formats import read_json

    rec = rr.RecordingStream(f"tankside_run_{meta['id']}")
    rec.save(str(tmp))
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log("run", rr.TextDocument(json.dumps(meta, indent=1)), static=True)
    raw = RawReader(d / rf.RAW) if (d / rf.RAW).exists() else None
    rig = read_json(d / rf.CALIBRATION) if (d / rf.CALIBRATION).exists() else None
    fps = float(meta.get("fps") or 100.0)
    if "t" in s:
        rows, cols = s["z"].shape[1:]
        faces = _faces(rows, cols)
        step = max(1, len(s["t"]) // max_frames)
        shown = np.arange(0, len(s["t"]), step)
        # Time series in one columnar send each (one call per frame or sample cost ~40 µs of Python apiece).
        ts = s["t"][shown].astype(np.float64)
        index = [
            rr.TimeColumn("frame", sequence=np.rint(ts * fps).astype(np.int64)),
            rr.TimeColumn("time", duration=ts),
        ]
        for name in ("centre", "mean"):
            values = np.nan_to_num(np.asarray(s[f"eta_{name}"], dtype=np.float64)[shown])
            rec.send_columns(f"series/elevation/{name}", indexes=index, columns=rr.Scalars.columns(scalars=values))
        for n in shown:
            t = float(s["t"][n])
            i = round(t * fps)
            rec.set_time("frame", sequence=i)
            rec.set_time("time", duration=t)
            xyz = np.stack([s["x"][n], s["y"][n], s["z"][n]], -1).reshape(-1, 3)
            ok = np.isfinite(xyz).all(axis=1)
            keep = faces[ok[faces].all(axis=1)]
            rec.log("world/surface", rr.Mesh3D(vertex_positions=np.nan_to_num(xyz), triangle_indices=keep))
            rec.log("world/points", rr.Points3D(xyz[ok], radii=0.5))
            if raw is not None and i % raw.decimate == 0 and i // raw.decimate < raw.shape[0]:
                for k, img in enumerate(raw.frame(i)):
                    rec.log(f"tank/cam{k}/image", rr.Image(img))
            for k in range(2):
                if raw is not None and raw.dots is not None:
                    uv = raw.dots_of(i)[k].reshape(-1, 2)
                elif rig is not None:
                    uv = rig[k].project(xyz[ok]) if ok.any() else np.zeros((0, 2))
                else:
                    continue
                rec.log(f"tank/cam{k}/dots", rr.Points2D(uv[np.isfinite(uv).all(axis=1)], radii=1.5))
    if len(s["probe_names"]) and len(s["probe_t"]):
        pt = [rr.TimeColumn("time", duration=np.asarray(s["probe_t"], dtype=np.float64))]
        for k, name in enumerate(s["probe_names"]):
            values = np.asarray(s["probe_mm"][:, k], dtype=np.float64)
            rec.send_columns(f"series/probe/{name}", indexes=pt, columns=rr.Scalars.columns(scalars=values))
    rec.flush()
    rec.disconnect()
