"""Rigid-body pose (6 DoF) from three or more markers, by the Kabsch / Umeyama least-squares fit.

Frames and conventions: marker positions in world mm; the pose (R, t) maps body coordinates to world,
``p_world = R · p_body + t`` (as Qualisys' 6DOF output, P_global = R · P_local + P_origin).  The body
frame is the marker layout of a reference frame (default: the first frame with every marker measured)
with its origin at the markers' centroid and axes parallel to the world axes there.

Angles follow the Qualisys standard so that QTM 6DOF exports compare directly: roll about X, then
pitch about the rotated Y, then yaw about the twice-rotated Z, ``R = Rx(roll) · Ry(pitch) · Rz(yaw)``
(right-handed, radians inside; degrees only in user-facing text).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.errors import MarkerError
from tankside.pipeline.types import Array


def kabsch(body: Array, world: Array, weights: Array | None = None) -> tuple[Array, Array, float]:
    """Best rotation R (3, 3) and translation t (3,) with world ≈ R · body + t, and the RMS residual (mm).

    body, world: (N, 3) corresponding points (N ≥ 3, not collinear).  A reflection is never returned.
    """
    A = np.asarray(body, dtype=np.float64).reshape(-1, 3)
    B = np.asarray(world, dtype=np.float64).reshape(-1, 3)
    if A.shape != B.shape or len(A) < 3:
        raise MarkerError(f"Kabsch needs ≥ 3 corresponding points, got {A.shape} and {B.shape}")
    w = np.ones(len(A)) if weights is None else np.asarray(weights, dtype=np.float64)
    w = w / w.sum()
    ca, cb = w @ A, w @ B
    H = (A - ca).T @ ((B - cb) * w[:, None])
    U, S, Vt = np.linalg.svd(H)
    if S[1] < 1e-9 * max(S[0], 1e-300):
        raise MarkerError("Kabsch: the markers are collinear (or coincide); a rotation is not defined")
    d = np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    t = cb - R @ ca
    resid = B - (A @ R.T + t)
    return R, t, float(np.sqrt(np.sum(w * np.sum(resid**2, axis=1))))


def rotation_from_angles(roll: float, pitch: float, yaw: float) -> Array:
    """R = Rx(roll) · Ry(pitch) · Rz(yaw), angles in radians (Qualisys standard)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return np.asarray(Rx @ Ry @ Rz, dtype=np.float64)


def angles_from_rotation(R: Array) -> Array:
    """(..., 3) roll, pitch, yaw (rad) of rotations R (..., 3, 3); inverse of :func:`rotation_from_angles`."""
    R = np.asarray(R, dtype=np.float64)
    pitch = np.arcsin(np.clip(R[..., 0, 2], -1.0, 1.0))
    roll = np.arctan2(-R[..., 1, 2], R[..., 2, 2])
    yaw = np.arctan2(-R[..., 0, 1], R[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


@dataclass
class Poses:
    """Pose per frame: R (T, 3, 3), t (T, 3) mm, angles (T, 3) rad (roll, pitch, yaw), residual_mm (T,),
    n_markers (T,) markers used; NaN where fewer than 3 markers were measured.  body (N, 3) mm."""

    R: Array
    t: Array
    angles: Array
    residual_mm: Array
    n_markers: NDArray[np.int64]
    body: Array


ZEROS = ("first", "last", "mean")


def rigid_body_poses(xyz: Array, body: Array | None = None, min_markers: int = 3, zero: str = "first") -> Poses:
    """Fit a pose to every frame of marker trajectories xyz (T, N, 3) mm (NaN = not measured).

    ``body`` (N, 3) mm: the markers in body coordinates, i.e. the pose whose angles are zero.  Default from
    ``zero``: ``"first"`` / ``"last"`` frame where every marker is measured, or ``"mean"``: their mean position
    over all such frames (the equilibrium of an oscillation about it, to first order in the angle); centred on
    the centroid.
    """
    X = np.asarray(xyz, dtype=np.float64)
    if X.ndim != 3 or X.shape[2] != 3:
        raise MarkerError(f"trajectories must be (time, marker, 3), got shape {X.shape}")
    T, N, _ = X.shape
    if N < 3 or min_markers < 3:
        raise MarkerError(f"a 6-DoF pose needs ≥ 3 markers, got {N} (min_markers {min_markers})")
    full = np.all(np.isfinite(X), axis=(1, 2))
    if zero not in ZEROS:
        raise MarkerError(f"angle zero {zero!r} must be one of {', '.join(ZEROS)}")
    if body is None:
        if not full.any():
            raise MarkerError("no frame has every marker measured; give the body layout explicitly")
        idx = np.flatnonzero(full)
        ref = X[idx[0]] if zero == "first" else X[idx[-1]] if zero == "last" else X[idx].mean(axis=0)
        body = ref - ref.mean(axis=0)
    B = np.asarray(body, dtype=np.float64)
    if B.shape != (N, 3):
        raise MarkerError(f"body layout shape {B.shape} does not match {N} markers")
    R = np.full((T, 3, 3), np.nan)
    t = np.full((T, 3), np.nan)
    res = np.full(T, np.nan)
    n_used = np.isfinite(X).all(axis=2).sum(axis=1)
    for i in range(T):
        ok = np.isfinite(X[i]).all(axis=1)
        if ok.sum() < min_markers:
            continue
        try:
            R[i], t[i], res[i] = kabsch(B[ok], X[i, ok])
        except MarkerError:
            continue
    return Poses(R=R, t=t, angles=angles_from_rotation(R), residual_mm=res, n_markers=n_used, body=B)
