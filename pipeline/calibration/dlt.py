"""Direct Linear Transformation from control points (thesis §2.1.2, eq. 2.8–2.11).

``dlt_calibrate`` solves the 3×4 projection matrix P of one camera from ≥ 6 non-coplanar control points:
Hartley normalisation of both point sets, the homogeneous SVD solution, then Levenberg–Marquardt
refinement of the reprojection error.  It reports per-point residuals and a leave-one-out error
(each point predicted by the DLT solved without it), and the RQ decomposition P ∝ K [R | t].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from tankside.pipeline.types import Array

from ..errors import CalibrationError


@dataclass
class DLTResult:
    """Outcome of :func:`dlt_calibrate`.

    Attributes:
        P: (3, 4) projection matrix, world mm → pixels (top-left pixel centre = (0, 0)).
        residuals_px: (N,) reprojection error of each control point in pixels.
        rms_px: root-mean-square reprojection error in pixels.
        loo_px: (N,) leave-one-out error in pixels (NaN when not computed).
        K, R, t: decomposition of P; K (3, 3) with K[2,2] = 1, R (3, 3) world→camera, t (3,) mm.
    """

    P: Array
    residuals_px: Array
    rms_px: float
    loo_px: Array
    K: Array
    R: Array
    t: Array


def _normalise_2d(uv: Array) -> Array:
    c = uv.mean(axis=0)
    d = np.sqrt(((uv - c) ** 2).sum(axis=1)).mean()
    s = np.sqrt(2.0) / max(d, 1e-12)
    return np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1.0]])


def _normalise_3d(X: Array) -> Array:
    c = X.mean(axis=0)
    d = np.sqrt(((X - c) ** 2).sum(axis=1)).mean()
    s = np.sqrt(3.0) / max(d, 1e-12)
    T = np.eye(4) * s
    T[3, 3] = 1.0
    T[:3, 3] = -s * c
    return T


def project(P: Array, X: Array) -> Array:
    """Project world points X (N, 3) with P (3, 4); returns pixels (N, 2)."""
    h = X @ P[:, :3].T + P[:, 3]
    return np.asarray(h[:, :2] / h[:, 2:3], dtype=np.float64)


def _check_inputs(X: Array, uv: Array) -> tuple[Array, Array]:
    X = np.asarray(X, dtype=np.float64)
    uv = np.asarray(uv, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != 3:
        raise CalibrationError(f"control points have shape {X.shape}, expected (N, 3) mm")
    if uv.shape != (len(X), 2):
        raise CalibrationError(f"image points have shape {uv.shape}, expected ({len(X)}, 2) px")
    if len(X) < 6:
        raise CalibrationError(f"DLT needs at least 6 control points, got {len(X)}")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(uv))):
        raise CalibrationError("control points contain NaN or infinite values")
    sv = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    if sv[2] < 1e-6 * sv[0]:
        raise CalibrationError(
            f"control points are coplanar (smallest spread {sv[2]:.3g} vs largest {sv[0]:.3g}); "
            "DLT needs non-coplanar points, e.g. a two-level plate"
        )
    return X, uv


def dlt_linear(X: Array, uv: Array) -> Array:
    """Linear DLT with Hartley normalisation: X (N, 3) mm, uv (N, 2) px → P (3, 4)."""
    X, uv = _check_inputs(X, uv)
    T2 = _normalise_2d(uv)
    T3 = _normalise_3d(X)
    Xn = np.c_[X, np.ones(len(X))] @ T3.T
    un = np.c_[uv, np.ones(len(uv))] @ T2.T
    n = len(X)
    A = np.zeros((2 * n, 12))
    A[0::2, 0:4] = Xn
    A[0::2, 8:12] = -un[:, 0:1] * Xn
    A[1::2, 4:8] = Xn
    A[1::2, 8:12] = -un[:, 1:2] * Xn
    _, _, vt = np.linalg.svd(A)
    Pn = vt[-1].reshape(3, 4)
    P = np.linalg.inv(T2) @ Pn @ T3
    return np.asarray(P / np.linalg.norm(P[2, :3]), dtype=np.float64)


def dlt_refine(P0: Array, X: Array, uv: Array) -> Array:
    """Levenberg–Marquardt refinement of P0 (3, 4) minimising the reprojection error of X → uv."""
    T3 = _normalise_3d(X)
    Xn = np.c_[X, np.ones(len(X))] @ T3.T
    Pn = P0 @ np.linalg.inv(T3)
    scale = Pn[2, 3]
    if abs(scale) < 1e-12:
        return P0
    p0 = (Pn / scale).ravel()[:11]

    def resid(p: Array) -> Array:
        M = np.append(p, 1.0).reshape(3, 4)
        h = Xn @ M.T
        return np.asarray((h[:, :2] / h[:, 2:3] - uv).ravel(), dtype=np.float64)

    from scipy.optimize import least_squares  # deferred: scipy.optimize costs ~0.3 s of every CLI start-up

    sol = least_squares(resid, p0, method="lm", xtol=1e-14, ftol=1e-14, max_nfev=2000)
    P = np.append(sol.x, 1.0).reshape(3, 4) @ T3
    return np.asarray(P / np.linalg.norm(P[2, :3]), dtype=np.float64)


def decompose_projection(P: Array) -> tuple[Array, Array, Array]:
    """RQ decomposition P ∝ K [R | t]: K (3, 3) upper-triangular with positive diagonal and K[2,2] = 1,
    R (3, 3) a proper rotation world→camera, t (3,) mm, for a camera with points in front at positive depth.
    """
    P = np.asarray(P, dtype=np.float64)
    if np.linalg.det(P[:, :3]) < 0:
        P = -P
    import scipy.linalg  # deferred with scipy.optimize (start-up of the commands that only read calibrations)

    K, R = scipy.linalg.rq(P[:, :3])
    D = np.diag(np.sign(np.diag(K)))
    K = K @ D
    R = D @ R
    s = K[2, 2]
    t = np.linalg.solve(K, P[:, 3])
    K = K / s
    t = t / s
    if np.linalg.det(R) < 0:  # only for a reflected (invalid) camera
        raise CalibrationError("projection matrix decomposes to a reflection, not a rotation")
    return K, R, t


def dlt_calibrate(X: Array, uv: Array, refine: bool = True, leave_one_out: bool = True) -> DLTResult:
    """Solve one camera's DLT from control points.

    Args:
        X: (N, 3) world control points in mm, N ≥ 6, not all in one plane.
        uv: (N, 2) their pixel positions (top-left pixel centre = (0, 0)).
        refine: run Levenberg–Marquardt on the reprojection error after the linear solution.
        leave_one_out: compute the leave-one-out error of every point (N extra solutions).
    """
    X, uv = _check_inputs(X, uv)
    P = dlt_linear(X, uv)
    if refine:
        P = dlt_refine(P, X, uv)
    res = np.sqrt(((project(P, X) - uv) ** 2).sum(axis=1))
    loo = np.full(len(X), np.nan)
    if leave_one_out and len(X) > 6:
        for i in range(len(X)):
            keep = np.arange(len(X)) != i
            try:
                Pi = dlt_linear(X[keep], uv[keep])
                if refine:
                    Pi = dlt_refine(Pi, X[keep], uv[keep])
            except CalibrationError:
                continue
            loo[i] = float(np.sqrt(((project(Pi, X[i : i + 1]) - uv[i]) ** 2).sum()))
    K, R, t = decompose_projection(P)
    return DLTResult(P=P, residuals_px=res, rms_px=float(np.sqrt(np.mean(res**2))), loo_px=loo, K=K, R=R, t=t)


def dlt_coefficients(P: Array) -> Array:
    """The 11 DLT coefficients L1…L11 of P (P scaled so P[2,3] = 1)."""
    P = np.asarray(P, dtype=np.float64)
    if abs(P[2, 3]) < 1e-12:
        raise CalibrationError("P[2,3] is zero: the world origin lies in the camera's focal plane")
    return np.asarray((P / P[2, 3]).ravel()[:11], dtype=np.float64)


def projection_from_coefficients(L: Array) -> Array:
    """P (3, 4) from the 11 DLT coefficients L1…L11."""
    L = np.asarray(L, dtype=np.float64).ravel()
    if L.shape != (11,):
        raise CalibrationError(f"DLT needs 11 coefficients per camera, got {L.size}")
    return np.append(L, 1.0).reshape(3, 4)
