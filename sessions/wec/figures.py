"""Report figures of the WEC analyses (matplotlib, Agg; PNG or SVG by suffix, written atomically).

* :func:`comparison_figure` — Fig. 4.6/4.7: both traces against time, the percentage difference (eq. 4.5)
  and the absolute difference;
* :func:`decay_figure` — a free-decay trace with the extrema the logarithmic decrement used;
* :func:`rao_curves` — Fig. 4.9: RAO against frequency, one curve per damping configuration;
* :func:`power_figure` — P(t) (eq. 4.13) with its mean over the window.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from tankside.pipeline.types import Array
from tankside.pipeline.wec.analysis import DecayResult
from tankside.pipeline.wec.motion_compare import Comparison
from tankside.sessions.products.figures import save_figure


def comparison_figure(res: Comparison, path: str | os.PathLike[str], unit: str, reference: str, measured: str) -> Path:
    fig = Figure(figsize=(8, 7.5))
    ax = fig.subplots(3, 1, sharex=True)
    ax[0].plot(res.t_s, res.reference, color="#c62828", lw=1.2, label=f"reference: {reference}")
    ax[0].plot(res.t_s, res.measured, color="#1565c0", lw=0.9, ls="--", label=f"stereo: {measured}")
    ax[0].set_ylabel(unit)
    ax[0].legend(loc="upper right", fontsize=8)
    ax[0].set_title(f"lag {res.lag_s:.4f} s" + (f", offset {res.offset:.4g} {unit} removed" if res.offset else ""))
    diff = res.measured - res.reference
    with np.errstate(divide="ignore", invalid="ignore"):
        pct = np.abs(diff) / np.abs(res.reference) * 100.0
    ax[1].plot(res.t_s, pct, color="#6a1b9a", lw=0.8)
    ax[1].set_ylabel("|Q − S| / |Q| (%)")
    ax[1].set_title(f"mean {res.mean_percent_difference:.3f} %, SD {res.sd_percent_difference:.3f} % (eq. 4.5–4.6)")
    finite = pct[np.isfinite(pct)]
    if finite.size:
        ax[1].set_ylim(0, float(np.percentile(finite, 99)) * 1.2 or 1.0)
    ax[2].plot(res.t_s, diff, color="#2e7d32", lw=0.8)
    ax[2].set_ylabel(f"S − Q ({unit})")
    ax[2].set_xlabel("time (s)")
    ax[2].set_title(f"RMSE {res.rmse:.4g} {unit} (eq. 4.7), {res.n_samples} samples")
    fig.tight_layout()
    return save_figure(fig, path)


def decay_figure(t_s: Array, x: Array, res: DecayResult, path: str | os.PathLike[str], label: str) -> Path:
    fig = Figure(figsize=(8, 3.6))
    ax = fig.subplots()
    ax.plot(t_s, x, color="#1565c0", lw=1.0, label=label)
    ax.plot(res.peak_t_s, res.peak_values, "o", color="#c62828", ms=4, label=f"extrema used ({res.peaks_used})")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(label)
    ax.set_title(
        f"ζ {res.damping_ratio:.4f}, f_n {res.natural_frequency_hz:.4f} Hz, f_d {res.damped_frequency_hz:.4f} Hz"
    )
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def rao_curves(rows: list[dict[str, Any]], path: str | os.PathLike[str]) -> Path:
    fig = Figure(figsize=(10, 4))
    ax = fig.subplots(1, 2)
    for config in sorted({r["config"] for r in rows}):
        sel = sorted((r for r in rows if r["config"] == config), key=lambda r: r["freq_hz"])
        name = config or "tests"
        ax[0].plot([r["freq_hz"] for r in sel], [r["rao"] for r in sel], "o-", label=name)
        ax[1].plot([r["full_scale"]["period_s"] for r in sel], [r["full_scale"]["rao"] for r in sel], "o-", label=name)
    unit = rows[0]["rao_unit"] if rows else ""
    ax[0].set_xlabel("frequency (Hz), model scale")
    ax[1].set_xlabel(f"wave period (s), full scale 1:{rows[0]['full_scale']['scale']:g}" if rows else "period (s)")
    for a in ax:
        a.set_ylabel(f"RAO ({unit})")
        a.legend(fontsize=8)
        a.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def power_figure(t_s: Array, p_w: Array, summary: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    fig = Figure(figsize=(8, 3.6))
    ax = fig.subplots()
    ax.plot(t_s, p_w, color="#ef6c00", lw=0.9, label="P(t) = c θ̇² + k θ θ̇")
    t0, t1 = summary["window_s"]
    ax.hlines(summary["mean_power_w"], t0, t1, color="#1565c0", lw=1.5, label=f"mean {summary['mean_power_w']:.4g} W")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("power (W), model scale")
    ax.set_title(
        f"{summary['trace']}: full scale 1:{summary['scale']:g} mean {summary['mean_power_full_w']:.4g} W, "
        f"peak {summary['max_power_full_w']:.4g} W"
    )
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)
