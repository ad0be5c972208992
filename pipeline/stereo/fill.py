"""Missing-dot filling for display (thesis §2.4.2, eq. 2.37).

A node that was not measured takes the mean of its measured 4-neighbours, (x, y, z)_{r,c} = (1/n) Σ over
the n measured neighbours.  Holes wider than one node are filled from their rim inwards, one ring per
pass.  The result always comes with a mask of what was *filled*, so nothing interpolated can be passed
off as measured; raw exports use the measured points only.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.types import Array


def fill_missing(
    values: Array, points: bool = False, min_neighbours: int = 2, passes: int = 1
) -> tuple[Array, NDArray[np.bool_]]:
    """Fill NaN nodes of ``values`` from their measured 4-neighbours.

    Args:
        values: (..., rows, cols) scalar field, or with ``points`` (..., rows, cols, k) points whose last
            axis holds components (x, y, z); NaN where not measured.
        points: the last axis holds components (a node is missing when its first component is NaN).
        min_neighbours: a node is filled only when at least this many neighbours are known.
        passes: rings of a hole filled (1 = only nodes touching measured ones).
    Returns:
        (filled values, filled mask) — the mask is True where a value was filled, not measured.
    """
    v = np.array(values, dtype=np.float64, copy=True)
    field = v if not points else v[..., 0]
    filled = np.zeros(field.shape, dtype=bool)
    for _ in range(passes):
        known = np.isfinite(field)
        total = np.zeros_like(v)
        count = np.zeros(field.shape, dtype=np.int64)
        for axis, shift in ((-2, 1), (-2, -1), (-1, 1), (-1, -1)):
            ax = axis - 1 if points else axis
            rolled = np.roll(v, shift, axis=ax)
            k = np.roll(known, shift, axis=axis)
            # no wrap-around at the grid edges
            edge: list[slice | int] = [slice(None)] * known.ndim
            edge[axis] = 0 if shift == 1 else -1
            k[tuple(edge)] = False
            kk = k[..., None] if points else k
            total += np.where(kk, rolled, 0.0)
            count += k
        target = ~known & (count >= min_neighbours)
        if not target.any():
            break
        mean = total / np.maximum(count, 1)[..., None] if points else total / np.maximum(count, 1)
        tt = target[..., None] if points else target
        v = np.where(tt, mean, v)
        filled |= target
        field = v if not points else v[..., 0]
    return v, filled
