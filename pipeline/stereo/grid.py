"""Give every detected dot the (row, col) of the projected grid (thesis §2.6, made rotation- and
perspective-proof).

Dots are first back-projected with the camera calibration onto the still-water plane Z = z0, where the
grid is the projector's image of a regular lattice: a plane homography H maps lattice coordinates
(col, row) to world (X, Y) mm whatever the cameras' roll, tilt or perspective.  :func:`fit_grid` finds
H from one frame: local lattice vectors from nearest neighbours, then a homography grown outwards from
the central dot.  :func:`assign_nodes` then indexes any frame of either camera by rounding H⁻¹(X, Y).

How origin and orientation are fixed: columns run along the lattice axis closer to world +X (along the
flume, away from the wavemaker), rows along the other axis, oriented towards +Y; node (0, 0) is the
corner at smallest X and Y.  Which lattice axis holds the rows is settled by the grid's dimensions:
ROWS ≠ COLS (the thesis uses odd × even, 27 × 50) so the visible extent tells rows from columns.  The
whole grid must be seen (by either camera) in the frame the model is fitted on, unless
``allow_partial`` — then (0, 0) is the smallest visible corner and the attribute says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.errors import GridError
from tankside.pipeline.types import Array

IntArray = NDArray[np.int64]


@dataclass
class GridModel:
    """Lattice → plane homography of the projected grid.

    Attributes:
        H: (3, 3) maps homogeneous (col, row, 1) to world plane (X, Y, 1) in mm.
        rows, cols: grid dimensions.
        spacing_mm: median distance between neighbouring nodes on the plane.
        partial: True when the fitted frame did not show the whole grid.
    """

    H: Array
    rows: int
    cols: int
    spacing_mm: float
    partial: bool = False

    def node_xy(self) -> Array:
        """Plane positions (rows, cols, 2) mm of every node."""
        r, c = np.mgrid[0 : self.rows, 0 : self.cols]
        lat = np.column_stack([c.ravel(), r.ravel()]).astype(np.float64)
        return _apply_h(self.H, lat).reshape(self.rows, self.cols, 2)

    def lattice(self, xy: Array) -> Array:
        """Continuous lattice coordinates (N, 2) = (col, row) of plane points xy (N, 2) mm."""
        return _apply_h(np.asarray(np.linalg.inv(self.H), dtype=np.float64), xy)


def _apply_h(H: Array, pts: Array) -> Array:
    p = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
    h = p @ H[:, :2].T + H[:, 2]
    return np.asarray(h[:, :2] / h[:, 2:3], dtype=np.float64)


def nearest_neighbours(xy: Array, k: int) -> tuple[Array, IntArray]:
    """Distances (N, k) and indices (N, k) of each point's k nearest points (itself first), nearest first —
    what ``scipy.spatial.cKDTree(xy).query(xy, k)`` returns, by brute force in blocks for the frame's ~10³
    dots (keeps scipy.spatial, ~0.5 s of import, out of the reconstruction's start-up); a tree beyond 5000."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    n = len(xy)
    if n > 5000:
        from scipy.spatial import cKDTree

        d, i = cKDTree(xy).query(xy, k=k)
        return np.asarray(d, dtype=np.float64), np.asarray(i, dtype=np.int64)
    k_eff = min(k, n)
    dist = np.full((n, k), np.inf)
    idx = np.full((n, k), n, dtype=np.int64)  # cKDTree's "missing neighbour" index
    for a in range(0, n, 512):
        blk = xy[a : a + 512]
        d2 = (blk[:, None, 0] - xy[None, :, 0]) ** 2 + (blk[:, None, 1] - xy[None, :, 1]) ** 2
        part = np.argpartition(d2, k_eff - 1, axis=1)[:, :k_eff] if k_eff < n else np.tile(np.arange(n), (len(blk), 1))
        pd = np.take_along_axis(d2, part, axis=1)
        order = np.lexsort((part, pd), axis=1)
        idx[a : a + 512, :k_eff] = np.take_along_axis(part, order, axis=1)
        dist[a : a + 512, :k_eff] = np.sqrt(np.take_along_axis(pd, order, axis=1))
    return dist, idx


def _lattice_vectors(xy: Array) -> tuple[Array, Array, float]:
    """Two lattice basis vectors (2,) each and the spacing from nearest-neighbour offsets."""
    d, idx = nearest_neighbours(xy, 5)
    spacing = float(np.median(d[:, 1]))
    vec = (xy[idx[:, 1:]] - xy[:, None, :]).reshape(-1, 2)
    length = np.linalg.norm(vec, axis=1)
    vec = vec[(length > 0.7 * spacing) & (length < 1.3 * spacing)]
    if len(vec) < 8:
        raise GridError(f"too few regular neighbours ({len(vec)}) to find the grid's lattice")
    ang = np.arctan2(vec[:, 1], vec[:, 0])
    theta0 = np.angle(np.mean(np.exp(4j * ang))) / 4  # orientation modulo 90°
    basis = []
    for base in (theta0, theta0 + np.pi / 2):
        dang = np.angle(np.exp(1j * (ang - base)))
        same = np.abs(dang) < np.deg2rad(20)
        opp = np.abs(np.abs(dang) - np.pi) < np.deg2rad(20)
        v = np.concatenate([vec[same], -vec[opp]])
        if len(v) < 4:
            raise GridError("grid lattice is not two-dimensional (dots on a line?)")
        basis.append(np.median(v, axis=0))
    return basis[0], basis[1], spacing


def fit_grid(xy: Array, rows: int, cols: int, allow_partial: bool = False, extra: Array | None = None) -> GridModel:
    """Fit the grid model to plane points xy (N, 2) mm of one frame.

    ``extra``: plane points of another camera of the same frame, used only to decide the grid's extent
    (a dot seen by either camera counts).  Raises :class:`GridError` when the lattice is not found or the
    extent does not match ``rows`` × ``cols``.
    """
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if rows < 2 or cols < 2 or rows == cols:
        raise GridError(f"grid {rows}x{cols} (rows x cols) must be at least 2x2 and not square (rows != cols)")
    if len(xy) < 12:
        raise GridError(f"only {len(xy)} dots found, need at least 12 to find a {rows}x{cols} grid")
    a, b, spacing = _lattice_vectors(xy)
    # Columns along the axis closer to +X, oriented to +X; rows towards +Y.
    if abs(b[0]) > abs(a[0]):
        a, b = b, a
    a = a if a[0] >= 0 else -a
    b = b if b[1] >= 0 else -b
    seed = xy[np.argmin(np.linalg.norm(xy - np.median(xy, axis=0), axis=1))]
    A = np.column_stack([a, b])
    lat = np.linalg.solve(A, (xy - seed).T).T
    H = np.array([[a[0], b[0], seed[0]], [a[1], b[1], seed[1]], [0, 0, 1.0]])
    radius = 3.0
    reach = 1.5 * max(rows, cols)
    while True:
        ij = np.rint(lat)
        close = np.max(np.abs(lat - ij), axis=1) < 0.3
        sel = close & (np.max(np.abs(ij), axis=1) <= radius)
        if sel.sum() >= 8:
            Hn, _ = cv2.findHomography(ij[sel], xy[sel], 0)
            if Hn is not None:
                H = Hn
        lat = _apply_h(np.linalg.inv(H), xy)
        if radius >= reach:
            break
        radius = min(radius * 1.6, reach)
    model = GridModel(H=H, rows=rows, cols=cols, spacing_mm=spacing)
    pts = _lattice_members(model, xy, extra)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    ext_c, ext_r = (hi - lo + 1).astype(int)
    fits = ext_c <= cols and ext_r <= rows
    fits_swapped = ext_c <= rows and ext_r <= cols
    if fits_swapped and not fits:
        # The lattice axis closer to X holds the rows: swap the lattice axes.
        model.H = H @ np.array([[0, 1.0, 0], [1.0, 0, 0], [0, 0, 1.0]])
    return _anchor(model, xy, extra, allow_partial)


def _anchor(model: GridModel, xy: Array, extra: Array | None, allow_partial: bool) -> GridModel:
    """Shift and orient the lattice so node (0, 0) is the (−X, −Y) corner; check the extent."""
    H = model.H
    # Orientation: +col towards +X, +row towards +Y (flip an axis whose direction points backwards).
    c0 = _apply_h(H, np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]))
    flip = np.diag([1.0 if c0[1, 0] >= c0[0, 0] else -1.0, 1.0 if c0[2, 1] >= c0[0, 1] else -1.0, 1.0])
    H = H @ flip
    model = GridModel(H=H, rows=model.rows, cols=model.cols, spacing_mm=model.spacing_mm)
    pts = _lattice_members(model, xy, extra)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    ext_c, ext_r = (hi - lo + 1).astype(int)
    T = np.array([[1.0, 0, lo[0]], [0, 1.0, lo[1]], [0, 0, 1.0]])
    H = H @ T
    if ext_c > model.cols or ext_r > model.rows:
        raise GridError(
            f"dots span {ext_r}x{ext_c} grid nodes (rows x cols), more than the expected "
            f"{model.rows}x{model.cols}: wrong --grid, or spurious dots outside the pattern"
        )
    partial = (ext_c, ext_r) != (model.cols, model.rows)
    if partial and not allow_partial:
        raise GridError(
            f"grid not seen whole: dots span {ext_r}x{ext_c} of {model.rows}x{model.cols} nodes (rows x cols); "
            "the first frame must show every row and column in at least one camera (or allow a partial grid)"
        )
    return GridModel(H=H, rows=model.rows, cols=model.cols, spacing_mm=model.spacing_mm, partial=partial)


