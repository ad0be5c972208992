"""TRACKS.nc: marker trajectories of a motion-capture run (written by ``tankside wec track``).

Contract (``xarray.open_dataset`` reads it):

* ``x``, ``y``, ``z`` (time, marker) float64 mm, world frame of the calibration, NaN where the marker
  was not measured (raw: no filling or smoothing);
* ``reprojection_px`` (time, marker) float32 RMS reprojection residual of each measured point;
* ``status`` (time, marker) int8 with CF ``flag_values`` / ``flag_meanings`` (0 = measured, 1 = close
  to another marker, 2 = missed, 3 = residual too large, 4 = lost);
* ``u``, ``v`` (time, camera, marker) float64 measured pixels (origin top-left, pixel centres at
  integers), NaN where not measured;
* coordinates ``time`` (s), ``marker`` (index) with ``marker_name``, ``camera`` (0 = left);
* global attributes: ``tankside_version``, ``fps``, ``calibration_sha256`` when known, and the caller's.

Written to a temporary name in the target folder and renamed when complete (atomic).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import netCDF4
import numpy as np
from tankside.pipeline.wec.markers import STATUS, MarkerTracks
from tankside.sessions.errors import OutputError, ProductError
from tankside.sessions.products.nc_lock import NC_LOCK


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("tankside")
    except PackageNotFoundError:  # pragma: no cover - running from a bare checkout
        return "unknown"


def write_tracks(path: str | Path, tracks: MarkerTracks, attrs: dict[str, object] | None = None) -> Path:
    """Write ``tracks`` to ``path`` atomically; returns the path."""
    out = Path(path)
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"{out}: output folder {parent} does not exist")
    T, N = tracks.xyz.shape[:2]
    fd, tmp_name = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        with NC_LOCK, netCDF4.Dataset(tmp, "w", format="NETCDF4") as ds:
            ds.createDimension("time", T)
            ds.createDimension("marker", N)
            ds.createDimension("camera", 2)
            t = ds.createVariable("time", "f8", ("time",))
            t.units, t.long_name = "s", "time since the first frame"
            t[:] = tracks.t_s
            for name, n in (("marker", N), ("camera", 2)):
                ds.createVariable(name, "i4", (name,))[:] = np.arange(n)
            ds["camera"].long_name = "camera index (0 = left, 1 = right)"
            names = ds.createVariable("marker_name", str, ("marker",))
            for i, nm in enumerate(tracks.names):
                names[i] = nm
            for k, axis in enumerate("xyz"):
                v = ds.createVariable(axis, "f8", ("time", "marker"), fill_value=np.nan, zlib=True, complevel=1)
                v.units, v.long_name = "mm", f"marker position {axis.upper()} (raw, unfiltered)"
                v[:] = tracks.xyz[:, :, k]
            r = ds.createVariable("reprojection_px", "f4", ("time", "marker"), fill_value=np.float32(np.nan))
            r.units, r.long_name = "pixel", "RMS reprojection residual of the triangulated marker"
            r[:] = tracks.residual_px.astype(np.float32)
            s = ds.createVariable("status", "i1", ("time", "marker"))
            s.flag_values = np.arange(len(STATUS), dtype=np.int8)
            s.flag_meanings = " ".join(STATUS)
            s[:] = tracks.status
            for k, axis in enumerate("uv"):
                v = ds.createVariable(axis, "f8", ("time", "camera", "marker"), fill_value=np.nan, zlib=True)
                v.units = "pixel"
                v.long_name = f"measured marker pixel {axis} (origin top-left, pixel centres at integers)"
                v[:] = tracks.uv[..., k]
            fps = 1.0 / float(np.median(np.diff(tracks.t_s))) if T > 1 else 0.0
            meta: dict[str, object] = {"tankside_version": _version(), "fps": fps, "product": "marker tracks"}
            meta.update(attrs or {})
            for key, val in meta.items():
                ds.setncattr(key, val if isinstance(val, (int, float, str)) else str(val))
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return out


def read_tracks(path: str | Path) -> MarkerTracks:
    """Read a TRACKS.nc written by :func:`write_tracks`."""
    p = Path(path)
    if not p.is_file():
        raise ProductError(f"{p}: no such tracks file")
    try:
        with NC_LOCK, netCDF4.Dataset(p) as ds:
            for need in ("time", "x", "y", "z", "status", "u", "v"):
                if need not in ds.variables:
                    raise ProductError(f"{p}: variable {need!r} missing; not a TRACKS.nc file")
            ds.set_auto_mask(False)
            xyz = np.stack([np.asarray(ds[a][:], dtype=np.float64) for a in "xyz"], axis=-1)
            uv = np.stack([np.asarray(ds[a][:], dtype=np.float64) for a in "uv"], axis=-1)
            names = [str(n) for n in ds["marker_name"][:]] if "marker_name" in ds.variables else []
            return MarkerTracks(
                t_s=np.asarray(ds["time"][:], dtype=np.float64),
                xyz=xyz,
                residual_px=np.asarray(ds["reprojection_px"][:], dtype=np.float64),
                uv=uv,
                status=np.asarray(ds["status"][:], dtype=np.int8),
                names=names or [f"M{k}" for k in range(xyz.shape[1])],
            )
    except OSError as exc:
        raise ProductError(f"{p}: cannot read as NetCDF ({exc})") from exc
