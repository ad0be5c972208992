"""NetCDF readers and writers for reconstructed runs and wave-analysis products.

Run files follow the reconstruction contract (``x, y, z`` (time,row,col) mm, ``time`` s, attrs
``fps`` and ``grid``).  Product files (``PRODUCTS.nc``, ``RAO.nc``) are written atomically: to a
temporary name in the target folder, then renamed, so a crash never leaves a complete-looking file.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from importlib.metadata import version
from pathlib import Path

import numpy as np
import xarray as xr
from tankside.pipeline.stereo.elevation import Elevation
from tankside.pipeline.waves.harmonic import HarmonicFit
from tankside.sessions.errors import ProductError
from tankside.sessions.products.nc_lock import NC_LOCK

_RUN_VARS = ("x", "y", "z")
_DIMS = ("time", "row", "col")


@dataclass
class Run:
    """A reconstructed run in memory: points (T,R,C) mm, time (T,) s."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    t: np.ndarray
    fps: float
    grid: tuple[int, int]
    attrs: dict[str, object] = field(default_factory=dict)
    path: str = ""


def run_from_dataset(ds: xr.Dataset, path: str = "") -> Run:
    """Validate ``ds`` against the reconstruction contract and unpack it."""
    name = path or "dataset"
    for v in _RUN_VARS:
        if v not in ds:
            raise ProductError(f"{name}: variable {v!r} missing (need x, y, z)")
        if tuple(ds[v].dims) != _DIMS:
            raise ProductError(f"{name}: {v} has dims {tuple(ds[v].dims)}, expected {_DIMS}")
    if "time" not in ds.coords:
        raise ProductError(f"{name}: coordinate 'time' missing")
    t = np.asarray(ds["time"].values, dtype=float)
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise ProductError(f"{name}: time must increase strictly over >= 2 frames, got {t.size} frames")
    rows, cols = ds.sizes["row"], ds.sizes["col"]
    grid_attr = str(ds.attrs.get("grid", f"{rows}x{cols}"))
    if grid_attr != f"{rows}x{cols}":
        raise ProductError(f"{name}: grid attribute {grid_attr!r} does not match the data's {rows}x{cols}")
    fps = float(ds.attrs.get("fps", 1.0 / float(np.median(np.diff(t)))))
    arrs = [np.asarray(ds[v].values, dtype=np.float64) for v in _RUN_VARS]
    return Run(arrs[0], arrs[1], arrs[2], t=t, fps=fps, grid=(rows, cols), attrs=dict(ds.attrs), path=path)


def read_run(path: str | os.PathLike[str]) -> Run:
    """Read a reconstruction NetCDF file; :class:`ProductError` names what is wrong."""
    p = Path(path)
    if not p.is_file():
        raise ProductError(f"run file {str(p)!r} not found")
    try:
        with NC_LOCK, xr.open_dataset(p) as ds:
            ds.load()
            return run_from_dataset(ds, str(p))
    except (OSError, ValueError) as exc:
        raise ProductError(f"run file {str(p)!r} is not readable NetCDF: {exc}") from exc


def atomic_write(ds: xr.Dataset, path: str | os.PathLike[str]) -> Path:
    """Write ``ds`` to NetCDF4 at ``path`` through a temporary file and ``os.replace``."""
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise ProductError(f"output folder {str(folder)!r} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    os.close(fd)
    try:
        with NC_LOCK:
            ds.to_netcdf(tmp, format="NETCDF4", engine="netcdf4")
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target


def _src_attrs(run: Run) -> dict[str, str | float]:
    return {
        "source": run.path,
        "source_tankside_version": str(run.attrs.get("tankside_version", "")),
        "calibration_sha256": str(run.attrs.get("calibration_sha256", "")),
        "fps": run.fps,
        "grid": f"{run.grid[0]}x{run.grid[1]}",
    }


def products_dataset(
    run: Run,
    el: Elevation,
    fit: HarmonicFit,
    repaired: np.ndarray | None = None,
    extra_attrs: dict[str, str | float | int] | None = None,
) -> xr.Dataset:
    """Assemble ``PRODUCTS.nc``: η (time,row,col), amplitude, phase, fit_residual, x0, y0, masks."""
    rc = ("row", "col")
    rep = np.zeros(el.eta.shape, dtype=np.int8) if repaired is None else repaired.astype(np.int8)
    ds = xr.Dataset(
        {
            "eta": (_DIMS, el.eta, {"units": "mm", "long_name": "surface elevation above still water"}),
            "amplitude": (rc, fit.amplitude, {"units": "mm", "long_name": "harmonic amplitude"}),
            "phase": (rc, fit.phase, {"units": "rad", "long_name": "phase phi of a cos(2 pi f t - phi)"}),
            "fit_residual": (rc, fit.fit_residual, {"units": "mm", "long_name": "RMS residual of the fit"}),
            "n_samples": (rc, fit.n_samples.astype(np.int32), {"long_name": "samples used by the fit"}),
            "x0": (rc, el.x0, {"units": "mm", "long_name": "mean node position X"}),
            "y0": (rc, el.y0, {"units": "mm", "long_name": "mean node position Y"}),
            "measured": (_DIMS, el.measured.astype(np.int8), {"long_name": "1 where the dot was measured"}),
            "repaired": (_DIMS, rep, {"long_name": "1 where the value was repaired from neighbours"}),
        },
        coords={"time": ("time", run.t, {"units": "s"}), "row": np.arange(run.grid[0]), "col": np.arange(run.grid[1])},
        attrs={
            **_src_attrs(run),
            **{k: v for k, v in el.attrs.items()},
            "freq_hz": fit.freq_hz,
            "window_s": f"{fit.window[0]:g}:{fit.window[1]:g}",
            "tankside_version": version("tankside"),
            "product": "tankside analyze",
            **(extra_attrs or {}),
        },
    )
    return ds


def rao_dataset(rao: dict[str, np.ndarray], attrs: dict[str, str | float | int]) -> xr.Dataset:
    """Assemble ``RAO.nc`` from the arrays of :func:`tankside.pipeline.waves.rao.rao_map` (each (row,col))."""
    rc = ("row", "col")
    units = {
        "rao": "1",
        "phase_shift": "rad",
        "x0": "mm",
        "y0": "mm",
        "amplitude_with": "mm",
        "amplitude_without": "mm",
    }
    shape = rao["rao"].shape
    data = {k: (rc, np.asarray(v), {"units": units.get(k, "1")}) for k, v in rao.items()}
    return xr.Dataset(
        data,
        coords={"row": np.arange(shape[0]), "col": np.arange(shape[1])},
        attrs={**attrs, "tankside_version": version("tankside"), "product": "tankside rao"},
    )


def read_product(path: str | os.PathLike[str], required: tuple[str, ...]) -> xr.Dataset:
    """Open a product file (loaded into memory) and check it holds ``required`` variables."""
    p = Path(path)
    if not p.is_file():
        raise ProductError(f"product file {str(p)!r} not found")
    with NC_LOCK, xr.open_dataset(p) as ds:
        ds.load()
    missing = [v for v in required if v not in ds]
    if missing:
        raise ProductError(f"{str(p)!r} lacks variables {missing}")
    return ds
