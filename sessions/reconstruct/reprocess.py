"""Re-run reconstruction over archived runs, one run per Dask task (LocalCluster by default).

:func:`process_run_dir` is the unit of work (also called at the end of every recording): the run's complete
frames (from its journal) → :class:`Reconstructor` in frame order (raw mode) or triangulation of the stored dot
centroids (dots mode) → ``surface.nc`` (atomic) and ``probes.csv``; a ``products.json`` manifest records the
method version and the inputs, so a finished run is skipped unless ``force`` (idempotent), and a session that was
interrupted resumes where it stopped.  :func:`reprocess_session` maps it over a session's runs with
``dask.distributed`` (``scheduler=None``: a ``LocalCluster`` of ``workers`` processes; an address: that cluster)
and reports each finished run to ``on_progress(done, total, result)``.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from tankside.pipeline.calibration.formats import read_json
from tankside.pipeline.errors import PipelineError
from tankside.pipeline.stereo.reconstruction import ReconstructionConfig, Reconstructor
from tankside.pipeline.stereo.triangulation import triangulate
from tankside.sessions.archive import run_files as rf
from tankside.sessions.archive.journal import (
    atomic_write_bytes,
    atomic_write_json,
    complete_frames,
    probe_table,
)
from tankside.sessions.archive.rawstore import RawReader
from tankside.sessions.errors import RecordingError
from tankside.sessions.products.surface_nc import SurfaceWriter

METHOD_VERSION = "reconstruct-1"


def _key(frames: list[int], recon: ReconstructionConfig) -> dict[str, Any]:
    return {
        "method": METHOD_VERSION,
        "frames": len(frames),
        "last": frames[-1] if frames else -1,
        "recon": json.loads(json.dumps(asdict(recon), default=str)),
    }


def is_current(run_dir: str | Path, recon: ReconstructionConfig | None = None) -> bool:
    """True when the run's products were made by this method version from its current frames."""
    d = Path(run_dir)
    manifest = d / rf.MANIFEST
    if not manifest.exists() or not (d / rf.RUN_JSON).exists():
        return False
    rows, cols = json.loads((d / rf.RUN_JSON).read_text())["grid"]
    recon = recon or ReconstructionConfig(rows=rows, cols=cols)
    return bool(json.loads(manifest.read_text()).get("key") == _key(complete_frames(d), recon))


def process_run_dir(
    run_dir: str | Path, recon: ReconstructionConfig | None = None, force: bool = False
) -> dict[str, str]:
    """Reconstruct one run directory; returns its products {name: file} (see module docstring)."""
    d = Path(run_dir)
    meta = json.loads((d / rf.RUN_JSON).read_text())
    rows, cols = meta["grid"]
    recon = recon or ReconstructionConfig(rows=rows, cols=cols)
    frames = complete_frames(d)
    key = _key(frames, recon)
    manifest = d / rf.MANIFEST
    if not force and is_current(d, recon):
        return dict(json.loads(manifest.read_text())["products"])
    if not frames:
        raise RecordingError(f"{d}: no complete frames to reconstruct")
    fps = float(meta["settings"]["fps"])
    rig = read_json(d / rf.CALIBRATION)
    reader = RawReader(d / rf.RAW)
    w = SurfaceWriter(d / rf.SURFACE, rows, cols, fps, {"method": METHOD_VERSION, "source": rf.RAW})
    try:
        if meta["settings"]["mode"] == "dots":
            _from_dots(w, rig, reader, frames, fps, recon)
        else:
            with Reconstructor(rig, recon) as rec:
                for i in frames:
                    res = rec.process(reader.frame(i))
                    w.append(res.xyz, res.residual_px, res.n_detected, res.n_indexed, res.n_rejected, time_s=i / fps)
        w.close()
    except BaseException:
        w.abort()
        raise
    products = {"surface": rf.SURFACE}
    names, table = probe_table(d)
    if len(table):
        buf = io.StringIO()
        wr = csv.writer(buf)
        wr.writerow(["t_s", *(f"{n}_mm" for n in names)])
        wr.writerows(np.round(table, 6).tolist())
        atomic_write_bytes(d / rf.PROBES, buf.getvalue().encode())
        products["probes"] = rf.PROBES
    freq = meta.get("rig", {}).get("wave_freq_hz")
    if freq:
        products.update(_analysis(d, float(freq), meta))
    atomic_write_json(manifest, {"key": key, "products": products})
    return products


def _analysis(d: Path, freq_hz: float, meta: dict[str, Any]) -> dict[str, str]:
    """Wave analysis of a regular-wave run → ``PRODUCTS.nc`` (η, amplitude, phase maps); {} when it cannot run."""
    from tankside.sessions.errors import SessionsError
    from tankside.sessions.products.datasets import atomic_write
    from tankside.sessions.products.wave_analysis import analyze_file

    still = max(5, int(float(meta["settings"].get("preroll_s", 0.5)) * float(meta["settings"]["fps"]) * 0.8))
    try:
        atomic_write(analyze_file(d / rf.SURFACE, freq_hz, still_frames=still), d / rf.PRODUCTS)
    except (PipelineError, SessionsError, ValueError):
        return {}
    return {"analysis": rf.PRODUCTS}


