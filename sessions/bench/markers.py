"""``tankside bench markers``: marker-tracking speed and accuracy on the virtual flume's full rig.

The float of :class:`tankside.pipeline.flume.body.PitchingBody` (four sticker markers, free decay from 8°) is
rendered on the default 2 × 2048×1536 rig, kept in memory, and tracked; the first pair (full-frame search and
epipolar matching) is timed apart from the steady state (windowed measurement per marker).  Accuracy: 3D
error of every marker against the rendered truth (one identity for the whole run, so a swap shows), and the
rigid-body pitch against the true pitch relative to the first frame.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from tankside.pipeline.flume.body import PitchingBody
from tankside.pipeline.flume.render import FlumeRenderer, Optics
from tankside.pipeline.flume.scene import FlumeScene
from tankside.pipeline.wec.markers import MarkerTracker
from tankside.pipeline.wec.rigid_body import rigid_body_poses


def run_marker_benchmark(pairs: int = 100, fps: float = 100.0, seed: int = 1) -> dict[str, Any]:
    body = PitchingBody(release_s=0.0)
    r = FlumeRenderer(scene=FlumeScene(), optics=Optics(spot_mm=1.0), seed=seed)
    t = np.arange(pairs) / fps
    truth = np.array([body.markers(float(ti)) for ti in t])
    t0 = time.perf_counter()
    frames = [r.render_points(p[None]).images for p in truth]
    render_s = time.perf_counter() - t0
    tracker = MarkerTracker(r.rig, n_markers=len(body.markers_mm))
    xyz = []
    t0, c0 = time.perf_counter(), time.process_time()
    xyz.append(tracker.process(frames[0][0], frames[0][1])[0])
    first_s = time.perf_counter() - t0
    t1, c1 = time.perf_counter(), time.process_time()
    for a, b in frames[1:]:
        xyz.append(tracker.process(a, b)[0])
    steady_s, steady_cpu = time.perf_counter() - t1, time.process_time() - c1
    X = np.array(xyz)
    order = np.linalg.norm(X[0][:, None] - truth[0][None], axis=2).argmin(axis=1)
    err = np.linalg.norm(X - truth[:, order], axis=2)
    swaps = int(np.sum(np.linalg.norm(X[:, :, None] - truth[:, None], axis=3).argmin(axis=2) != order[None]))
    pitch = np.degrees(rigid_body_poses(X).angles[:, 1])
    pitch_true = np.degrees(body.pitch_rad(t) - body.pitch_rad(t[0]))
    w, h = r.rig.cameras[0].image_size or (0, 0)
    return {
        "pairs": pairs,
        "image_size": [w, h],
        "markers": len(order),
        "render_s_per_pair": render_s / pairs,
        "first_pair_ms": first_s * 1000,
        "pairs_per_s": (pairs - 1) / steady_s,
        "cpu_ms_per_pair": steady_cpu / (pairs - 1) * 1000,
        "total_cpu_s": time.process_time() - c0,
        "measured_percent": float(np.isfinite(X).all(axis=2).mean() * 100),
        "rmse_mm": float(np.sqrt(np.nanmean(err**2))),
        "max_error_mm": float(np.nanmax(err)),
        "swaps": swaps,
        "pitch_rmse_deg": float(np.sqrt(np.nanmean((pitch - pitch_true) ** 2))),
    }
