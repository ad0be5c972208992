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
        trigger start; default: the frame's index / fps).  Every touch of the file holds NC_LOCK."""
        with NC_LOCK:
            self._write(xyz, residual_px, n_detected, n_indexed, n_rejected, time_s)
        self.n += 1

    def _write(self, xyz: NDArray[np.float64], residual_px: NDArray[np.float64], n_detected: NDArray[np.int64],
               n_indexed: int, n_rejected: int, time_s: float | None) -> None:
        i = self.n
        ds = self.ds
        ds["time"][i] = i / self.fps if time_s is None else time_s
        ds["x"][i] = xyz[..., 0]
        ds["y"][i] = xyz[..., 1]
        ds["z"][i] = xyz[..., 2]
        ds["reprojection_px"][i] = residual_px.astype(np.float32)
        ds["n_detected"][i] = int(np.sum(n_detected))
        ds["n_detected_camera"][i] = np.asarray(n_detected, dtype=np.int32)
        ds["n_indexed"][i] = n_indexed
        ds["n_rejected"][i] = n_rejected

    def close(self) -> Path:
        """Finish the file and rename it into place; returns the final path."""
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