def _from_dots(
    w: SurfaceWriter, rig: Any, reader: RawReader, frames: list[int], fps: float, recon: ReconstructionConfig
) -> None:
    Ps = [rig[0].P, rig[1].P]
    for i in frames:
        uv = reader.dots_of(i).astype(np.float64)  # (2, rows, cols, 2)
        flat = [uv[k].reshape(-1, 2) for k in range(2)]
        X, res = triangulate(Ps, flat)
        bad = ~(res <= recon.max_reprojection_px)
        X[bad] = np.nan
        res = np.where(bad, np.nan, res)
        n_ok = int(np.isfinite(X[:, 2]).sum())
        det = np.array([int(np.isfinite(f[:, 0]).sum()) for f in flat])
        w.append(
            X.reshape(recon.rows, recon.cols, 3),
            res.reshape(recon.rows, recon.cols),
            det,
            n_ok,
            int(bad.sum() - (~np.isfinite(flat[0][:, 0]) | ~np.isfinite(flat[1][:, 0])).sum()),
            time_s=i / fps,
        )


def _task(run_dir: str, force: bool) -> dict[str, Any]:
    import time

    t0 = time.perf_counter()
    skipped = not force and is_current(run_dir)
    products = process_run_dir(run_dir, force=force)
    return {"run_dir": run_dir, "products": products, "seconds": time.perf_counter() - t0, "skipped": skipped}


def reprocess_dirs(
    run_dirs: list[str],
    scheduler: str | None = None,
    workers: int = 2,
    force: bool = False,
    on_progress: Callable[[int, int, dict[str, Any]], None] | None = None,
    connect_timeout_s: float = 10.0,
) -> list[dict[str, Any]]:
    """Process ``run_dirs`` on a Dask cluster (see module docstring); results in completion order."""
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1"
        )
        client = Client(cluster)
    else:
        client = Client(scheduler, timeout=connect_timeout_s)
    out: list[dict[str, Any]] = []
    try:
        futures = [client.submit(_task, d, force, key=f"reprocess-{d}-{force}", pure=False) for d in run_dirs]
        for fut in as_completed(futures):
            res = fut.result()
            out.append(res)
            if on_progress is not None:
                on_progress(len(out), len(futures), res)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return out


STATUS_FILE = "reprocess_status.json"  # progress for the UI (data dir)


def reprocess_session(
    archive: Any,
    session: str,
    scheduler: str | None = None,
    workers: int = 2,
    force: bool = False,
    on_progress: Callable[[int, int, dict[str, Any]], None] | None = None,
    connect_timeout_s: float = 10.0,
) -> list[dict[str, Any]]:
    """Reprocess every recorded run of ``session``; products are written back to the archive index."""
    archive.find_session(session)
    runs = [
        r
        for r, _ in archive.runs(session)
        if r.state in ("complete", "aborted", "interrupted") and (archive.run_dir(r) / rf.RUN_JSON).exists()
    ]
    by_dir = {str(archive.run_dir(r)): r.id for r in runs}
    status = archive.data_dir / STATUS_FILE

    def progress(done: int, total: int, res: dict[str, Any]) -> None:
        rid = by_dir[res["run_dir"]]
        row = archive.get_run(rid)
        archive.update_run(rid, products={**row.products, **res["products"]})
        atomic_write_json(status, {"session": session, "done": done, "total": total, "last_run": rid})
        if on_progress is not None:
            on_progress(done, total, res)

    atomic_write_json(status, {"session": session, "done": 0, "total": len(runs), "last_run": None})
    return reprocess_dirs(list(by_dir), scheduler, workers, force, progress, connect_timeout_s)


def finalize_interrupted(archive: Any, run_ids: list[int]) -> dict[int, str]:
    """Make the products (surface, probes) of runs a dead process left unfinished (:meth:`Archive.recover`), so
    they export without a manual reprocess; returns ``{run id: "finalised" | why not}`` and notes it on the run."""
    out: dict[int, str] = {}
    for rid in run_ids:
        row = archive.get_run(rid)
        d = archive.run_dir(row)
        if not (d / rf.RUN_JSON).exists() or not complete_frames(d):
            out[rid] = "no complete frames to reconstruct"
            continue
        try:
            products = process_run_dir(d, force=True)
        except (OSError, RuntimeError, PipelineError, RecordingError) as exc:  # RuntimeError: netCDF, disk full
            out[rid] = f"products not made at restart: {exc}"
            archive.update_run(rid, reason=f"{row.reason}; {out[rid]}" if row.reason else out[rid])
            continue
        out[rid] = "finalised"
        archive.update_run(
            rid,
            products={**row.products, **products},
            reason=f"{row.reason}; products made at restart" if row.reason else "products made at restart",
        )
    return out