def _lattice_members(model: GridModel, xy: Array, extra: Array | None) -> IntArray:
    """Lattice nodes (M, 2) = (col, row) occupied by dots that belong to the grid: within 0.15 spacing of
    a node and with at least two occupied 4-neighbours, so isolated specks off the pattern cannot widen it."""
    sets = [xy] if extra is None or not len(extra) else [xy, np.asarray(extra, dtype=np.float64).reshape(-1, 2)]
    nodes = []
    for pts in sets:
        ij, ok = _round(model, pts, tol=0.15)
        nodes.append(ij[ok])
    ij = np.unique(np.concatenate(nodes), axis=0)
    if len(ij) == 0:
        raise GridError("no dot fits a regular grid")
    occupied = {(int(a), int(b)) for a, b in ij}
    keep = [
        sum((a + da, b + db) in occupied for da, db in ((1, 0), (-1, 0), (0, 1), (0, -1))) >= 2 for a, b in occupied
    ]
    members = np.array([n for n, k in zip(occupied, keep, strict=True) if k], dtype=np.int64).reshape(-1, 2)
    if len(members) == 0:
        raise GridError("no dot has grid neighbours: the dots do not form a regular grid")
    return members


def _round(model: GridModel, xy: Array, tol: float = 0.3) -> tuple[IntArray, NDArray[np.bool_]]:
    lat = model.lattice(xy)
    ij = np.rint(lat)
    ok = np.all(np.isfinite(lat), axis=1) & (np.max(np.abs(lat - ij), axis=1) < tol)
    return np.where(np.isfinite(ij), ij, -1).astype(np.int64), ok


