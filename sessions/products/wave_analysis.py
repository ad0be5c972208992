"""Run-level wave analyses: file in, product dataset out (used by the CLI, the web and the bench).

Each function validates everything before anything is written; writing is left to
:func:`write` (atomic).  Units mm, s, Hz, rad.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np
import xarray as xr
from tankside.pipeline.errors import AnalysisError
from tankside.pipeline.stereo.elevation import Elevation, compute_elevation
from tankside.pipeline.waves.harmonic import check_window, harmonic_fit
from tankside.pipeline.waves.rao import rao_map
from tankside.pipeline.waves.reflection import neighbourhood_repair, phase_aligned_superposition, reflection_times
from tankside.pipeline.waves.spectra import spectral_parameters, welch_spectrum
from tankside.sessions.errors import ProductError
from tankside.sessions.products.datasets import (
    Run,
    atomic_write,
    products_dataset,
    rao_dataset,
    read_product,
    read_run,
    run_from_dataset,
)
from tankside.sessions.products.nc_lock import NC_LOCK


def write(ds: xr.Dataset, path: str | os.PathLike[str]) -> Path:
    """Atomically write a product dataset."""
    return atomic_write(ds, path)


def check_figure_path(path: Path) -> None:
    """Refuse figure names whose type matplotlib would not write as PNG or SVG."""
    if path.suffix.lower() not in (".png", ".svg"):
        raise ProductError(f"figure {str(path)!r} must end in .png or .svg")
    if not path.parent.is_dir():
        raise ProductError(f"figure folder {str(path.parent)!r} does not exist")


def default_window(
    run: Run, freq_hz: float, still_frames: int, flume_length_mm: float | None, depth_mm: float | None, t_start_s: float
) -> tuple[float, float]:
    """Reflection-free window for the node footprint when the flume is described, else the record
    after the still frames; clipped to the record."""
    t = run.t
    t_after = float(t[min(still_frames, t.size - 1)])
    if flume_length_mm is None or depth_mm is None:
        return t_after, float(t[-1])
    x0 = np.nanmean(run.x, axis=0)
    rt = reflection_times(
        flume_length_mm, max(0.0, float(np.nanmin(x0))), float(np.nanmax(x0)), depth_mm, freq_hz, t_start_s=t_start_s
    )
    w0, w1 = max(rt.window_s[0], t_after), min(rt.window_s[1], float(t[-1]))
    if w1 - w0 < 1.0 / freq_hz:
        raise AnalysisError(
            f"reflection-free window {rt.window_s[0]:.3g}:{rt.window_s[1]:.3g} s leaves "
            f"{max(0.0, w1 - w0):.3g} s inside the record {t[0]:g}:{t[-1]:g} s after the still frames, "
            f"less than one period {1.0 / freq_hz:.3g} s"
        )
    return w0, w1


def elevation_of(
    run: Run,
    still_frames: int = 50,
    still_tolerance_mm: float = 0.5,
    detrend: str = "still",
    sigma_t: float = 0.0,
    sigma_xy: float = 0.0,
) -> Elevation:
    """η of a run (see :func:`tankside.pipeline.stereo.elevation.compute_elevation`)."""
    return compute_elevation(
        run.x,
        run.y,
        run.z,
        run.t,
        still_frames=still_frames,
        still_tolerance_mm=still_tolerance_mm,
        detrend=detrend,
        sigma_t_frames=sigma_t,
        sigma_xy_nodes=sigma_xy,
    )


def analyze_run(
    run: Run,
    freq_hz: float,
    still_frames: int = 50,
    window: tuple[float, float] | None = None,
    still_tolerance_mm: float = 0.5,
    detrend: str = "still",
    sigma_t: float = 0.0,
    sigma_xy: float = 0.0,
    flume_length_mm: float | None = None,
    depth_mm: float | None = None,
    t_start_s: float = 0.0,
    superpose: int = 1,
    repair_threshold_mm: float | None = None,
) -> xr.Dataset:
    """PRODUCTS dataset of a regular-wave run (η, amplitude, phase, residual, positions, masks)."""
    check_window(run.t, window, freq_hz)  # frequency and explicit window first: cheapest checks
    if window is None:
        window = default_window(run, freq_hz, still_frames, flume_length_mm, depth_mm, t_start_s)
    el = elevation_of(run, still_frames, still_tolerance_mm, detrend, sigma_t, sigma_xy)
    extra: dict[str, str | float | int] = {"superposition_copies": superpose}
    if superpose > 1:
        el.eta = phase_aligned_superposition(el.eta, run.fps, freq_hz, superpose)
        extra["superposition"] = (
            f"mean of {superpose} copies shifted by floor(fs/f) = {int(np.floor(run.fps / freq_hz))} frames (eq. 2.39)"
        )
    repaired = None
    if repair_threshold_mm is not None:
        el.eta, repaired = neighbourhood_repair(el.eta, repair_threshold_mm)
        extra["repair"] = f"3x3 neighbour mean where |eta - median| > {repair_threshold_mm:g} mm or NaN"
    if flume_length_mm is not None and depth_mm is not None:
        extra["flume_length_mm"], extra["depth_mm"] = flume_length_mm, depth_mm
    fit = harmonic_fit(el.eta, run.t, freq_hz, window)
    return products_dataset(run, el, fit, repaired, extra)


def analyze_file(path: str | os.PathLike[str], freq_hz: float, **kw: object) -> xr.Dataset:
    """:func:`analyze_run` on a run file."""
    return analyze_run(read_run(path), freq_hz, **kw)  # type: ignore[arg-type]


def parse_outline(text: str | None) -> np.ndarray | None:
    """'x,y;x,y;...' (mm) → (N, 2) polygon, N >= 3."""
    if text is None:
        return None
    try:
        pts = np.array([[float(v) for v in p.split(",")] for p in text.split(";") if p.strip()])
    except ValueError as exc:
        raise ProductError(f"outline {text!r} must read 'x,y;x,y;...' in mm") from exc
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 3:
        raise ProductError(f"outline {text!r} needs >= 3 points of 2 coordinates (mm)")
    return pts


#: What a products file (``PRODUCTS.nc`` of :func:`analyze_run`) holds that an RAO needs.
FIT_VARIABLES = ("amplitude", "phase", "x0", "y0")


def _fitted(
    path: str | os.PathLike[str], freq_hz: float, window: tuple[float, float] | None, still_frames: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, str]:
    """(amplitude mm, phase rad, x0 mm, y0 mm, window "t0:t1" s) of one run at ``freq_hz``: taken from a
    products file as it is (its own fit), or fitted here from a run file."""
    try:
        with NC_LOCK, xr.open_dataset(path) as peek:
            is_product = all(v in peek for v in FIT_VARIABLES)
    except (OSError, ValueError):  # not there, or not NetCDF: read_run names the problem
        is_product = False
    if is_product:
        ds = read_product(path, FIT_VARIABLES)
        got = float(ds.attrs.get("freq_hz", freq_hz))
        if abs(got - freq_hz) > 1e-9 * max(1.0, freq_hz):
            raise ProductError(f"products file {str(path)!r} is fitted at {got:g} Hz, not the {freq_hz:g} Hz asked")
        return (
            ds["amplitude"].values,
            ds["phase"].values,
            ds["x0"].values,
            ds["y0"].values,
            str(ds.attrs.get("window_s", "")),
        )
    run = read_run(path)
    check_window(run.t, window, freq_hz)
    el = elevation_of(run, still_frames)
    w = window if window is not None else default_window(run, freq_hz, still_frames, None, None, 0.0)
    fit = harmonic_fit(el.eta, run.t, freq_hz, w)
    return fit.amplitude, fit.phase, el.x0, el.y0, f"{fit.window[0]:g}:{fit.window[1]:g}"


def rao_files(
    with_path: str | os.PathLike[str],
    without_path: str | os.PathLike[str],
    freq_hz: float,
    window: tuple[float, float] | None = None,
    still_frames: int = 50,
    outline: np.ndarray | None = None,
) -> xr.Dataset:
    """RAO dataset (eq. 3.2) between two runs of the same waveform: the one RAO of Tankside, used by
    ``tankside rao``, the Review page's map and its figure (:func:`tankside.pipeline.waves.rao.rao_map`).

    Each path is a run file (fitted here over ``window``, or the default window) or a products file
    (``PRODUCTS.nc``, whose own fit is used; ``window`` and ``still_frames`` do not apply to it)."""
    aw, pw, xw, yw, ww = _fitted(with_path, freq_hz, window, still_frames)
    ao, po, xo, yo, wo = _fitted(without_path, freq_hz, window, still_frames)
    arrays = rao_map(aw, pw, xw, yw, ao, po, xo, yo)
    attrs: dict[str, str | float | int] = {
        "with_run": str(with_path),
        "without_run": str(without_path),
        "freq_hz": freq_hz,
        "window_with_s": ww,
        "window_without_s": wo,
        "definition": "amplitude with structure / amplitude without (thesis eq. 3.2)",
    }
    if outline is not None:
        attrs["structure_outline_mm"] = ";".join(f"{x:g},{y:g}" for x, y in outline)
    return rao_dataset(arrays, attrs)


def _fill_nan_1d(v: np.ndarray) -> np.ndarray:
    ok = np.isfinite(v)
    if ok.sum() < 0.5 * v.size:
        raise AnalysisError(f"series is measured in {int(ok.sum())} of {v.size} frames (need at least half)")
    idx = np.arange(v.size)
    return np.interp(idx, idx[ok], v[ok])


def spectrum_file(
    path: str | os.PathLike[str],
    node: str | None = None,
    still_frames: int = 50,
    window: tuple[float, float] | None = None,
    segment_s: float | None = None,
) -> dict:
    """Welch spectrum and parameters of a node (``"ROW,COL"``) or of the field mean (node None)."""
    run = read_run(path)
    if window is not None:
        check_window(run.t, window, 1.0 / (window[1] - window[0]) if window[1] > window[0] else 1.0)
    el = elevation_of(run, still_frames)
    if node is not None:
        try:
            r, c = (int(v) for v in node.split(","))
        except ValueError as exc:
            raise ProductError(f"node {node!r} must read ROW,COL (integers)") from exc
        if not (0 <= r < run.grid[0] and 0 <= c < run.grid[1]):
            raise ProductError(f"node {r},{c} outside the {run.grid[0]}x{run.grid[1]} grid")
        series = el.eta[:, r, c]
        label = f"node {r},{c}"
    else:
        with np.errstate(invalid="ignore"):
            cnt = np.isfinite(el.eta).reshape(run.t.size, -1).sum(axis=1)
            series = np.where(cnt > 0, np.nansum(el.eta.reshape(run.t.size, -1), axis=1) / np.maximum(cnt, 1), np.nan)
        label = "field mean"
    t_after = float(run.t[min(still_frames, run.t.size - 1)])
    t0, t1 = window if window is not None else (t_after, float(run.t[-1]))
    sel = (run.t >= t0 - 1e-9) & (run.t <= t1 + 1e-9)
    f, s = welch_spectrum(_fill_nan_1d(series[sel]), run.fps, segment_s)
    p = spectral_parameters(f, s)
    return {
        "source": str(path),
        "series": label,
        "window_s": [t0, t1],
        "hm0_mm": p.hm0_mm,
        "tp_s": p.tp_s,
        "te_s": p.te_s,
        "tm02_s": p.tm02_s,
        "frequency_hz": f.tolist(),
        "density_mm2_hz": s.tolist(),
    }


def bench_run(rows: int = 27, cols: int = 50, fps: float = 100.0, duration_s: float = 5.0) -> xr.Dataset:
    """An analytic 2 Hz, 3 mm regular-wave run in the reconstruction format (for the benchmark)."""
    rng = np.random.default_rng(1)
    t = np.arange(round(duration_s * fps)) / fps
    x0, y0 = np.meshgrid(np.linspace(100, 1300, cols), np.linspace(-150, 150, rows))
    on = np.clip((t - 0.6) / 0.5, 0, 1)[:, None, None]
    eta = 3.0 * np.cos(2 * np.pi * 2.0 * t[:, None, None] - 2 * np.pi / 350 * x0[None]) * on
    x = x0[None] + 0.1 * eta
    y = np.broadcast_to(y0, eta.shape).copy()
    z = 0.002 * x + 2.0 + eta + rng.normal(0, 0.05, eta.shape)
    z[rng.random(z.shape) < 0.02] = np.nan
    n = np.full(t.size, rows * cols, dtype=np.int32)
    dims = ("time", "row", "col")
    return xr.Dataset(
        {
            "x": (dims, x),
            "y": (dims, y),
            "z": (dims, z),
            "n_detected": ("time", n),
            "n_indexed": ("time", n),
            "n_rejected": ("time", 0 * n),
        },
        coords={"time": t, "row": np.arange(rows), "col": np.arange(cols)},
        attrs={"tankside_version": "bench", "calibration_sha256": "", "fps": fps, "grid": f"{rows}x{cols}"},
    )


def bench(repeats: int = 5) -> dict:
    """Time read → elevation → harmonic fit → atomic write of a 5 s, 100 fps, 27x50 run (s)."""
    ds = bench_run()
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / "run.nc", Path(tmp) / "products.nc"
        with NC_LOCK:
            ds.to_netcdf(src)
        run_from_dataset(ds)  # validate once outside the timing
        for _ in range(repeats):
            t0 = time.perf_counter()
            write(analyze_file(src, 2.0, window=(1.5, 5.0)), dst)
            times.append(time.perf_counter() - t0)
    return {
        "benchmark": "analysis",
        "frames": int(ds.sizes["time"]),
        "grid": ds.attrs["grid"],
        "repeats": repeats,
        "best_s": min(times),
        "median_s": float(np.median(times)),
        "times_s": times,
        "target_s": 1.0,
    }
