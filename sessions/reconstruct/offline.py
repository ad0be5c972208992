"""Offline reconstruction of recorded frames into the run NetCDF (see :mod:`tankside.sessions.products.surface_nc`).

Streams: frames are decoded ahead on worker threads, reconstructed pair by pair and written frame by
frame, so memory stays bounded whatever the run's length.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from importlib.metadata import version
from pathlib import Path

import numpy as np
from tankside.pipeline.calibration.formats import calibration_hash, read_calibration
from tankside.pipeline.stereo.reconstruction import ReconstructionConfig, Reconstructor
from tankside.sessions.products.surface_nc import SurfaceWriter
from tankside.sessions.reconstruct.frames import PairReader


@dataclass
class RunSummary:
    """What a reconstruction did: frames, timing, mean counts and where the file went."""

    out: str
    frames: int
    seconds: float
    pairs_per_s: float
    mean_indexed: float
    mean_rejected: float
    grid_partial: bool


def parse_grid(text: str) -> tuple[int, int]:
    """``"27x50"`` → (27, 50) (rows × cols); raises ValueError naming the text."""
    parts = text.lower().replace("×", "x").split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise ValueError(f"grid {text!r} must be ROWSxCOLS, e.g. 27x50")
    return int(parts[0]), int(parts[1])


def _warm_kernels() -> None:
    from tankside.pipeline.stereo.kernels import warm_up

    warm_up((np.uint8,), step_path=False)  # PNG/video frames are 8-bit; anything else loads on its first call


def reconstruct_run(
    left: str | Path,
    right: str | Path,
    calibration: str | Path,
    grid: tuple[int, int],
    out: str | Path,
    fps: float = 100.0,
    config: ReconstructionConfig | None = None,
    pixel_origin: str = "opencv",
    image_height: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> RunSummary:
    """Reconstruct every frame pair of ``left``/``right`` into ``out`` (NetCDF4, atomic)."""
    rig = read_calibration(calibration, pixel_origin=pixel_origin, image_height=image_height)
    rig.require(2, str(calibration))
    rows, cols = grid
    cfg = config or ReconstructionConfig(rows=rows, cols=cols)
    if (cfg.rows, cfg.cols) != (rows, cols):
        cfg = ReconstructionConfig(**{**asdict(cfg), "rows": rows, "cols": cols, "detector": cfg.detector})
    # The compiled kernels' first use costs ~1 s of CPU per process (numba's start): pay it on a thread while the
    # first pairs decode (12 pairs ahead, ~75 MB at 2 × 2048×1536), not before the first pair.
    threading.Thread(target=_warm_kernels, name="warm-kernels", daemon=True).start()
    reader = PairReader(left, right, prefetch=12)
    attrs: dict[str, object] = {
        "tankside_version": version("tankside"),
        "calibration_sha256": calibration_hash(calibration),
        "calibration_file": Path(calibration).name,
        "source_left": str(left),
        "source_right": str(right),
        "pixel_origin": "top-left pixel centre is (0, 0)",
        "detector": str(asdict(cfg.detector)),
        "max_reprojection_px": cfg.max_reprojection_px,
    }
    t0 = time.perf_counter()
    indexed, rejected = [], []
    writer = SurfaceWriter(out, rows, cols, fps, attrs)
    try:
        with Reconstructor(rig, cfg) as rec:
            for i, a, b in reader:
                res = rec.process([a, b])
                writer.append(res.xyz, res.residual_px, res.n_detected, res.n_indexed, res.n_rejected)
                indexed.append(res.n_indexed)
                rejected.append(res.n_rejected)
                if progress is not None:
                    progress(i + 1, len(reader))
            assert rec.model is not None
            writer.ds.grid_model_H = rec.model.H.ravel()
            writer.ds.grid_spacing_mm = rec.model.spacing_mm
            writer.ds.grid_partial = int(rec.model.partial)
            partial = rec.model.partial
        path = writer.close()
    except BaseException:
        writer.abort()
        raise
    dt = time.perf_counter() - t0
    return RunSummary(
        out=str(path),
        frames=len(indexed),
        seconds=dt,
        pairs_per_s=len(indexed) / dt if dt > 0 else float("inf"),
        mean_indexed=float(np.mean(indexed)),
        mean_rejected=float(np.mean(rejected)),
        grid_partial=partial,
    )