def assign_nodes(model: GridModel, xy: Array, tol: float = 0.3) -> tuple[IntArray, IntArray, Array]:
    """Index plane points xy (N, 2) mm: returns row (N,), col (N,) (−1 = not a node) and the distance
    to the node in lattice units (N,).  A point further than ``tol`` from any node, outside the grid, or
    competing with a closer point for the same node is given −1."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    lat = model.lattice(xy)
    ij = np.rint(lat)
    dist = np.linalg.norm(lat - ij, axis=1)
    ok = np.isfinite(dist) & (dist < tol)
    ok &= (ij[:, 0] >= 0) & (ij[:, 0] < model.cols) & (ij[:, 1] >= 0) & (ij[:, 1] < model.rows)
    col = np.where(ok, ij[:, 0], -1).astype(np.int64)
    row = np.where(ok, ij[:, 1], -1).astype(np.int64)
    flat = np.where(ok, row * model.cols + col, -1)
    # One point per node: keep the closest.
    order = np.lexsort((dist, flat))
    f_sorted = flat[order]
    dup = np.zeros(len(flat), dtype=bool)
    dup[order[1:]] = (f_sorted[1:] == f_sorted[:-1]) & (f_sorted[1:] >= 0)
    row[dup] = -1
    col[dup] = -1
    return row, col, dist
