"""Checkerboard stereo calibration with OpenCV (thesis §2.4.1).

Finds inner corners in every image pair, calibrates each camera's intrinsics, then the stereo
extrinsics, reports the per-pair RMS reprojection error and drops pairs above ``max_pair_error_px``
(the thesis calls 0.06 px "acceptable"), recalibrating on the pairs kept.  The world frame of the result
is the left camera's unless a pose for the board of ``world_pair`` is asked for, in which case the
world is that board: origin at its first inner corner, X along its columns, Z out of the board towards the
cameras (right-handed, so Y runs against the board's rows).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.stereo.camera import StereoRig, camera_from_krt
from tankside.pipeline.types import Array

from ..errors import CalibrationError
from ..types import Image


@dataclass
class StereoCalibration:
    """Result of :func:`calibrate_stereo`.

    rig: the two calibrated cameras; rms_px: overall stereo RMS reprojection error;
    pair_errors_px: (n_pairs,) RMS error of each pair (NaN for pairs without corners; a dropped pair's error in
    the last calibration it took part in); used, rejected: indices of the pairs kept and dropped;
    baseline_mm: distance between camera centres.
    """

    rig: StereoRig
    rms_px: float
    pair_errors_px: Array
    used: list[int]
    rejected: list[int]
    no_corners: list[int] = field(default_factory=list)
    baseline_mm: float = 0.0
    rejected_errors_px: dict[int, float] = field(default_factory=dict)
    over_cut: list[int] = field(default_factory=list)  # pairs used although above the cut (keep_all)


def board_points(cols: int, rows: int, square_mm: float) -> NDArray[np.float32]:
    """Inner-corner positions (cols·rows, 3) of a board in its own frame, mm, Z = 0."""
    g = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2).astype(np.float32)
    return np.c_[g * square_mm, np.zeros(len(g), dtype=np.float32)].astype(np.float32)


def find_corners(image: Image, cols: int, rows: int) -> NDArray[np.float32] | None:
    """Sub-pixel inner corners (cols·rows, 1, 2) of a checkerboard, or None when not found."""
    img8 = image if image.dtype == np.uint8 else cv2.convertScaleAbs(image, alpha=255.0 / 65535.0)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    ok, corners = cv2.findChessboardCorners(img8, (cols, rows), flags=flags)
    if not ok:
        return None
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
    return np.asarray(cv2.cornerSubPix(img8, corners, (7, 7), (-1, -1), crit), dtype=np.float32)


def calibrate_stereo(
    left: Sequence[Image],
    right: Sequence[Image],
    board: tuple[int, int],
    square_mm: float,
    max_pair_error_px: float = 0.06,
    world_pair: int | None = None,
    keep_all: bool = False,
) -> StereoCalibration:
    """Calibrate a stereo pair from checkerboard images.

    Args:
        left, right: equal-length sequences of images (H, W) of the same board poses.
        board: inner corners (cols, rows).
        square_mm: square size in mm.
        max_pair_error_px: pairs whose RMS reprojection error exceeds this are dropped.
        world_pair: index of a pair whose board defines the world frame (None: the left camera's frame).
        keep_all: calibrate on every pair with corners; the pairs above the cut are then listed in
            ``over_cut`` (nothing is dropped).

    Pairs above ``max_pair_error_px`` are dropped, the worst first, the rig recalibrated after each, until every
    pair kept is within the cut; when fewer than 3 would remain the calibration is refused with every pair's
    error, never silently kept.  ``rejected`` lists the dropped pairs, ``rejected_errors_px`` their errors when
    dropped.
    """
    if len(left) != len(right):
        raise CalibrationError(f"{len(left)} left images but {len(right)} right images: pairs must match")
    if square_mm <= 0:
        raise CalibrationError(f"square size {square_mm} mm must be > 0")
    cols, rows = board
    obj = board_points(cols, rows, square_mm)
    pts_l, pts_r, idx, none = [], [], [], []
    for i, (a, b) in enumerate(zip(left, right, strict=True)):
        ca, cb = find_corners(a, cols, rows), find_corners(b, cols, rows)
        if ca is None or cb is None:
            none.append(i)
            continue
        pts_l.append(ca)
        pts_r.append(cb)
        idx.append(i)
    if len(idx) < 3:
        raise CalibrationError(f"corners of a {cols}x{rows} board found in {len(idx)} pairs, need at least 3")
    size = (left[0].shape[1], left[0].shape[0])
    if not (max_pair_error_px > 0 and np.isfinite(max_pair_error_px)):
        raise CalibrationError(f"maximum pair error {max_pair_error_px} px must be finite and > 0 px")
    keep = list(range(len(idx)))
    errors = np.full(len(left), np.nan)
    rejected: list[int] = []
    dropped_err: dict[int, float] = {}
    for _ in range(len(idx)):
        o = [obj] * len(keep)
        res = _calibrate(o, [pts_l[j] for j in keep], [pts_r[j] for j in keep], size)
        rms, K1, D1, K2, D2, R, T, per_view = res
        pair_err = np.sqrt((per_view**2).mean(axis=1))
        errors[[idx[j] for j in keep]] = pair_err
        bad = [keep[j] for j in range(len(keep)) if pair_err[j] > max_pair_error_px]
        if not bad or keep_all:
            break
        if len(keep) - len(bad) < 3:
            listing = ", ".join(f"{idx[j]} ({errors[idx[j]]:.3f} px)" for j in keep)
            raise CalibrationError(
                f"{len(bad)} of the {len(keep)} pairs left exceed the maximum pair error {max_pair_error_px:g} px, "
                f"leaving {len(keep) - len(bad)} (need ≥ 3): pairs {listing}"
                + (
                    f"; already dropped {', '.join(f'{i} ({dropped_err[i]:.3f} px)' for i in rejected)}"
                    if rejected
                    else ""
                )
                + ". Raise --max-pair-error-px or calibrate on all of them with --keep-all"
            )
        worst = max(bad, key=lambda j: errors[idx[j]])  # one at a time: a bad pair inflates the others' errors
        dropped_err[idx[worst]] = float(errors[idx[worst]])
        rejected.append(idx[worst])
        keep = [j for j in keep if j != worst]
    cam0 = camera_from_krt(K1, np.eye(3), np.zeros(3), dist=D1.ravel(), image_size=size, name="cam0")
    cam1 = camera_from_krt(K2, R, T.ravel(), dist=D2.ravel(), image_size=size, name="cam1")
    rig = StereoRig([cam0, cam1], meta={"world_frame": "camera 0"})
    if world_pair is not None:
        rig = _to_board_frame(rig, obj, world_pair, idx, pts_l, K1, D1)
    baseline = float(np.linalg.norm(rig[0].center - rig[1].center))
    return StereoCalibration(
        rig=rig,
        rms_px=float(rms),
        pair_errors_px=errors,
        used=[idx[j] for j in keep],
        rejected=sorted(rejected),
        no_corners=none,
        baseline_mm=baseline,
        rejected_errors_px={i: dropped_err[i] for i in sorted(rejected)},
        over_cut=[idx[j] for j in keep if errors[idx[j]] > max_pair_error_px],
    )


def _calibrate(
    obj: list[NDArray[np.float32]], pl: list[NDArray[np.float32]], pr: list[NDArray[np.float32]], size: tuple[int, int]
) -> tuple[float, Array, Array, Array, Array, Array, Array, Array]:
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 200, 1e-10)
    flags = cv2.CALIB_FIX_K3
    _, K1, D1, _, _ = cv2.calibrateCamera(obj, pl, size, None, None, flags=flags, criteria=crit)
    _, K2, D2, _, _ = cv2.calibrateCamera(obj, pr, size, None, None, flags=flags, criteria=crit)
    out = cv2.stereoCalibrateExtended(  # type: ignore[call-overload]
        obj, pl, pr, K1, D1, K2, D2, size, None, None,
        flags=cv2.CALIB_USE_INTRINSIC_GUESS | flags, criteria=crit,
    )  # fmt: skip
    rms, K1, D1, K2, D2, R, T = out[:7]
    per_view = out[-1]  # (n_pairs, 2): RMS error in the left and right image
    return float(rms), K1, D1, K2, D2, R, T, np.asarray(per_view, dtype=np.float64)


def _to_board_frame(
    rig: StereoRig,
    obj: NDArray[np.float32],
    pair: int,
    idx: list[int],
    pts_l: list[NDArray[np.float32]],
    K1: Array,
    D1: Array,
) -> StereoRig:
    """Re-express the rig in the frame of the board seen in ``pair`` (Z out of the board, towards camera)."""
    if pair not in idx:
        raise CalibrationError(f"world pair {pair} has no board corners in both images")
    j = idx.index(pair)
    ok, rvec, tvec = cv2.solvePnP(obj, pts_l[j], K1, D1)
    if not ok:
        raise CalibrationError(f"cannot find the board pose in pair {pair}")
    Rb = cv2.Rodrigues(rvec)[0]  # board → camera 0
    # Flip so board Z points towards the camera (OpenCV boards have Z into the board from the camera).
    F = np.diag([1.0, -1.0, -1.0])
    cams = []
    for c in rig.cameras:
        assert c.K is not None
        Rt = np.linalg.solve(c.K, c.P)
        Rc, tc = Rt[:, :3], Rt[:, 3]
        R = Rc @ Rb @ F
        t = Rc @ tvec.ravel() + tc
        cams.append(camera_from_krt(c.K, R, t, dist=c.dist, image_size=c.image_size, name=c.name))
    return StereoRig(cams, meta={"world_frame": f"board of pair {pair}"})
