"""Score a reconstruction against the virtual flume's ground truth."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.types import Array


@dataclass
class Accuracy:
    """Accuracy figures over a set of frames.

    z_rmse_mm, xy_rmse_mm: RMS error of correctly indexed measured points;
    coverage: correctly indexed measured points / nodes visible in both cameras; wrong_index: measured
    points further than half a grid spacing from their own node's true position (an index error);
    spurious: measured points at nodes not in view of both cameras (off the image, or a dark node of the
    pattern); max_abs_z_mm: the worst Z error among correctly indexed points.
    """

    z_rmse_mm: float
    xy_rmse_mm: float
    max_abs_z_mm: float
    coverage: float
    wrong_index: int
    spurious: int
    measured: int
    visible: int


def score(
    measured: Sequence[Array],
    truth: Sequence[Array],
    visible: Sequence[NDArray[np.bool_]],
    spacing_mm: float,
    in_view: Sequence[NDArray[np.bool_]] | None = None,
) -> Accuracy:
    """measured and truth: per frame (rows, cols, 3) mm; visible: per frame (rows, cols) seen clearly by both
    cameras (the coverage denominator); in_view: per frame (rows, cols) projected into both images at all
    (a measurement elsewhere is spurious; default = visible)."""
    ez, exy = [], []
    wrong = spurious = n_meas = n_vis = n_ok = 0
    views = visible if in_view is None else in_view
    for m, t, v, iv in zip(measured, truth, visible, views, strict=True):
        has = np.all(np.isfinite(m), axis=-1)
        n_meas += int(has.sum())
        n_vis += int(v.sum())
        spurious += int((has & ~iv).sum())
        e = m - t
        dist = np.linalg.norm(e[..., :2], axis=-1)
        bad = has & (dist > 0.5 * spacing_mm)
        wrong += int(bad.sum())
        good = has & ~bad
        n_ok += int((good & v).sum())
        ez.append(e[good][:, 2])
        exy.append(dist[good])
    z = np.concatenate(ez) if ez else np.zeros(0)
    xy = np.concatenate(exy) if exy else np.zeros(0)
    return Accuracy(
        z_rmse_mm=float(np.sqrt(np.mean(z**2))) if len(z) else float("nan"),
        xy_rmse_mm=float(np.sqrt(np.mean(xy**2))) if len(xy) else float("nan"),
        max_abs_z_mm=float(np.abs(z).max()) if len(z) else float("nan"),
        coverage=n_ok / n_vis if n_vis else float("nan"),
        wrong_index=wrong,
        spurious=spurious,
        measured=n_meas,
        visible=n_vis,
    )
