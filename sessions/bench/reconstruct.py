"""``tankside bench reconstruct``: speed and accuracy of the reconstruction on the virtual flume.

Renders frame pairs at 2048×1536 with a 27 × 50 grid (the thesis' camera and pattern) of the default
regular wave (1.5 mm, 2 Hz, 50 mm depth, noise σ = 2 DN, cameras ≈ 2 m away), keeps them in memory and
times the full reconstruction (detect both → index → triangulate) pair by pair.  In the same run it
times a baseline built on OpenCV's ``HoughCircles`` (the thesis' circular Hough method) feeding the same
indexing and triangulation, and (optionally) the PNG path: decode-only against ``reconstruct``.

CPU figures are process CPU time (every thread, ``time.process_time``) over the steady-state pairs, so they
count what the two cameras' worker threads spend too; on a shared machine they are steadier than wall time.
The compiled kernels are loaded before the clock starts (``kernel_load_cpu_s``, once per process).
The live budget (``live_fps``) hands the in-memory pairs to the reconstruction at a camera's pace, as a dots-mode
recording does, and reports the cores the reconstruction keeps busy at that rate and the frames it dropped.
"""

from __future__ import annotations

import os
import queue
import resource
import tempfile
import threading
import time
from dataclasses import asdict, replace
from pathlib import Path

import cv2
import numpy as np
from tankside.pipeline.calibration.formats import write_json
from tankside.pipeline.flume.evaluate import score
from tankside.pipeline.flume.render import FlumeRenderer, Frame
from tankside.pipeline.flume.scene import FlumeScene
from tankside.pipeline.stereo.grid import assign_nodes
from tankside.pipeline.stereo.hough import hough_dots
from tankside.pipeline.stereo.kernels import warm_up
from tankside.pipeline.stereo.reconstruction import ReconstructionConfig, Reconstructor
from tankside.pipeline.stereo.triangulation import triangulate
from tankside.sessions.reconstruct.frames import PairReader
from tankside.sessions.reconstruct.offline import reconstruct_run


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _hough_pair(rec: Reconstructor, images: list[np.ndarray]) -> np.ndarray:
    """Baseline: HoughCircles in both frames → same grid indexing → same triangulation; (rows, cols, 3)."""
    assert rec.model is not None
    cfg = rec.cfg
    n = cfg.rows * cfg.cols
    node_uv = []
    for k in range(2):
        ideal = rec.rig[k].undistort_pixels(hough_dots(images[k]))  # (identity without lens distortion)
        out = np.full((n, 2), np.nan)
        row, col, _ = assign_nodes(
            rec.model, rec.rig[k].pixels_to_plane(ideal, cfg.z0_mm, undistort=False), cfg.index_tolerance
        )
        hit = row >= 0
        out[row[hit] * cfg.cols + col[hit]] = ideal[hit]
        node_uv.append(out)
    both = np.isfinite(node_uv[0][:, 0]) & np.isfinite(node_uv[1][:, 0])
    X, res = triangulate([rec.rig[0].P, rec.rig[1].P], [u[both] for u in node_uv])
    xyz = np.full((n, 3), np.nan)
    keep = res <= cfg.max_reprojection_px  # the same residual gate as Tankside's own path
    xyz[np.flatnonzero(both)[keep]] = X[keep]
    return xyz.reshape(cfg.rows, cfg.cols, 3)


def live_budget(
    rec: Reconstructor, frames: list[Frame], fps: float, seconds: float, ring: int = 8
) -> dict[str, float | int]:
    """Pace ``frames`` at ``fps`` into ``rec`` for ``seconds`` (a camera thread, a ring of ``ring`` pairs, one
    reconstruction thread writing the dots, as a dots-mode recording); returns cores used, drops and lag.

    The pairs are played backwards from the last one ``rec`` saw, then forwards, so the dots move continuously.
    """
    order = list(range(len(frames) - 1, -1, -1)) + list(range(1, len(frames) - 1))
    n = max(round(fps * seconds), 1)
    q: queue.Queue[tuple[int, float] | None] = queue.Queue(maxsize=ring)
    dropped = 0
    lag = [0.0]
    done = [0]
    dots = np.empty((2, rec.cfg.rows, rec.cfg.cols, 2))

    def consume() -> None:
        while (item := q.get()) is not None:
            i, due = item
            res = rec.process(frames[order[i % len(order)]].images)
            dots[:] = res.uv  # the dots store's copy
            lag[0] = max(lag[0], time.perf_counter() - due)
            done[0] += 1

    worker = threading.Thread(target=consume, name="live-reconstruction")
    worker.start()
    c0, t0 = time.process_time(), time.perf_counter()
    for i in range(n):
        due = t0 + i / fps
        delay = due - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        try:
            q.put_nowait((i, due))
        except queue.Full:
            dropped += 1
    q.put(None)
    worker.join()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {
        "live_fps": fps,
        "live_pairs": n,
        "live_dropped": dropped,
        "live_reconstructed": done[0],
        "live_wall_s": wall,
        "live_cores": cpu / wall,
        "live_cpu_ms_per_pair": 1000 * cpu / max(done[0], 1),  # per pair reconstructed (drops cost nothing)
        "live_max_lag_ms": 1000 * lag[0],
    }


