"""Calibration targets as control-point sources: two-level dot plates (thesis §2.5.1, a LaVision-style
plate with a 2 mm step) and their detection in an image.

Plate frame (right-handed): origin at dot (row 0, col 0), X along the columns, Y along the rows, Z up
towards the cameras; even rows lie at Z = 0, odd rows at Z = −``step_mm`` (the lower level).  Seen from the
cameras, the plate must appear with col 0 at the left of the image and row 0 at the bottom (its +Y up the
image) — the same in both cameras — so that rows and columns, and so the levels, are not confused;
rows ≠ cols settles the 90° ambiguity.
"""

from __future__ import annotations

import numpy as np
from tankside.pipeline.stereo.detection import DetectorConfig, detect_dots
from tankside.pipeline.stereo.grid import assign_nodes, fit_grid
from tankside.pipeline.types import Array

from ..errors import CalibrationError, GridError
from ..types import Image


def two_level_plate(rows: int, cols: int, pitch_mm: float, step_mm: float = 2.0) -> Array:
    """Control points (rows, cols, 3) mm of a two-level plate: odd rows ``step_mm`` below even rows."""
    if rows < 2 or cols < 2 or pitch_mm <= 0:
        raise CalibrationError(f"plate {rows}x{cols} with pitch {pitch_mm} mm: need ≥ 2x2 dots and pitch > 0 mm")
    if step_mm == 0:
        raise CalibrationError("a plate with step 0 mm is coplanar: DLT needs two levels")
    r, c = np.mgrid[0:rows, 0:cols].astype(np.float64)
    z = np.where(r % 2 == 1, -step_mm, 0.0)
    return np.stack([c * pitch_mm, r * pitch_mm, z], axis=-1)


def detect_plate(image: Image, rows: int, cols: int, cfg: DetectorConfig = DetectorConfig()) -> Array:
    """Pixel positions (rows, cols, 2) of a plate's dots in one image (NaN where not found).

    Dots are indexed in image space: the lattice fit of :mod:`tankside.pipeline.stereo.grid` on pixel coordinates
    (a plate is planar enough that the 2 mm step shifts dots by a small fraction of the pitch).
    """
    m = detect_dots(image, cfg)
    uv = m.uv[m.ok]
    # Image v runs down: flip it so that the grid's +Y (rows) runs up the image like the plate's.
    flipped = np.column_stack([uv[:, 0], -uv[:, 1]])
    try:
        model = fit_grid(flipped, rows, cols)
    except GridError as e:
        raise CalibrationError(f"plate {rows}x{cols} not found in the image: {e}") from e
    row, col, _ = assign_nodes(model, flipped)
    out = np.full((rows, cols, 2), np.nan)
    hit = row >= 0
    out[row[hit], col[hit]] = uv[hit]
    return out
