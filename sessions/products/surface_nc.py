"""NetCDF4 file of a reconstructed run: raw grid-point positions over time.

Contract (scripts and later stages rely on it; ``xarray.open_dataset`` reads it):

* variables ``x``, ``y``, ``z`` (time, row, col) float64 mm in the calibration's world frame, NaN where a
  dot was not measured — raw positions: no reference plane, smoothing or filling;
* ``reprojection_px`` (time, row, col) float32, the RMS reprojection residual of each measured point;
* coordinates ``time`` (s, from the frame rate), ``row``, ``col`` (grid indices), ``camera`` (0 = left);
* per-frame counts ``n_detected`` (time) dots detected in both cameras together, ``n_detected_camera``
  (time, camera), ``n_indexed`` (time) grid nodes measured in 3D, ``n_rejected`` (time) candidates
  rejected by the quality tests, index checks or the triangulation residual;
* global attributes: ``tankside_version``, ``calibration_sha256``, ``fps``, ``grid`` ("ROWSxCOLS"), the
  grid model and the detector settings.

The file is written frame by frame to a temporary name in the same folder and renamed when complete,
so memory stays bounded and a failed run leaves no ``OUT.nc`` behind.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from types import TracebackType

import netCDF4
import numpy as np
from numpy.typing import NDArray
from tankside.sessions.errors import OutputError
from tankside.sessions.products.nc_lock import NC_LOCK


class SurfaceWriter:
    """Stream reconstructed frames into ``path`` (atomic: renamed into place by :meth:`close`)."""

    BATCH = 16

    def __init__(self, path: str | Path, rows: int, cols: int, fps: float, attrs: dict[str, object]) -> None:
        self.path = Path(path)
        if fps <= 0:
            raise OutputError(f"frame rate {fps} Hz must be > 0")
        parent = self.path.parent if str(self.path.parent) else Path(".")
        if not parent.is_dir():
            raise OutputError(f"{self.path}: output folder {parent} does not exist")
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=parent)
        os.close(fd)
        self.tmp = Path(tmp)
        self.fps = float(fps)
        self.n = 0
        # Frames are written BATCH at a time (one slice write per variable instead of nine per frame; ≈ 3 ms of
        # CPU a frame at 27 × 50 before): the file is a temporary until close(), so nobody sees the batching.
        b = self.BATCH
        self._xyz = np.empty((b, rows, cols, 3))
        self._res = np.empty((b, rows, cols), dtype=np.float32)
        self._t = np.empty(b)
        self._counts = np.empty((b, 5), dtype=np.int32)  # detected (both), detected cam 0, cam 1, indexed, rejected
        self._k = 0
        with NC_LOCK:
            self._create(rows, cols, attrs)

    def _create(self, rows: int, cols: int, attrs: dict[str, object]) -> None:
        self.ds = netCDF4.Dataset(self.tmp, "w", format="NETCDF4")
        ds = self.ds
        ds.createDimension("time", None)
        ds.createDimension("row", rows)
        ds.createDimension("col", cols)
        ds.createDimension("camera", 2)
        t = ds.createVariable("time", "f8", ("time",))
        t.units = "s"
        t.long_name = "time since the first frame"
        for name, n in (("row", rows), ("col", cols), ("camera", 2)):
            v = ds.createVariable(name, "i4", (name,))
            v[:] = np.arange(n)
        ds["row"].long_name = "projected grid row (increases towards +Y)"
        ds["col"].long_name = "projected grid column (increases towards +X)"
        ds["camera"].long_name = "camera index (0 = left, 1 = right)"
        chunks = (1, rows, cols)
        for name, long in (("x", "X along the flume"), ("y", "Y across the flume"), ("z", "Z up")):
            v = ds.createVariable(
                name, "f8", ("time", "row", "col"), fill_value=np.nan, zlib=True, complevel=1, chunksizes=chunks
            )
            v.units = "mm"
            v.long_name = f"measured dot position, {long} (raw, unfiltered)"
        r = ds.createVariable(
            "reprojection_px",
            "f4",
            ("time", "row", "col"),
            fill_value=np.float32(np.nan),
            zlib=True,
            complevel=1,
            chunksizes=chunks,
        )
        r.units = "pixel"
        r.long_name = "RMS reprojection residual of the triangulated point"
        for name, dims, long in (
            ("n_detected", ("time",), "dots detected, both cameras together"),
            ("n_detected_camera", ("time", "camera"), "dots detected per camera"),
            ("n_indexed", ("time",), "grid nodes measured in 3D"),
            ("n_rejected", ("time",), "candidates rejected (quality, index or residual tests)"),
        ):
            v = ds.createVariable(name, "i4", dims)
            v.long_name = long
        ds.Conventions = "CF-1.8"
        ds.title = "Tankside stereo reconstruction (raw grid-point positions)"
        ds.fps = self.fps
        ds.grid = f"{rows}x{cols}"
        for k, val in attrs.items():
            ds.setncattr(k, val if isinstance(val, (int, float, str, np.ndarray)) else str(val))

    def append(
        self,
        xyz: NDArray[np.float64],
        residual_px: NDArray[np.float64],
        n_detected: NDArray[np.int64],
        n_indexed: int,
        n_rejected: int,
        time_s: float | None = None,
    ) -> None:
        """Write one frame: xyz (rows, cols, 3) mm, residual (rows, cols) px, counts; ``time_s`` (s from the
        trigger start; default: the frame's index / fps).  Frames are buffered and written :attr:`BATCH` at a time;
        every touch of the file holds NC_LOCK."""
        k = self._k
        self._xyz[k] = xyz
        self._res[k] = residual_px
        self._t[k] = self.n / self.fps if time_s is None else time_s
        det = np.asarray(n_detected, dtype=np.int64).reshape(-1)
        self._counts[k] = (int(det.sum()), int(det[0]), int(det[1]) if len(det) > 1 else 0, n_indexed, n_rejected)
        self._k += 1
        self.n += 1
        if self._k == self.BATCH:
            self._flush()

    def _flush(self) -> None:
        k = self._k
        if k == 0:
            return
        i = self.n - k
        with NC_LOCK:
            ds = self.ds
            ds["time"][i : i + k] = self._t[:k]
            ds["x"][i : i + k] = self._xyz[:k, ..., 0]
            ds["y"][i : i + k] = self._xyz[:k, ..., 1]
            ds["z"][i : i + k] = self._xyz[:k, ..., 2]
            ds["reprojection_px"][i : i + k] = self._res[:k]
            ds["n_detected"][i : i + k] = self._counts[:k, 0]
            ds["n_detected_camera"][i : i + k] = self._counts[:k, 1:3]
            ds["n_indexed"][i : i + k] = self._counts[:k, 3]
            ds["n_rejected"][i : i + k] = self._counts[:k, 4]
        self._k = 0

    def close(self) -> Path:
        """Finish the file and rename it into place; returns the final path."""
        self._flush()
        with NC_LOCK:
            self.ds.close()
        os.replace(self.tmp, self.path)
        return self.path

    def abort(self) -> None:
        """Discard the partial file."""
        try:
            with NC_LOCK:
                self.ds.close()
        except (RuntimeError, OSError):
            pass
        self.tmp.unlink(missing_ok=True)

    def __enter__(self) -> SurfaceWriter:
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None) -> None:
        if et is None:
            self.close()
        else:
            self.abort()