def run_benchmark(
    pairs: int = 100,
    baseline_pairs: int = 20,
    png_pairs: int = 0,
    seed: int = 0,
    live_fps: float = 0.0,
    live_s: float = 10.0,
    distortion: tuple[float, ...] | None = None,
) -> dict[str, object]:
    """Run the benchmark; returns the figures as a dict (see the module docstring).  ``distortion``: OpenCV lens
    coefficients (k1, k2, p1, p2[, k3, ...]) given to both cameras (a calibrated rig's case), None for ideal lenses."""
    rss0 = _peak_rss_mb()
    load_before = os.getloadavg()
    scene = FlumeScene()
    if distortion is not None:
        scene = replace(scene, cameras=[replace(c, dist=tuple(distortion)) for c in scene.cameras])
    renderer = FlumeRenderer(scene=scene, seed=seed)
    t = time.perf_counter()
    frames = renderer.frames(pairs, fps=100.0)
    render_s = time.perf_counter() - t
    frames_mb = sum(img.nbytes for f in frames for img in f.images) / 2**20
    cfg = ReconstructionConfig()
    stage = {"detect": 0.0, "index": 0.0, "triangulate": 0.0}
    results = []
    # Load the compiled kernels of this image type first (numba's start and its on-disk cache, ≈ 1 s of CPU once per
    # process, as `reconstruct` does on a thread while its first frames decode): without it the first tracked pair
    # pays ≈ 28 ms loading the tracking kernels inside the steady-state figures (+0.7 ms a pair over 40 pairs).
    ck = time.process_time()
    warm_up((frames[0].images[0].dtype.type,), step_path=False)
    kernel_load_cpu_s = time.process_time() - ck
    with Reconstructor(renderer.rig, cfg) as rec:
        t0 = time.perf_counter()
        first = rec.process(frames[0].images)
        t1 = time.perf_counter()
        c1 = time.process_time()
        results.append(first.xyz)
        for f in frames[1:]:
            r = rec.process(f.images)
            results.append(r.xyz)
            for k in stage:
                stage[k] += r.timings[k]
        t2 = time.perf_counter()
        cpu_s = time.process_time() - c1
        steady = max(pairs - 1, 1)
        truth = [f.points for f in frames]
        visible = [f.visible[0] & f.visible[1] for f in frames]
        assert rec.model is not None
        views = [f.in_view[0] & f.in_view[1] for f in frames if f.in_view is not None]
        acc = score(results, truth, visible, rec.model.spacing_mm, views)
        nb = min(baseline_pairs, pairs)
        tb = time.perf_counter()
        cb = time.process_time()
        base = [_hough_pair(rec, frames[i].images) for i in range(nb)]
        base_s = time.perf_counter() - tb
        base_cpu_s = time.process_time() - cb
        live = live_budget(rec, frames, live_fps, live_s) if live_fps > 0 else {}
        base_acc = score(base, truth[:nb], visible[:nb], rec.model.spacing_mm, views[:nb])
    out: dict[str, object] = {
        "pairs": pairs,
        "image_size": list(renderer.rig[0].image_size or (0, 0)),
        "grid": f"{cfg.rows}x{cfg.cols}",
        "pairs_per_s": steady / (t2 - t1) if pairs > 1 else 1 / (t1 - t0),
        "pairs_per_s_including_first": pairs / (t2 - t0),
        "cpu_ms_per_pair": 1000 * cpu_s / steady,
        "threads": cfg.threads,
        "distortion": None if distortion is None else list(distortion),
        "first_pair_s": t1 - t0,
        "kernel_load_cpu_s": kernel_load_cpu_s,
        "stage_ms": {k: 1000 * v / steady for k, v in stage.items()},
        "z_rmse_mm": acc.z_rmse_mm,
        "xy_rmse_mm": acc.xy_rmse_mm,
        "max_abs_z_mm": acc.max_abs_z_mm,
        "coverage": acc.coverage,
        "wrong_index": acc.wrong_index,
        "spurious": acc.spurious,
        "baseline_pairs": nb,
        "baseline_pairs_per_s": nb / base_s,
        "baseline_cpu_ms_per_pair": 1000 * base_cpu_s / nb,
        "speedup_over_baseline": (steady / (t2 - t1)) / (nb / base_s),
        "baseline_z_rmse_mm": base_acc.z_rmse_mm,
        "baseline_xy_rmse_mm": base_acc.xy_rmse_mm,
        "baseline_coverage": base_acc.coverage,
        "baseline_wrong_index": base_acc.wrong_index,
        "render_s": render_s,
        "frames_in_memory_mb": frames_mb,
        "peak_rss_mb": _peak_rss_mb(),
        "rss_before_mb": rss0,
        "surface": renderer.surface.describe(),
        "optics": asdict(renderer.optics),
        "load_avg_before": [round(v, 2) for v in load_before],
        "load_avg_after": [round(v, 2) for v in os.getloadavg()],
        "cpus": os.cpu_count(),
        **live,
    }
    if png_pairs > 0:
        out.update(_png_benchmark(renderer, frames[:png_pairs]))
    return out


def _png_benchmark(renderer: FlumeRenderer, frames: list[Frame]) -> dict[str, object]:
    """Decode-only against the ``reconstruct`` path on the same PNG files (same reader, same threads)."""
    with tempfile.TemporaryDirectory(prefix="tankside-bench-") as tmp:
        root = Path(tmp)
        for side in ("left", "right"):
            (root / side).mkdir()
        for i, f in enumerate(frames):
            cv2.imwrite(str(root / "left" / f"{i:05d}.png"), f.images[0])
            cv2.imwrite(str(root / "right" / f"{i:05d}.png"), f.images[1])
        write_json(renderer.rig, root / "cal.json")
        t = time.perf_counter()
        for _ in PairReader(root / "left", root / "right"):
            pass
        decode_s = time.perf_counter() - t
        t = time.perf_counter()
        reconstruct_run(root / "left", root / "right", root / "cal.json", (27, 50), root / "run.nc")
        recon_s = time.perf_counter() - t
    return {
        "png_pairs": len(frames),
        "png_decode_s": decode_s,
        "png_reconstruct_s": recon_s,
        "png_reconstruct_over_decode": recon_s / decode_s,
    }
