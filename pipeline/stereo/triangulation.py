"""Triangulation of matched image points from two or more calibrated cameras (thesis §2.1, eq. 2.1–2.7).

Linear least squares on the DLT equations (u p₃ − p₁) X = 0, (v p₃ − p₂) X = 0 of every camera, then
optional Gauss–Newton refinement of the reprojection error.  All points are solved at once (batched).
Inputs are *ideal* pixels (undistorted, see :meth:`Camera.undistort_pixels`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from tankside.pipeline.errors import TriangulationError
from tankside.pipeline.types import Array


def triangulate(
    Ps: Sequence[Array], uvs: Sequence[Array], refine: bool = True, iterations: int = 1
) -> tuple[Array, Array]:
    """Triangulate N points seen by k ≥ 2 cameras.

    Args:
        Ps: k projection matrices (3, 4), world mm → ideal pixels.
        uvs: k arrays (N, 2) of ideal pixels; NaN rows mean "not seen by this camera".
        refine: Gauss–Newton refinement of the reprojection error after the linear solution.
    Returns:
        X (N, 3) world mm (NaN where fewer than two cameras saw the point) and the RMS reprojection
        residual (N,) px over the cameras that saw it.
    """
    k = len(Ps)
    if k < 2 or len(uvs) != k:
        raise TriangulationError(f"need ≥ 2 cameras with one point array each, got {k} and {len(uvs)}")
    P = np.stack([np.asarray(p, dtype=np.float64) for p in Ps])  # (k, 3, 4)
    if P.shape[1:] != (3, 4):
        raise TriangulationError(f"projection matrices must be (3, 4), got {P.shape[1:]}")
    if k == 2 and not refine:
        U0, U1 = (np.ascontiguousarray(np.asarray(u, dtype=np.float64).reshape(-1, 2)) for u in uvs)
        if len(U0) == len(U1) and np.isfinite(U0).all() and np.isfinite(U1).all():
            from tankside.pipeline.stereo.kernels import (
                triangulate2,  # compiled: one pass per point, the same equations
            )

            X, res = triangulate2(np.ascontiguousarray(P[0]), np.ascontiguousarray(P[1]), U0, U1)
            return np.asarray(X), np.asarray(res)
    return _triangulate_numpy(P, uvs, refine, iterations)


def _triangulate_numpy(P: Array, uvs: Sequence[Array], refine: bool, iterations: int) -> tuple[Array, Array]:
    """The batched numpy form of :func:`triangulate` (any camera count, missing views, refinement)."""
    k = P.shape[0]
    U = np.stack([np.asarray(u, dtype=np.float64).reshape(-1, 2) for u in uvs], axis=1)  # (N, k, 2)
    n = U.shape[0]
    seen = np.all(np.isfinite(U), axis=2)  # (N, k)
    Uz = np.where(seen[..., None], U, 0.0)
    w = seen.astype(np.float64)
    # Rows (N, k, 2, 4): u p3 − p1, v p3 − p2 — normalised by the depth scale to balance cameras.
    A = Uz[..., None] * P[None, :, 2:3, :] - P[None, :, 0:2, :]
    A *= w[..., None, None]
    A = A.reshape(n, 2 * k, 4)
    M = A[..., :3]
    b = -A[..., 3]
    Mt = M.transpose(0, 2, 1)
    MtM = np.matmul(Mt, M)
    Mtb = np.matmul(Mt, b[..., None])[..., 0]
    good = seen.sum(axis=1) >= 2
    X = np.full((n, 3), np.nan)
    if good.any():
        X[good] = solve3(MtM[good], Mtb[good])
        if refine:
            for _ in range(iterations):
                X[good] = _gauss_newton_step(P, Uz[good], w[good], X[good])
    res = reprojection_residual(P, Uz, w, X)
    res[~good] = np.nan
    X[~good] = np.nan
    return X, res


def solve3(A: Array, b: Array) -> Array:
    """Solve N 3×3 systems A (N, 3, 3) x = b (N, 3) by Cramer's rule, written out per component (vectorised;
    much faster than a batched LAPACK call for thousands of tiny systems).  Singular systems give NaN."""
    a00, a01, a02 = A[:, 0, 0], A[:, 0, 1], A[:, 0, 2]
    a10, a11, a12 = A[:, 1, 0], A[:, 1, 1], A[:, 1, 2]
    a20, a21, a22 = A[:, 2, 0], A[:, 2, 1], A[:, 2, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    m0 = a11 * a22 - a12 * a21
    m1 = a10 * a22 - a12 * a20
    m2 = a10 * a21 - a11 * a20
    det = a00 * m0 - a01 * m1 + a02 * m2
    det = np.where(np.abs(det) > 1e-300, det, np.nan)
    x0 = b0 * m0 - a01 * (b1 * a22 - a12 * b2) + a02 * (b1 * a21 - a11 * b2)
    x1 = a00 * (b1 * a22 - a12 * b2) - b0 * m1 + a02 * (a10 * b2 - b1 * a20)
    x2 = a00 * (a11 * b2 - b1 * a21) - a01 * (a10 * b2 - b1 * a20) + b0 * m2
    return np.asarray(np.stack([x0, x1, x2], axis=1) / det[:, None], dtype=np.float64)


def _project_all(P: Array, X: Array) -> tuple[Array, Array]:
    """Projections (N, k, 2) and homogeneous h (N, k, 3) of X (N, 3) in every camera."""
    h = np.tensordot(X, P[:, :, :3], axes=([1], [2])) + P[None, :, :, 3]  # (N, k, 3)
    return h[..., :2] / h[..., 2:3], h


def _gauss_newton_step(P: Array, U: Array, w: Array, X: Array) -> Array:
    uv, h = _project_all(P, X)
    r = (uv - U) * w[..., None]  # (N, k, 2)
    # d(u)/dX = (p1 − u p3) / h3 ; d(v)/dX = (p2 − v p3) / h3
    J = (P[None, :, 0:2, :3] - uv[..., None] * P[None, :, 2:3, :3]) / h[..., 2:3, None]  # (N, k, 2, 3)
    J *= w[..., None, None]
    n = len(X)
    J = J.reshape(n, -1, 3)
    r = r.reshape(n, -1)
    Jt = J.transpose(0, 2, 1)
    dX = solve3(np.matmul(Jt, J), np.matmul(Jt, r[..., None])[..., 0])
    return np.asarray(X - dX, dtype=np.float64)


def reprojection_residual(P: Array, U: Array, w: Array, X: Array) -> Array:
    """RMS over the seeing cameras of the reprojection error (N,) px."""
    safe = np.where(np.isfinite(X), X, 0.0)
    uv, _ = _project_all(P, safe)
    e2 = ((uv - U) ** 2).sum(axis=2) * w
    cnt = np.maximum(w.sum(axis=1), 1)
    return np.asarray(np.sqrt(e2.sum(axis=1) / cnt), dtype=np.float64)
