"""Sticker-marker motion capture with the stereo rig (thesis §4.1).

Markers are bright spots larger than the projected dots; they are measured with the dot detector
(:func:`~tankside.pipeline.stereo.detection.detect_dots` / :func:`~tankside.pipeline.stereo.detection.refine_dots`)
set up for their size by :data:`MARKER_DETECTOR`.  The steps:

1. **First pair**: markers found in the whole first frame of each camera are paired by the epipolar
   constraint (one-to-one assignment on the symmetric epipolar distance, ideal pixels); a pairing that
   another candidate could equally take is refused — give ``initial_uv`` (clicked positions) instead.
2. **Frame to frame**, per camera: each marker's position is predicted from its last measurements
   (constant acceleration over three consecutive frames, else constant velocity) and measured in a
   window there; a measurement farther than ``gate_px`` from the prediction is refused.
3. **Identity checks**: two markers whose predictions are closer than ``min_separation_px`` are not
   measured in that camera (their spots merge; a blended centroid could hand one's identity to the
   other) and are carried by prediction; two windows converging on one spot are both refused; a pair
   whose triangulation residual exceeds ``max_residual_px`` is refused (a swap in one camera shows
   there as a large residual).
4. **Gaps**: a marker not measured is NaN (never interpolated) and carried by prediction for up to
   ``max_gap_frames``; after that it is looked for again in the whole frame near where it was last
   seen, and taken back only when exactly one free spot is there.

Pixels: origin top-left, pixel centres at integers, (u, v) = (column, row); world mm.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment
from tankside.pipeline.errors import MarkerError
from tankside.pipeline.stereo.camera import StereoRig
from tankside.pipeline.stereo.detection import DetectorConfig, detect_dots, refine_dots
from tankside.pipeline.stereo.triangulation import triangulate
from tankside.pipeline.types import Array, Image

#: Detector settings for sticker markers (spot σ up to 5 px; windows about 8 σ wide).
MARKER_DETECTOR = DetectorConfig(
    window=21, max_sigma_px=5.0, max_candidate_area_px=600, background_box_px=61, size_tolerance=0.3
)

#: Per-frame status codes in :attr:`MarkerTracks.status` (0 = measured in 3D).
MEASURED, CLOSE, MISSED, RESIDUAL, LOST = range(5)
STATUS = ("measured", "close", "missed", "residual", "lost")


@dataclass(frozen=True)
class MarkerConfig:
    """Settings of the marker tracker (pixels unless named otherwise).

    ``min_separation_px`` None = the detector window: closer predicted markers are not measured.
    """

    detector: DetectorConfig = field(default_factory=lambda: MARKER_DETECTOR)
    epipolar_px: float = 2.0
    gate_px: float = 4.0
    min_separation_px: float | None = None
    max_gap_frames: int = 20
    max_residual_px: float = 1.0
    reacquire_px: float = 30.0

    def separation(self) -> float:
        return float(self.detector.window if self.min_separation_px is None else self.min_separation_px)


@dataclass
class MarkerTracks:
    """Trajectories of N markers over T frames.

    t_s (T,) s; xyz (T, N, 3) world mm, NaN where not measured; residual_px (T, N) RMS reprojection
    residual; uv (T, 2, N, 2) measured pixels per camera (NaN where not measured); status (T, N) int8
    (see ``STATUS``); names (N,).
    """

    t_s: Array
    xyz: Array
    residual_px: Array
    uv: Array
    status: NDArray[np.int8]
    names: list[str]

    @property
    def measured(self) -> NDArray[np.bool_]:
        return np.asarray(self.status == MEASURED)


def fundamental_matrix(P0: Array, P1: Array) -> Array:
    """(3, 3) F with x1ᵀ F x0 = 0 for ideal pixels of cameras P0 → P1 (Hartley & Zisserman eq. 9.1)."""
    C0 = np.linalg.svd(P0)[2][-1]
    e1 = P1 @ C0
    ex = np.array([[0, -e1[2], e1[1]], [e1[2], 0, -e1[0]], [-e1[1], e1[0], 0]])
    return np.asarray(ex @ P1 @ np.linalg.pinv(P0), dtype=np.float64)


def epipolar_distance(F: Array, uv0: Array, uv1: Array) -> Array:
    """Symmetric epipolar distance (N0, N1) px between every ideal pixel of uv0 (N0, 2) and uv1 (N1, 2)."""
    x0 = np.c_[uv0, np.ones(len(uv0))]
    x1 = np.c_[uv1, np.ones(len(uv1))]
    l1 = x0 @ F.T  # lines in image 1, (N0, 3)
    l0 = x1 @ F  # lines in image 0, (N1, 3)
    num = np.abs(x1 @ l1.T).T  # (N0, N1) = |x1ᵀ F x0|
    d1 = num / np.hypot(l1[:, 0], l1[:, 1])[:, None]
    d0 = num / np.hypot(l0[:, 0], l0[:, 1])[None, :]
    return np.asarray(0.5 * (d0 + d1), dtype=np.float64)


def match_first_pair(rig: StereoRig, uv0: Array, uv1: Array, epipolar_px: float = 2.0) -> tuple[NDArray[np.intp], ...]:
    """Pair measured pixels of camera 0 (N0, 2) and camera 1 (N1, 2) by the epipolar constraint.

    Returns index arrays (i0, i1) of the pairs, ordered by u in camera 0.  Raises :class:`MarkerError`
    when a pairing is ambiguous (another candidate within ``epipolar_px`` of the same line).
    """
    rig.require(2, "marker tracking")
    c0, c1 = rig.cameras
    a, b = c0.undistort_pixels(uv0), c1.undistort_pixels(uv1)
    if len(a) == 0 or len(b) == 0:
        raise MarkerError(f"first frame: {len(a)} marker(s) in camera 0 and {len(b)} in camera 1; need ≥ 1 in each")
    d = epipolar_distance(fundamental_matrix(c0.P, c1.P), a, b)
    within = d <= epipolar_px
    cost = np.where(within, d, 1e6)
    r, c = linear_sum_assignment(cost)
    keep = within[r, c]
    r, c = r[keep], c[keep]
    for i, j in zip(r, c, strict=True):
        if within[i].sum() > 1 or within[:, j].sum() > 1:
            raise MarkerError(
                f"first frame: marker at ({uv0[i, 0]:.1f}, {uv0[i, 1]:.1f}) px in camera 0 lies within "
                f"{epipolar_px} px of the epipolar line of more than one candidate (or shares one): pairing is "
                "ambiguous; give the first pair by hand (initial_uv / --first-match)"
            )
    order = np.argsort(uv0[r, 0])
    return r[order], c[order]


def _predict(frames: list[int], uvs: list[Array], f: int) -> Array:
    """Predicted (2,) pixel at frame f from the measured history (constant acceleration or velocity)."""
    if not frames:
        return np.full(2, np.nan)
    if len(frames) >= 3 and frames[-1] - frames[-3] == 2 and f - frames[-1] <= 3:
        p1, p2, p3 = uvs[-3], uvs[-2], uvs[-1]
        v = p3 - p2
        acc = p3 - 2 * p2 + p1
        k = f - frames[-1]
        return np.asarray(p3 + v * k + 0.5 * acc * k * (k + 1), dtype=np.float64)
    if len(frames) >= 2:
        v = (uvs[-1] - uvs[-2]) / (frames[-1] - frames[-2])
        return np.asarray(uvs[-1] + v * (f - frames[-1]), dtype=np.float64)
    return np.asarray(uvs[-1], dtype=np.float64)


class MarkerTracker:
    """Follow ``n_markers`` markers through frame pairs; call :meth:`process` once per pair.

    ``initial_uv`` (N, 2, 2): the first pair given by hand, [marker, camera, (u, v)] px; it is refined
    in the first frame (the spot nearest each click within ``reacquire_px``).
    """

    def __init__(
        self,
        rig: StereoRig,
        cfg: MarkerConfig = MarkerConfig(),
        n_markers: int | None = None,
        initial_uv: Array | None = None,
    ) -> None:
        rig.require(2, "marker tracking")
        if n_markers is not None and n_markers < 1:
            raise MarkerError(f"marker count {n_markers} must be ≥ 1")
        self.rig, self.cfg, self.n_expected = rig, cfg, n_markers
        self.initial_uv = None if initial_uv is None else np.asarray(initial_uv, dtype=np.float64).reshape(-1, 2, 2)
        self.n = 0
        self.frame = 0
        self._hist: list[list[tuple[list[int], list[Array]]]] = []
        self._reference: list[tuple[float, float]] = []

    # --- first frame --------------------------------------------------------------------------
    def _start(self, images: Sequence[Image]) -> Array:
        cfg = self.cfg
        found = [detect_dots(img, cfg.detector) for img in images]
        good = [m.subset(m.ok) for m in found]
        if self.initial_uv is not None:
            uv = np.full((len(self.initial_uv), 2, 2), np.nan)
            for c in range(2):
                cand = good[c].uv
                for k, click in enumerate(self.initial_uv[:, c]):
                    d = np.hypot(*(cand - click).T) if len(cand) else np.zeros(0)
                    if len(d) == 0 or d.min() > cfg.reacquire_px:
                        raise MarkerError(
                            f"first match: no marker within {cfg.reacquire_px} px of ({click[0]:.1f}, {click[1]:.1f}) "
                            f"px in camera {c}"
                        )
                    uv[k, c] = cand[int(np.argmin(d))]
        else:
            i0, i1 = match_first_pair(self.rig, good[0].uv, good[1].uv, cfg.epipolar_px)
            uv = np.stack([good[0].uv[i0], good[1].uv[i1]], axis=1)
        if self.n_expected is not None and len(uv) != self.n_expected:
            raise MarkerError(
                f"first frame: {len(uv)} marker pair(s) matched, expected {self.n_expected} (--markers); "
                "check exposure and the scene, or give the first pair by hand"
            )
        if len(uv) == 0:
            raise MarkerError("first frame: no marker seen by both cameras")
        self.n = len(uv)
        for c in range(2):
            ok = good[c]
            self._reference.append((float(np.median(ok.sigma)), float(np.median(ok.flux))))
        self._hist = [[([0], [uv[k, c].copy()]) for c in range(2)] for k in range(self.n)]
        return uv

    # --- following frames ---------------------------------------------------------------------
    def _measure_camera(self, c: int, image: Image, f: int) -> tuple[Array, NDArray[np.int8]]:
        cfg = self.cfg
        n = self.n
        pred = np.array([_predict(*self._hist[k][c], f) for k in range(n)])
        last = np.array([self._hist[k][c][0][-1] for k in range(n)])
        lost = f - last > cfg.max_gap_frames
        status = np.full(n, MISSED, dtype=np.int8)
        uv = np.full((n, 2), np.nan)
        sep = cfg.separation()
        d = np.hypot(pred[:, None, 0] - pred[None, :, 0], pred[:, None, 1] - pred[None, :, 1])
        np.fill_diagonal(d, np.inf)
        close = np.any(d < sep, axis=1) & ~lost
        status[close] = CLOSE
        todo = np.flatnonzero(~close & ~lost)
        if len(todo):
            m = refine_dots(image, pred[todo], cfg.detector, consistency=True, reference=self._reference[c])
            off = np.hypot(*(m.uv - pred[todo]).T)
            ok = m.ok & (off <= cfg.gate_px)
            uv[todo[ok]] = m.uv[ok]
        both = np.flatnonzero(np.all(np.isfinite(uv), axis=1))
        if len(both) > 1:
            dd = np.hypot(uv[both, None, 0] - uv[None, both, 0], uv[both, None, 1] - uv[None, both, 1])
            np.fill_diagonal(dd, np.inf)
            clash = both[np.any(dd < 2.0, axis=1)]
            uv[clash] = np.nan
            status[clash] = CLOSE
        if lost.any():
            self._reacquire(c, image, f, uv, lost)
        status[lost & ~np.all(np.isfinite(uv), axis=1)] = LOST
        status[np.all(np.isfinite(uv), axis=1)] = MEASURED
        return uv, status

    def _reacquire(self, c: int, image: Image, f: int, uv: Array, lost: NDArray[np.bool_]) -> None:
        """Take a lost marker back where exactly one free spot lies within ``reacquire_px`` of its last position."""
        cfg = self.cfg
        found = detect_dots(image, cfg.detector)
        cand = found.uv[found.ok]
        taken = uv[np.all(np.isfinite(uv), axis=1)]
        if len(taken) and len(cand):
            dt = np.hypot(cand[:, None, 0] - taken[None, :, 0], cand[:, None, 1] - taken[None, :, 1])
            cand = cand[np.all(dt >= cfg.separation(), axis=1)]
        for k in np.flatnonzero(lost):
            if len(cand) == 0:
                return
            p = self._hist[k][c][1][-1]
            d = np.hypot(*(cand - p).T)
            near = np.flatnonzero(d <= cfg.reacquire_px)
            if len(near) == 1:
                uv[k] = cand[near[0]]
                cand = np.delete(cand, near[0], axis=0)

    def process(self, img0: Image, img1: Image) -> tuple[Array, Array, Array, NDArray[np.int8]]:
        """Track one frame pair; returns xyz (N, 3) mm, residual (N,) px, uv (2, N, 2) px, status (N,)."""
        f = self.frame
        if f == 0:
            uv = self._start([img0, img1])
            uvc = np.transpose(uv, (1, 0, 2)).copy()
            status_c = [np.zeros(self.n, dtype=np.int8)] * 2
        else:
            res = [self._measure_camera(c, img, f) for c, img in enumerate((img0, img1))]
            uvc = np.stack([r[0] for r in res])
            status_c = [r[1] for r in res]
        cams = self.rig.cameras
        ideal = [cams[c].undistort_pixels(np.where(np.isfinite(uvc[c]), uvc[c], 0.0)) for c in range(2)]
        for c in range(2):
            ideal[c][~np.all(np.isfinite(uvc[c]), axis=1)] = np.nan
        xyz, resid = triangulate([cams[0].P, cams[1].P], ideal)
        status = np.maximum(status_c[0], status_c[1]).astype(np.int8)
        bad = np.isfinite(resid) & (resid > self.cfg.max_residual_px)
        status[bad] = RESIDUAL
        for k in range(self.n):
            for c in range(2):
                if np.all(np.isfinite(uvc[c, k])) and not bad[k] and f > 0:
                    frames, uvs = self._hist[k][c]
                    frames.append(f)
                    uvs.append(uvc[c, k].copy())
                    if len(frames) > 4:
                        del frames[0], uvs[0]
        keep = status == MEASURED
        xyz[~keep] = np.nan
        resid = np.where(keep, resid, np.nan)
        uvc[:, bad] = np.nan
        self.frame += 1
        return xyz, resid, uvc, status


def track_markers(
    pairs: Iterable[tuple[Image, Image]],
    rig: StereoRig,
    cfg: MarkerConfig = MarkerConfig(),
    fps: float = 100.0,
    n_markers: int | None = None,
    initial_uv: Array | None = None,
) -> MarkerTracks:
    """Track markers through every (left, right) image pair; see the module notes for the method."""
    if not fps > 0:
        raise MarkerError(f"frame rate {fps} Hz must be > 0 Hz")
    tracker = MarkerTracker(rig, cfg, n_markers=n_markers, initial_uv=initial_uv)
    out = [tracker.process(a, b) for a, b in pairs]
    if not out:
        raise MarkerError("no frame pairs to track")
    return MarkerTracks(
        t_s=np.arange(len(out)) / fps,
        xyz=np.stack([o[0] for o in out]),
        residual_px=np.stack([o[1] for o in out]),
        uv=np.stack([o[2] for o in out]),
        status=np.stack([o[3] for o in out]).astype(np.int8),
        names=[f"M{k}" for k in range(tracker.n)],
    )


def marker_distance(tracks: MarkerTracks, a: int = 0, b: int = 1) -> Array:
    """Distance (T,) mm between markers a and b, e.g. the PTO piston's length; NaN where either is missing."""
    n = tracks.xyz.shape[1]
    if not (0 <= a < n and 0 <= b < n) or a == b:
        raise MarkerError(f"markers {a} and {b} must be two different indices below {n}")
    return np.asarray(np.linalg.norm(tracks.xyz[:, a] - tracks.xyz[:, b], axis=1), dtype=np.float64)
