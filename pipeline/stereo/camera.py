"""Pinhole camera model and the stereo rig that holds two of them.

Conventions (see DESIGN.md): world frame X along the flume, Y across, Z up, millimetres.  Camera
frames follow OpenCV (x right, y down, z forward).  Pixel coordinates have their origin at the
centre of the top-left pixel, which is (0, 0).

A :class:`Camera` is defined by its 3×4 projection matrix ``P`` (world mm → homogeneous pixels).
When the calibration also gives intrinsics ``K`` and OpenCV distortion coefficients ``dist``,
measured pixels are undistorted before they meet ``P``; ``P`` then maps to *ideal* (undistorted)
pixels, ``P = K [R | t]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from tankside.pipeline.errors import CalibrationError
from tankside.pipeline.types import Array

#: the iterative undistortion's stopping rule (cv2.undistortPoints' criteria: at most this many steps, or until the
#: re-distorted point is within this many px of the measured one); the compiled tracking uses the same.
UNDISTORT_MAX_ITER = 40
UNDISTORT_EPS_PX = 1e-10


@dataclass
class Camera:
    """One calibrated camera.

    Attributes:
        P: (3, 4) projection matrix, world mm → homogeneous ideal pixels, scaled so ``|P[2,:3]| = 1``.
        K: (3, 3) intrinsics or None when only a DLT is known.
        dist: OpenCV distortion coefficients (k1, k2, p1, p2[, k3, ...]) or None (no distortion).
        image_size: (width, height) in pixels, or None when unknown.
        name: label used in messages and files.
    """

    P: Array
    K: Array | None = None
    dist: Array | None = None
    image_size: tuple[int, int] | None = None
    name: str = "cam"
    meta: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        P = np.asarray(self.P, dtype=np.float64)
        if P.shape != (3, 4):
            raise CalibrationError(f"camera {self.name}: P has shape {P.shape}, expected (3, 4)")
        if not np.all(np.isfinite(P)):
            raise CalibrationError(f"camera {self.name}: P contains non-finite values")
        norm = float(np.linalg.norm(P[2, :3]))
        if norm < 1e-12:
            raise CalibrationError(f"camera {self.name}: P[2,:3] is zero (camera at infinity)")
        # Fix the sign so that points in front of the camera have positive depth.
        M = P[:, :3]
        sign = np.sign(np.linalg.det(M)) or 1.0
        self.P = P * (sign / norm)
        if self.K is not None:
            self.K = np.asarray(self.K, dtype=np.float64).reshape(3, 3)
        if self.dist is not None:
            d = np.asarray(self.dist, dtype=np.float64).ravel()
            self.dist = d if np.any(d != 0) else None
        if self.dist is not None and self.K is None:
            raise CalibrationError(f"camera {self.name}: distortion given without intrinsics K")

    # --- geometry -------------------------------------------------------------------------
    @property
    def center(self) -> Array:
        """Camera centre in world mm, shape (3,)."""
        M = self.P[:, :3]
        return np.asarray(-np.linalg.solve(M, self.P[:, 3]), dtype=np.float64)

    def decompose(self) -> tuple[Array, Array, Array]:
        """Split P into K, R, t with ``P ∝ K [R | t]`` (RQ decomposition, K[2,2] = 1, positive diagonal)."""
        from tankside.pipeline.calibration.dlt import decompose_projection

        return decompose_projection(self.P)

    def project(self, points: Array, distort: bool = True) -> Array:
        """Project world points (N, 3) mm to pixels (N, 2); applies distortion when known and ``distort``."""
        X = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        h = X @ self.P[:, :3].T + self.P[:, 3]
        uv = h[:, :2] / h[:, 2:3]
        if distort and self.dist is not None:
            uv = self.distort_pixels(uv)
        return uv

    def depth(self, points: Array) -> Array:
        """Signed depth (N,) of world points along the optical axis, in mm (positive in front)."""
        X = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return np.asarray(X @ self.P[2, :3] + self.P[2, 3], dtype=np.float64)

    def undistort_pixels(self, uv: Array) -> Array:
        """Measured pixels (N, 2) → ideal pixels (N, 2) that ``P`` maps to (identity without distortion)."""
        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        if self.dist is None or len(uv) == 0:
            return uv
        assert self.K is not None
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, UNDISTORT_MAX_ITER, UNDISTORT_EPS_PX)
        pts = uv.reshape(-1, 1, 2)
        legacy = getattr(cv2, "undistortPointsIter", None)  # OpenCV 4.x name of the iterative solver
        if legacy is not None:
            out = legacy(pts, self.K, self.dist, None, self.K, crit)
        else:
            out = cv2.undistortPoints(pts, self.K, self.dist, R=None, P=self.K, criteria=crit)
        return np.asarray(out.reshape(-1, 2), dtype=np.float64)

    def kernel_distortion(self) -> tuple[Array, Array] | None:
        """(K (3, 3), k (12,) = k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4) for the compiled undistortion
        (:func:`.kernels.undistort_point`), or None for a tilted model (τx, τy ≠ 0: OpenCV's path only) or a camera
        without distortion."""
        if self.dist is None or (len(self.dist) > 12 and np.any(self.dist[12:] != 0)):
            return None
        assert self.K is not None
        k = np.zeros(12)
        k[: min(len(self.dist), 12)] = self.dist[:12]
        return np.ascontiguousarray(self.K), k

    def distort_pixels(self, uv: Array) -> Array:
        """Ideal pixels (N, 2) → distorted pixels as the sensor sees them."""
        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        if self.dist is None or len(uv) == 0:
            return uv
        assert self.K is not None
        Kinv = np.linalg.inv(self.K)
        xn = np.c_[uv, np.ones(len(uv))] @ Kinv.T
        pts, _ = cv2.projectPoints(xn.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), self.K, self.dist)
        return np.asarray(pts.reshape(-1, 2), dtype=np.float64)

    def plane_homography(self, z0: float = 0.0) -> Array:
        """(3, 3) homography mapping world plane points (X, Y, 1) at Z = z0 to ideal pixels."""
        P = self.P
        return np.column_stack([P[:, 0], P[:, 1], P[:, 2] * z0 + P[:, 3]])

    def pixels_to_plane(self, uv: Array, z0: float = 0.0, undistort: bool = True) -> Array:
        """Back-project pixels (N, 2) onto the world plane Z = z0; returns (N, 2) X, Y in mm."""
        ideal = self.undistort_pixels(uv) if undistort else np.asarray(uv, dtype=np.float64)
        Hinv = np.linalg.inv(self.plane_homography(z0))
        h = np.c_[ideal, np.ones(len(ideal))] @ Hinv.T
        return np.asarray(h[:, :2] / h[:, 2:3], dtype=np.float64)


@dataclass
class StereoRig:
    """Two or more calibrated cameras in one world frame (camera 0 = left, camera 1 = right)."""

    cameras: list[Camera]
    units: str = "mm"
    meta: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if len(self.cameras) < 1:
            raise CalibrationError("calibration holds no camera")

    def __len__(self) -> int:
        return len(self.cameras)

    def __getitem__(self, i: int) -> Camera:
        return self.cameras[i]

    def require(self, n: int, source: str = "calibration") -> None:
        """Raise :class:`CalibrationError` unless the rig has exactly ``n`` cameras."""
        if len(self.cameras) != n:
            raise CalibrationError(f"{source}: holds {len(self.cameras)} camera(s), expected {n}")


def camera_from_krt(
    K: Array,
    R: Array,
    t: Array,
    dist: Array | None = None,
    image_size: tuple[int, int] | None = None,
    name: str = "cam",
) -> Camera:
    """Build a camera from intrinsics K (3, 3), rotation R (3, 3) world→camera and translation t (3,) mm."""
    K = np.asarray(K, dtype=np.float64).reshape(3, 3)
    R = np.asarray(R, dtype=np.float64).reshape(3, 3)
    t = np.asarray(t, dtype=np.float64).reshape(3)
    P = K @ np.column_stack([R, t])
    cam = Camera(P=P, K=K, dist=dist, image_size=image_size, name=name)
    cam.meta.update({"R": R, "t": t})
    return cam


def look_at(eye: Array, target: Array, up: Array = np.array([0.0, 1.0, 0.0])) -> tuple[Array, Array]:
    """Rotation R (world→camera, OpenCV axes) and translation t for a camera at ``eye`` looking at ``target``.

    ``up`` is the world direction that should appear towards the top of the image (−y of the camera).
    """
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    if np.linalg.norm(x) < 1e-9:
        raise CalibrationError("look_at: up vector is parallel to the viewing direction")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.vstack([x, y, z])
    t = -R @ eye
    return R, t
