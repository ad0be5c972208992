"""Frame pair → 3D grid points: detect both → index → triangulate, tracking dots through a run.

:class:`Reconstructor` is the per-run state machine.  On the first pair (or when a camera loses most of
its dots) it detects dots in the whole frame and fits the grid model (:mod:`.grid`); on every later pair
it measures each grid node in a small window around where that node was in the previous frame (dots move
a pixel or two between frames at 100 fps), verifies the node's index against the grid model, and
triangulates.  Output arrays are (rows, cols, …) with NaN where a node was not measured; nothing is
filled here.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.errors import GridError, PipelineError
from tankside.pipeline.stereo.camera import StereoRig
from tankside.pipeline.stereo.detection import DetectorConfig, DotMeasurements, detect_dots, refine_dots
from tankside.pipeline.stereo.grid import GridModel, assign_nodes, fit_grid
from tankside.pipeline.stereo.triangulation import triangulate
from tankside.pipeline.types import Array, Image

T = TypeVar("T")
QUALITY_REJECT = (2, 4, 5, 6, 7, 8)  # saturated, size, flux, shape, duplicate, moved
_REJECT = np.zeros(256, dtype=bool)
_REJECT[list(QUALITY_REJECT)] = True


def _n_quality_rejected(reason: NDArray[np.int8]) -> int:
    return int(np.count_nonzero(_REJECT[reason.astype(np.uint8)]))


@dataclass(frozen=True)
class ReconstructionConfig:
    """Settings of one run's reconstruction.

    Attributes:
        rows, cols: projected grid dimensions (rows ≠ cols).
        z0_mm: height of the plane the dots are indexed on (the still water level, world Z).
        tracking: measure dots around their previous positions (False: full detection every frame).
        max_reprojection_px: a triangulated point whose RMS reprojection residual exceeds this is rejected.
        index_tolerance: max distance of a dot to its node, in grid spacings, for it to be indexed.
        allow_partial_grid: accept a first frame that does not show the whole grid.
        lost_after_frames: frames a node may be missing before its search falls back to the grid model.
        threads: worker threads for the two cameras' detection (1 = none).
        refine_triangulation: Gauss–Newton refinement of each point's reprojection error after the linear
            solution.  Off by default: on the default rig it moves points by < 0.001 mm at the noise level
            of the measurement (and by 0.01 mm at 0.5 px noise, measured), for 1.8 ms a pair; turn it on for
            strongly unequal or wide-angle views.
        max_neighbour_sigma: a point whose Z departs from the quadratic surface through its neighbours (±2 nodes,
            itself left out) by more than this many robust σ of the frame's departures, and by more than
            ``neighbour_floor_mm``, is not kept as measured (a dot biased by a dust shadow, a bubble's halo or
            glare that the detector's own tests let through); 0 = off.
    """

    rows: int = 27
    cols: int = 50
    z0_mm: float = 0.0
    detector: DetectorConfig = field(default_factory=DetectorConfig)
    tracking: bool = True
    max_reprojection_px: float = 1.0
    index_tolerance: float = 0.3
    allow_partial_grid: bool = False
    lost_after_frames: int = 3
    threads: int = 2
    refine_triangulation: bool = False
    max_neighbour_sigma: float = 3.5
    neighbour_floor_mm: float = 0.05


@dataclass
class FrameResult:
    """Reconstruction of one frame pair.

    xyz (rows, cols, 3) mm world, NaN = not measured; residual_px (rows, cols) RMS reprojection error;
    uv (n_cams, rows, cols, 2) measured pixel positions (NaN where not indexed);
    n_detected (n_cams,) dots accepted by the detector; n_indexed nodes triangulated and kept;
    n_rejected candidates rejected (quality tests, index conflicts, triangulation residual, neighbour
    consistency); n_inconsistent of them triangulated but unlike their neighbours (see
    ``ReconstructionConfig.max_neighbour_sigma``);
    timings seconds per stage.
    """

    xyz: Array
    residual_px: Array
    uv: Array
    n_detected: NDArray[np.int64]
    n_indexed: int
    n_rejected: int
    timings: dict[str, float]
    acquired: bool = False
    n_inconsistent: int = 0


class Reconstructor:
    """Stateful reconstruction of a run from a calibrated two-camera rig."""

    def __init__(self, rig: StereoRig, config: ReconstructionConfig = ReconstructionConfig()) -> None:
        rig.require(2)
        self.rig = rig
        self.cfg = config
        self.model: GridModel | None = None
        n = config.rows * config.cols
        self.last_uv = [np.full((n, 2), np.nan) for _ in range(2)]
        self.missing = [np.zeros(n, dtype=np.int64) for _ in range(2)]
        self.model_uv: list[Array] = []
        self.reference: list[tuple[float, float] | None] = [None, None]
        # Ideal pixels → still-water plane of each camera, and plane → lattice (set by acquire).
        self._plane_inv = [np.linalg.inv(rig[k].plane_homography(config.z0_mm)) for k in range(2)]
        self._lattice_inv = np.eye(3)
        self._P = [np.ascontiguousarray(rig[k].P, dtype=np.float64) for k in range(2)]
        # (K, k1…s4) of each camera's compiled undistortion; None without distortion or for a tilted model
        self._distortion = [rig[k].kernel_distortion() for k in range(2)]
        self._loo_filter: tuple[Array, Array] | None = None
        # the detector's kernel arguments per (camera, image dtype, reference): made once, not per frame
        self._detector_cache: dict[tuple[int, str, tuple[float, float] | None], tuple[Array, Array, Array]] = {}
        #: track with the fused kernels where a camera has no distortion (False: the step-by-step reference path)
        self.compiled_tracking = True
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="camera1") if config.threads > 1 else None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False)
            self._pool = None

    def __enter__(self) -> Reconstructor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- stages ------------------------------------------------------------------------------
    def acquire(self, images: Sequence[Image]) -> None:
        """Detect dots in whole frames and fit the grid model (the first frame of a run: still water)."""
        meas = self._map(lambda k: detect_dots(images[k], self.cfg.detector))
        xy = []
        for k, m in enumerate(meas):
            xy.append(self.rig[k].pixels_to_plane(m.uv[m.ok], self.cfg.z0_mm))
            good = m.ok
            if good.sum() >= 5:
                self.reference[k] = (float(np.median(m.sigma[good])), float(np.median(m.flux[good])))
        primary = int(np.argmax([len(p) for p in xy]))
        self.model = fit_grid(
            xy[primary], self.cfg.rows, self.cfg.cols, self.cfg.allow_partial_grid, extra=xy[1 - primary]
        )
        self._lattice_inv = np.ascontiguousarray(np.linalg.inv(self.model.H))
        nodes = self.model.node_xy().reshape(-1, 2)
        pts = np.column_stack([nodes, np.full(len(nodes), self.cfg.z0_mm)])
        self.model_uv = [self.rig[k].project(pts) for k in range(2)]
        for k in range(2):
            self.last_uv[k][:] = np.nan
            self.missing[k][:] = 0
        self._acquired_meas = meas

    def _map(self, fn: Callable[[int], T]) -> list[T]:
        """fn(0), fn(1): camera 1 on the worker thread while the calling thread does camera 0 (one hand-over
        per pair; the compiled kernels release the GIL, so the two run at once)."""
        if self._pool is None:
            return [fn(0), fn(1)]
        other = self._pool.submit(fn, 1)
        first = fn(0)
        return [first, other.result()]

    def _index_full(self, k: int, m: DotMeasurements) -> tuple[Array, Array, int]:
        """Node pixel positions (n, 2) from a full-frame detection; returns them, the same nodes' ideal
        (undistorted) pixels (n, 2) and the rejected count."""
        assert self.model is not None
        n = self.cfg.rows * self.cfg.cols
        out = np.full((n, 2), np.nan)
        out_ideal = np.full((n, 2), np.nan)
        uv = m.uv[m.ok]
        ideal = self.rig[k].undistort_pixels(uv)
        row, col, _ = assign_nodes(
            self.model, self.rig[k].pixels_to_plane(ideal, self.cfg.z0_mm, undistort=False), self.cfg.index_tolerance
        )
        hit = row >= 0
        at = row[hit] * self.cfg.cols + col[hit]
        out[at] = uv[hit]
        out_ideal[at] = ideal[hit]
        rejected = _n_quality_rejected(m.reason) + int((~hit).sum())
        return out, out_ideal, rejected

    def _track(self, k: int, image: Image) -> tuple[Array, Array, int, int, float]:
        """Measure every node in a window at its predicted position.

        Returns node uv (n, 2), their ideal (undistorted) pixels (n, 2), dots detected, candidates rejected
        and the seconds spent verifying indices.
        """
        from tankside.pipeline.stereo.kernels import plane_lattice

        assert self.model is not None
        cam = self.rig[k]
        w, h = cam.image_size if cam.image_size is not None else (image.shape[1], image.shape[0])
        if cam.dist is None and self.compiled_tracking:  # ideal pixels = measured: two compiled calls
            return self._track_compiled(k, image, w, h)
        pred = np.where(np.isfinite(self.last_uv[k]), self.last_uv[k], self.model_uv[k])
        half = self.cfg.detector.window // 2
        sel = np.flatnonzero(
            (pred[:, 0] >= half) & (pred[:, 0] < w - half) & (pred[:, 1] >= half) & (pred[:, 1] < h - half)
        )
        m = refine_dots(image, pred[sel], self.cfg.detector, reference=self.reference[k])
        t_index = time.perf_counter()
        ok = m.ok
        nodes = sel[ok]
        uv = m.uv[ok]
        ideal = np.ascontiguousarray(cam.undistort_pixels(uv))
        # ideal pixels → still-water plane → lattice (col, row): Camera.pixels_to_plane then GridModel.lattice
        lat = plane_lattice(ideal, self._plane_inv[k], self._lattice_inv)
        lat[:, 0] -= nodes % self.cfg.cols
        lat[:, 1] -= nodes // self.cfg.cols
        verified = np.hypot(lat[:, 0], lat[:, 1]) < self.cfg.index_tolerance
        out = np.full_like(self.last_uv[k], np.nan)
        out_ideal = np.full_like(self.last_uv[k], np.nan)
        at = nodes[verified]
        out[at] = uv[verified]
        out_ideal[at] = ideal[verified]
        rejected = _n_quality_rejected(m.reason) + int((~verified).sum())
        return out, out_ideal, int(ok.sum()), rejected, time.perf_counter() - t_index

    def _track_compiled(self, k: int, image: Image, w: int, h: int) -> tuple[Array, Array, int, int, float]:
        """:meth:`_track` for a camera without lens distortion: prediction, windows, consistency, index check
        and output in :func:`.kernels.track_windows` and :func:`.kernels.verify_nodes` (same arithmetic)."""
        from tankside.pipeline.stereo.detection import _check_image, _detector_arrays
        from tankside.pipeline.stereo.kernels import track_windows, verify_nodes

        _check_image(image)
        det = self.cfg.detector
        prm, ref, cons = _detector_arrays(image, det, self.reference[k])
        sel, m = track_windows(
            np.ascontiguousarray(image), self.last_uv[k], self.model_uv[k], int(w), int(h), int(det.window),
            int(det.iterations), prm, ref, cons,
        )  # fmt: skip
        t_index = time.perf_counter()
        out, n_ok, rejected = verify_nodes(
            sel, m[0], m[5], self._plane_inv[k], self._lattice_inv, int(self.cfg.cols),
            float(self.cfg.index_tolerance), len(self.last_uv[k]), _REJECT,
        )  # fmt: skip
        return out, out, int(n_ok), int(rejected), time.perf_counter() - t_index

    def _neighbour_filters(self) -> tuple[Array, Array]:
        """The leave-one-out filters of the neighbour-consistency check (±2 nodes), made once."""
        if self._loo_filter is None:
            from tankside.pipeline.stereo.kernels import full_neighbourhood_filter

            h, v = full_neighbourhood_filter(2)
            self._loo_filter = (np.asarray(h), np.asarray(v))
        return self._loo_filter

    def _drop_inconsistent(self, xyz: Array, resid: Array) -> int:
        """NaN the points (n, 3) that depart from their neighbours' surface (in place); returns how many."""
        if self.cfg.max_neighbour_sigma <= 0:
            return 0
        from tankside.pipeline.stereo.kernels import neighbour_outliers

        z = xyz[:, 2].reshape(self.cfg.rows, self.cfg.cols)
        bad, _ = neighbour_outliers(
            np.ascontiguousarray(z), 2, float(self.cfg.max_neighbour_sigma), 2.5, float(self.cfg.neighbour_floor_mm),
            *self._neighbour_filters(),
        )  # fmt: skip
        flat = np.asarray(bad).reshape(-1)
        xyz[flat] = np.nan
        resid[flat] = np.nan
        return int(flat.sum())

    def _fused_pair(self) -> bool:
        """Whether a tracked pair can take :meth:`_process_fused`: compiled tracking, linear triangulation, and each
        camera without lens distortion or with a model the compiled undistortion handles (not tilted)."""
        return (
            self.cfg.tracking
            and self.compiled_tracking
            and not self.cfg.refine_triangulation
            and all(self.rig[k].dist is None or self._distortion[k] is not None for k in range(2))
        )

    def _process_fused(self, images: Sequence[Image]) -> FrameResult:
        """A tracked pair in three compiled calls: :func:`.kernels.track_camera` per camera (windows, consistency,
        index check; :func:`.kernels.track_camera_distorted` undistorts in the call for a camera with distortion;
        camera 1 on the worker thread) and :func:`.kernels.finish_pair_checked_ideal` (last positions, missing
        counts, triangulation, residual gate, neighbour check) — the same arithmetic as the step-by-step path of
        :meth:`process`.
        The index check is inside the tracking call, so its time is counted in ``detect`` (``index`` = 0)."""
        from tankside.pipeline.stereo.camera import UNDISTORT_EPS_PX, UNDISTORT_MAX_ITER
        from tankside.pipeline.stereo.detection import _check_image, _detector_arrays
        from tankside.pipeline.stereo.kernels import finish_pair_checked_ideal, track_camera, track_camera_distorted

        cfg = self.cfg
        det = cfg.detector
        n = cfg.rows * cfg.cols
        uv = np.full((2, n, 2), np.nan)
        ideal = [uv[k] if self._distortion[k] is None else np.full((n, 2), np.nan) for k in range(2)]
        # Every argument is prepared here, so camera 1's worker thread runs only the compiled call (no Python work
        # on it competing with this thread for the GIL).
        calls = []
        for k in range(2):
            image = images[k]
            _check_image(image)
            cam = self.rig[k]
            w, h = cam.image_size if cam.image_size is not None else (image.shape[1], image.shape[0])
            key = (k, image.dtype.str, self.reference[k])
            arrays = self._detector_cache.get(key)
            if arrays is None:
                arrays = self._detector_cache[key] = _detector_arrays(image, det, self.reference[k])
            prm, ref, cons = arrays
            args = (
                np.ascontiguousarray(image), self.last_uv[k], self.model_uv[k], int(w), int(h), int(det.window),
                int(det.iterations), prm, ref, cons, self._plane_inv[k], self._lattice_inv, int(cfg.cols),
                float(cfg.index_tolerance), _REJECT,
            )  # fmt: skip
            dist = self._distortion[k]
            if dist is None:  # ideal pixels = measured
                calls.append((track_camera, (*args, uv[k])))
            else:  # undistorted in the call: measured pixels into uv[k], ideal ones into ideal[k]
                calls.append(
                    (track_camera_distorted, (*args, *dist, UNDISTORT_MAX_ITER, UNDISTORT_EPS_PX, uv[k], ideal[k]))
                )

        def camera(k: int) -> tuple[int, int, int, int]:
            fn, a = calls[k]
            return fn(*a)

        timings = {"detect": 0.0, "index": 0.0, "triangulate": 0.0, "acquire": 0.0}
        t1 = time.perf_counter()
        counts = self._map(camera)
        timings["detect"] = time.perf_counter() - t1
        detected = np.array([c[0] for c in counts], dtype=np.int64)
        rejected = int(counts[0][1]) + int(counts[1][1])
        for k, (_, _, found, prev) in enumerate(counts):
            if prev >= 12 and found < 0.5 * prev:
                t3 = time.perf_counter()  # lost most dots: re-detect this camera in the whole frame
                m = detect_dots(images[k], det)
                uv[k], full_ideal, _ = self._index_full(k, m)  # (the tracking's rejections stay counted, as in process)
                if self._distortion[k] is not None:
                    ideal[k] = full_ideal  # (without distortion ideal[k] is a view of uv[k])
                detected[k] = int(m.ok.sum())
                timings["acquire"] += time.perf_counter() - t3
        t4 = time.perf_counter()
        xyz = np.empty((n, 3))
        resid = np.empty(n)
        kept, bad, inconsistent = finish_pair_checked_ideal(
            uv[0], uv[1], ideal[0], ideal[1], self.last_uv[0], self.last_uv[1], self.missing[0], self.missing[1],
            int(cfg.lost_after_frames), self._P[0], self._P[1], float(cfg.max_reprojection_px), xyz, resid,
            int(cfg.rows), int(cfg.cols), 2, float(cfg.max_neighbour_sigma), 2.5, float(cfg.neighbour_floor_mm),
            *self._neighbour_filters(),
        )  # fmt: skip
        timings["triangulate"] = time.perf_counter() - t4
        shape = (cfg.rows, cfg.cols)
        return FrameResult(
            xyz=xyz.reshape(*shape, 3),
            residual_px=resid.reshape(shape),
            uv=uv.reshape(2, *shape, 2),
            n_detected=detected,
            n_indexed=int(kept) - inconsistent,
            n_rejected=int(rejected + bad) + inconsistent,
            timings=timings,
            acquired=False,
            n_inconsistent=inconsistent,
        )

    def process(self, images: Sequence[Image]) -> FrameResult:
        """Reconstruct one frame pair (images[0] = left/camera 0, images[1] = right/camera 1)."""
        if len(images) != 2:
            raise PipelineError(f"a frame pair needs 2 images, got {len(images)}")
        for k, img in enumerate(images):
            size = self.rig[k].image_size
            if size is not None and (img.shape[1], img.shape[0]) != tuple(size):
                raise PipelineError(
                    f"camera {k} image is {img.shape[1]}x{img.shape[0]} px, calibration says {size[0]}x{size[1]}"
                )
        if self.model is not None and self._fused_pair():
            return self._process_fused(images)
        timings = {"detect": 0.0, "index": 0.0, "triangulate": 0.0, "acquire": 0.0}
        acquired = False
        t0 = time.perf_counter()
        if self.model is None:
            self.acquire(images)
            acquired = True
            timings["acquire"] = time.perf_counter() - t0
        node_uv: list[Array] = [np.empty(0), np.empty(0)]
        node_ideal: list[Array] = [np.empty(0), np.empty(0)]
        detected = np.zeros(2, dtype=np.int64)
        rejected = 0
        if acquired or not self.cfg.tracking:
            t1 = time.perf_counter()
            meas = self._acquired_meas if acquired else self._map(lambda k: detect_dots(images[k], self.cfg.detector))
            t2 = time.perf_counter()
            for k in range(2):
                node_uv[k], node_ideal[k], rej = self._index_full(k, meas[k])
                detected[k] = int(meas[k].ok.sum())
                rejected += rej
            if not acquired:
                timings["detect"] = t2 - t1
            timings["index"] = time.perf_counter() - t2
        else:
            t1 = time.perf_counter()
            results = self._map(lambda k: self._track(k, images[k]))
            elapsed = time.perf_counter() - t1
            timings["index"] = sum(r[4] for r in results) / len(results)
            timings["detect"] = elapsed - timings["index"]
            for k in range(2):
                node_uv[k], node_ideal[k], detected[k], rej, _ = results[k]
                rejected += rej
                prev = int(np.isfinite(self.last_uv[k][:, 0]).sum())
                if prev >= 12 and np.isfinite(node_uv[k][:, 0]).sum() < 0.5 * prev:
                    t3 = time.perf_counter()  # lost most dots: re-detect this camera in the whole frame
                    m = detect_dots(images[k], self.cfg.detector)
                    node_uv[k], node_ideal[k], rej = self._index_full(k, m)
                    detected[k] = int(m.ok.sum())
                    timings["acquire"] += time.perf_counter() - t3
        for k in range(2):
            found = np.isfinite(node_uv[k][:, 0])
            self.missing[k] = np.where(found, 0, self.missing[k] + 1)
            keep_old = ~found & (self.missing[k] < self.cfg.lost_after_frames)
            self.last_uv[k] = np.where(found[:, None], node_uv[k], np.where(keep_old[:, None], self.last_uv[k], np.nan))
        t4 = time.perf_counter()
        both = np.isfinite(node_uv[0][:, 0]) & np.isfinite(node_uv[1][:, 0])
        idx = np.flatnonzero(both)
        ideal = [node_ideal[k][idx] for k in range(2)]
        X, res = triangulate([self.rig[0].P, self.rig[1].P], ideal, refine=self.cfg.refine_triangulation)
        bad = ~(res <= self.cfg.max_reprojection_px)
        rejected += int(bad.sum())
        n = self.cfg.rows * self.cfg.cols
        xyz = np.full((n, 3), np.nan)
        resid = np.full(n, np.nan)
        xyz[idx[~bad]] = X[~bad]
        resid[idx[~bad]] = res[~bad]
        inconsistent = self._drop_inconsistent(xyz, resid)
        rejected += inconsistent
        timings["triangulate"] = time.perf_counter() - t4
        shape = (self.cfg.rows, self.cfg.cols)
        uv = np.stack([u.reshape(*shape, 2) for u in node_uv])
        return FrameResult(
            xyz=xyz.reshape(*shape, 3),
            residual_px=resid.reshape(shape),
            uv=uv,
            n_detected=detected,
            n_indexed=int((~bad).sum()) - inconsistent,
            n_rejected=rejected,
            timings=timings,
            acquired=acquired,
            n_inconsistent=inconsistent,
        )


__all__ = ["FrameResult", "GridError", "ReconstructionConfig", "Reconstructor"]
