"""Absorbed power of a floating body (eq. 4.11–4.13) and the sea-state tables of §4.4.4 (Tables 4.1, 4.3, 4.4).

* :func:`power_summary`: P(t) = c θ̇² + k θ θ̇ of one motion trace (θ in rad for an angle in deg/rad, in m
  for a displacement in mm/m), its mean over a window and its peak, model and full scale (Froude λ^3.5),
  with the PTO damping scaled too (λ^4.5 rotational, λ^2.5 linear);
* :func:`sea_state_rows`: Table 4.1 — model-scale Hs and Tp of full-scale sea states (H/λ, T/√λ);
* :func:`power_grid`: Tables 4.3/4.4 — full-scale mean and peak power on a grid of Hs (rows) × Tp
  (columns), None where a sea state was not tested.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.errors import WecError
from tankside.pipeline.wec.analysis import froude_scale, instantaneous_power, mean_power, sea_state
from tankside.sessions.errors import ProductError
from tankside.sessions.wec.traces import Trace

SI = {"deg": np.pi / 180.0, "rad": 1.0, "mm": 1e-3, "m": 1.0}


def power_summary(
    trace: Trace, damping: float, stiffness: float = 0.0, scale: float = 10.0, window: tuple[float, float] | None = None
) -> tuple[dict[str, Any], NDArray[np.float64], NDArray[np.float64]]:
    """(summary, t_s, P_W) of one trace (see the module notes); errors name the trace and the value."""
    if not (damping >= 0 and np.isfinite(damping)):
        raise ProductError(f"damping {damping:g} must be finite and ≥ 0 (N·m·s/rad for an angle, N·s/m for mm)")
    if not np.isfinite(stiffness):
        raise ProductError(f"stiffness {stiffness:g} must be finite (N·m/rad or N/m)")
    if not (scale > 0 and np.isfinite(scale)):
        raise ProductError(f"scale {scale:g} must be finite and > 0 (λ, 10 for a 1:10 model)")
    ok = np.isfinite(trace.values)
    t = trace.t_s[ok]
    try:
        p = instantaneous_power(trace.t_s, trace.values * SI[trace.unit], damping, stiffness)
        pm = mean_power(t, p, window)
    except WecError as exc:
        raise ProductError(f"{trace.name}: {exc}") from None
    sel = (t >= window[0]) & (t <= window[1]) if window else np.ones(t.size, bool)
    pmax = float(np.max(p[sel])) if sel.any() else float("nan")
    rot = trace.unit in ("deg", "rad")
    used = window or (float(t[0]), float(t[-1]))
    d = {
        "trace": trace.name,
        "unit": trace.unit,
        "mean_power_w": pm,
        "max_power_w": pmax,
        "scale": scale,
        "mean_power_full_w": float(froude_scale(pm, "power", scale)),
        "max_power_full_w": float(froude_scale(pmax, "power", scale)),
        "window_s": [float(used[0]), float(used[1])],
        "damping_full": float(froude_scale(damping, "rotational_damping" if rot else "linear_damping", scale)),
        "damping_unit": "N·m·s/rad" if rot else "N·s/m",
    }
    return d, t, p


def parse_sea_state(text: str) -> tuple[float, float]:
    """``"HS,TP"`` → (Hs m, Tp s), full scale; checked > 0."""
    try:
        hs, tp = (float(v) for v in text.split(","))
    except ValueError:
        raise ProductError(f"sea state {text!r} must read HS,TP (full-scale m and s), e.g. 0.35,6.5") from None
    if not (hs > 0 and tp > 0 and np.isfinite(hs) and np.isfinite(tp)):
        raise ProductError(f"sea state {text!r}: Hs {hs} m and Tp {tp} s must be finite and > 0")
    return hs, tp


def sea_state_rows(states: list[tuple[float, float]], scale: float) -> list[dict[str, float]]:
    """Table 4.1: one row per full-scale (Hs m, Tp s) with its model-scale Hs (m) and Tp (s)."""
    if not (scale > 0 and np.isfinite(scale)):
        raise ProductError(f"scale factor {scale} must be finite and > 0")
    try:
        return [sea_state(hs, tp, scale) for hs, tp in states]
    except WecError as exc:
        raise ProductError(str(exc)) from None


def power_grid(rows: list[dict[str, Any]], key: str) -> dict[str, Any]:
    """Hs × Tp table of ``key`` (e.g. ``mean_power_full_w``) from rows carrying ``hs_full_m``/``tp_full_s``."""
    hs = sorted({r["hs_full_m"] for r in rows})
    tp = sorted({r["tp_full_s"] for r in rows})
    cells: list[list[float | None]] = [[None] * len(tp) for _ in hs]
    for r in rows:
        i, j = hs.index(r["hs_full_m"]), tp.index(r["tp_full_s"])
        if cells[i][j] is not None:
            raise ProductError(f"sea state Hs {r['hs_full_m']} m, Tp {r['tp_full_s']} s given twice")
        cells[i][j] = r[key]
    return {"hs_full_m": hs, "tp_full_s": tp, key: cells}
