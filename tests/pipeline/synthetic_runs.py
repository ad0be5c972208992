"""Reconstruction-format runs built from analytic surfaces η(x, y, t), for the analysis tests.

The dataset follows the reconstruction core's contract: float64 ``x, y, z`` (time, row, col) mm in the
world frame, NaN where unmeasured; coords ``time`` s, ``row``, ``col``; int ``n_detected``,
``n_indexed``, ``n_rejected`` (time); attrs ``tankside_version``, ``calibration_sha256``, ``fps``,
``grid``.  Still water lies on a tilted, offset plane; each dot drifts horizontally with η (it lands
where a projector ray meets the moving surface).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import xarray as xr

EtaFn = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def smooth_on(t: np.ndarray, t_on: float, rise: float) -> np.ndarray:
    """0 before ``t_on``, smooth (half-cosine) rise to 1 over ``rise`` s."""
    s = np.clip((t - t_on) / rise, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * s)


def regular_wave(
    amp_mm: float,
    freq_hz: float,
    k_rad_mm: float,
    phase0: float = 0.0,
    t_on: float = 0.6,
    rise: float = 0.5,
    gain: EtaFn | None = None,
) -> EtaFn:
    """η = G(x,y) a cos(ω t − k x − φ0) · ramp(t); the fitted phase is then k x + φ0."""
    om = 2.0 * np.pi * freq_hz

    def eta(x: np.ndarray, y: np.ndarray, t: np.ndarray) -> np.ndarray:
        g = 1.0 if gain is None else gain(x, y, t)
        return g * amp_mm * np.cos(om * t - k_rad_mm * x - phase0) * smooth_on(t, t_on, rise)

    return eta


def focused_gain(x_c: float, y_c: float, peak: float, radius_mm: float) -> EtaFn:
    """Gain field 1 + (peak − 1) exp(−r²/2R²) around (x_c, y_c): a structure focusing the waves."""

    def g(x: np.ndarray, y: np.ndarray, t: np.ndarray) -> np.ndarray:
        return 1.0 + (peak - 1.0) * np.exp(-((x - x_c) ** 2 + (y - y_c) ** 2) / (2.0 * radius_mm**2))

    return g


def make_run(
    eta_fn: EtaFn,
    rows: int = 27,
    cols: int = 50,
    fps: float = 100.0,
    duration_s: float = 5.0,
    x_range: tuple[float, float] = (100.0, 1300.0),
    y_range: tuple[float, float] = (-150.0, 150.0),
    plane: tuple[float, float, float] = (0.002, -0.003, 3.0),
    drift: tuple[float, float] = (0.15, 0.05),
    noise_mm: float = 0.05,
    nan_fraction: float = 0.02,
    grid_offset: tuple[float, float] = (0.0, 0.0),
    seed: int = 0,
) -> xr.Dataset:
    """Build a run; ``drift`` is the horizontal dot displacement per mm of η (projector ray slope)."""
    rng = np.random.default_rng(seed)
    n_t = round(duration_s * fps)
    t = np.arange(n_t) / fps
    xg = np.linspace(*x_range, cols) + grid_offset[0]
    yg = np.linspace(*y_range, rows) + grid_offset[1]
    x0, y0 = np.meshgrid(xg, yg)  # (R, C)
    a, b, c = plane
    nrm = np.sqrt(1 + a * a + b * b)
    tt = t[:, None, None]
    xs = np.broadcast_to(x0, (n_t, rows, cols)).copy()
    ys = np.broadcast_to(y0, (n_t, rows, cols)).copy()
    for _ in range(3):  # fixed point: the dot sits where the ray meets the surface
        e = eta_fn(xs, ys, tt)
        xs = x0[None] + drift[0] * e
        ys = y0[None] + drift[1] * e
    e = eta_fn(xs, ys, tt)
    # the point lies η above the tilted still plane, measured along the plane's normal
    x, y = xs, ys
    z = a * xs + b * ys + c + nrm * e + rng.normal(0.0, noise_mm, e.shape)
    miss = rng.random(e.shape) < nan_fraction
    for arr in (x, y, z):
        arr[miss] = np.nan
    n_meas = (~miss).reshape(n_t, -1).sum(axis=1).astype(np.int32)
    ds = xr.Dataset(
        {
            "x": (("time", "row", "col"), x, {"units": "mm"}),
            "y": (("time", "row", "col"), y, {"units": "mm"}),
            "z": (("time", "row", "col"), z, {"units": "mm"}),
            "n_detected": ("time", n_meas + 3),
            "n_indexed": ("time", n_meas),
            "n_rejected": ("time", np.full(n_t, 3, dtype=np.int32)),
        },
        coords={"time": ("time", t, {"units": "s"}), "row": np.arange(rows), "col": np.arange(cols)},
        attrs={
            "tankside_version": "0.1.0",
            "calibration_sha256": "0" * 64,
            "fps": float(fps),
            "grid": f"{rows}x{cols}",
        },
    )
    return ds
