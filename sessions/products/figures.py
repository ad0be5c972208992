"""Report figures of wave-analysis products (matplotlib figures without pyplot; PNG or SVG by file suffix).

Figures are made as :class:`matplotlib.figure.Figure` objects, never through ``pyplot``'s global state, so
request threads of the station can draw at the same time.

Each function takes product arrays (the same ones the web and viser views show), draws one figure,
writes it atomically and returns the path.  Axes in mm and s; phase in rad.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from tankside.pipeline.waves.harmonic import unwrap_phase
from tankside.sessions.errors import ProductError


def save_figure(fig: Figure, path: str | os.PathLike[str]) -> Path:
    target = Path(path)
    fmt = target.suffix.lower().lstrip(".")
    if fmt not in ("png", "svg"):
        raise ProductError(f"figure {str(target)!r} must end in .png or .svg")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=f".{fmt}", dir=target.parent or ".")
    os.close(fd)
    try:
        fig.savefig(tmp, format=fmt, dpi=120, bbox_inches="tight")
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target


def _outline(ax: Axes, outline: np.ndarray | None) -> None:
    if outline is not None:
        p = np.vstack([outline, outline[:1]])
        ax.plot(p[:, 0], p[:, 1], "k-", lw=1.5, label="structure")
        ax.legend(loc="upper right", fontsize=8)


def colour_levels(values: np.ndarray, n: int = 15) -> np.ndarray:
    """``n`` contour levels spanning the finite ``values``; a (near-)uniform map gets levels ±5 % around its value.

    matplotlib spreads its levels over whatever range the data has: for a uniform RAO of 1 that is ~1e-14 wide, and
    the colour bar reads ``1e-14+1``.  Eleven levels from 0.95 to 1.05 show one colour; :func:`rao_plot` labels the
    bar 0.95, 1, 1.05."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return np.linspace(0.0, 1.0, n)
    lo, hi = float(v.min()), float(v.max())
    if hi - lo <= 1e-9 * max(abs(hi), abs(lo), 1.0):
        d = 0.05 * max(abs(hi), 1e-3)
        return np.linspace(lo - d, hi + d, 11)  # the value itself is the middle level: the bar reads it
    return np.linspace(lo, hi, n)


def rao_plot(ds: xr.Dataset, outline: np.ndarray | None = None) -> Figure:
    """The RAO figure (see :func:`rao_figure`), not yet saved."""
    fig = Figure(figsize=(9, 3.5))
    ax = fig.subplots()
    rao = np.ma.masked_invalid(ds["rao"].values)
    levels = colour_levels(ds["rao"].values)
    cs = ax.contourf(ds["x0"].values, ds["y0"].values, rao, levels=levels, cmap="RdBu_r")
    bar = fig.colorbar(cs, ax=ax, label="Wave-Surface RAO", format="%.3g")  # plain numbers: no offset ("1e-14+1")
    _outline(ax, outline)
    uniform = rao.count() > 0 and np.ptp(rao.compressed()) <= 1e-9 * max(1.0, float(np.abs(rao).max()))
    if uniform:  # the value itself on the bar, between the ±5 % ends
        bar.set_ticks([levels[0], float(rao.mean()), levels[-1]])
    ax.set(
        xlabel="X along flume (mm)",
        ylabel="Y across (mm)",
        aspect="equal",
        title=f"Wave-Surface RAO at {ds.attrs.get('freq_hz', '?')} Hz"
        + (f" (uniform: {float(rao.mean()):.3g} everywhere)" if uniform else ""),
    )
    return fig


def rao_figure(ds: xr.Dataset, path: str | os.PathLike[str], outline: np.ndarray | None = None) -> Path:
    """Filled contours of ``rao`` over (x0, y0) mm with the structure outline (N, 2) mm."""
    return save_figure(rao_plot(ds, outline), path)


def amplitude_map(
    x0: np.ndarray,
    y0: np.ndarray,
    amplitude_mm: np.ndarray,
    path: str | os.PathLike[str],
    outline: np.ndarray | None = None,
    freq_hz: float | None = None,
) -> Path:
    """First-harmonic amplitude (row, col) mm over the node positions x0, y0 (row, col) mm; NaN cells blank."""
    fig = Figure(figsize=(9, 3.5))
    ax = fig.subplots()
    m = ax.pcolormesh(x0, y0, np.ma.masked_invalid(amplitude_mm), shading="nearest", cmap="viridis")
    fig.colorbar(m, ax=ax, label="amplitude (mm)")
    _outline(ax, outline)
    ax.set(
        xlabel="X along flume (mm)",
        ylabel="Y across (mm)",
        aspect="equal",
        title="Amplitude" + (f" at {freq_hz:g} Hz" if freq_hz else ""),
    )
    return save_figure(fig, path)


def phase_contours(
    x0: np.ndarray,
    y0: np.ndarray,
    phase: np.ndarray,
    path: str | os.PathLike[str],
    outline: np.ndarray | None = None,
    levels: int = 12,
) -> Path:
    """Contours of the unwrapped phase map (rad) — lines of equal wavefront arrival."""
    fig = Figure(figsize=(9, 3.5))
    ax = fig.subplots()
    cs = ax.contour(x0, y0, np.ma.masked_invalid(unwrap_phase(phase)), levels=levels, cmap="viridis")
    ax.clabel(cs, fontsize=7, fmt="%.1f")
    _outline(ax, outline)
    ax.set(xlabel="X along flume (mm)", ylabel="Y across (mm)", aspect="equal", title="Phase contours (rad)")
    return save_figure(fig, path)


def xtz_figure(
    x_mm: np.ndarray, t_s: np.ndarray, eta_tc: np.ndarray, path: str | os.PathLike[str], row: int | None = None
) -> Path:
    """XTZ slice: η(x, t) (T, C) mm along one grid row as an image with time up."""
    fig = Figure(figsize=(7, 5))
    ax = fig.subplots()
    vmax = float(np.nanmax(np.abs(eta_tc))) if np.any(np.isfinite(eta_tc)) else 1.0
    m = ax.pcolormesh(x_mm, t_s, np.ma.masked_invalid(eta_tc), shading="nearest", cmap="RdBu_r", vmin=-vmax, vmax=vmax)
    fig.colorbar(m, ax=ax, label="η (mm)")
    ax.set(
        xlabel="X along flume (mm)",
        ylabel="time (s)",
        title=f"XTZ slice, row {row}" if row is not None else "XTZ slice",
    )
    return save_figure(fig, path)


def time_histories(t_s: np.ndarray, series: dict[str, np.ndarray], path: str | os.PathLike[str]) -> Path:
    """η(t) mm at chosen nodes, one line each, labelled by the dict keys."""
    fig = Figure(figsize=(8, 3.5))
    ax = fig.subplots()
    for label, v in series.items():
        ax.plot(t_s, v, lw=1, label=label)
    ax.set(xlabel="time (s)", ylabel="η (mm)", title="Time histories")
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def spectrum_figure(
    f_hz: np.ndarray, s: np.ndarray, path: str | os.PathLike[str], reference: np.ndarray | None = None
) -> Path:
    """Variance density S(f) mm²/Hz, optionally over a reference spectrum on the same frequencies."""
    fig = Figure(figsize=(6, 3.5))
    ax = fig.subplots()
    ax.plot(f_hz, s, label="measured (Welch)")
    if reference is not None:
        ax.plot(f_hz, reference, "--", label="reference")
    ax.set(xlabel="frequency (Hz)", ylabel="S (mm²/Hz)", title="Spectrum")
    ax.legend(fontsize=8)
    return save_figure(fig, path)
