"""What the Wavemaker page plots: plunger motion, the planned steps and the predicted wave.

All series share one time axis ``t_s`` (s from motion start, ``n`` samples, n ≤ :data:`MAX_POINTS`);
positions and elevations in mm.  The predicted wave is the free-surface elevation η(t) next to the
plunger through the linear transfer: each frequency component of the plunger motion times the
height-per-stroke ratio H/S(f) (the measured table, or the design ratio when the wave height was
asked through theory).  A solitary wave uses the plunger's volume relation instead (thesis eq. 2.15):
``c η = dV/dt = tanθ (2s + b) ds/dt``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from tankside.pipeline.wavemaker.rig import WavemakerRig
from tankside.pipeline.wavemaker.step_schedule import StepPlan
from tankside.pipeline.wavemaker.waveforms import Trajectory

MAX_POINTS = 3000
Ratio = Callable[[np.ndarray], np.ndarray]


def time_axis(duration_s: float) -> np.ndarray:
    """Uniform samples over [0, duration] (at least 600, about 100 per second, at most MAX_POINTS)."""
    n = int(min(MAX_POINTS, max(600, duration_s * 100)))
    return np.linspace(0.0, duration_s, n)


def predicted_wave(traj: Trajectory, t: np.ndarray, x: np.ndarray, ratio: Ratio, rig: WavemakerRig) -> np.ndarray:
    """η(t) in mm on the uniform axis ``t`` for plunger positions ``x`` (see module docstring)."""
    if traj.kind == "solitary":
        c = float(traj.params["celerity_mm_s"])
        tan = math.tan(math.radians(rig.wedge_angle_deg))
        return tan * (2 * x + rig.waterline_width_mm) * traj.velocity(t) / c
    n = t.size
    dt = float(t[1] - t[0]) if n > 1 else 1.0
    y = x - np.linspace(x[0], x[-1], n)  # a series ending away from 0 must not wrap around as a jump
    spec = np.fft.rfft(y - y.mean())
    f = np.fft.rfftfreq(n, dt)
    spec *= ratio(f)
    spec[0] = 0.0
    return np.fft.irfft(spec, n)


def planned_positions(plan: StepPlan, t: np.ndarray) -> np.ndarray:
    """The planned plunger position (mm) at times ``t`` (s): the last step at or before each time."""
    ts, pos = plan.step_times()
    idx = np.searchsorted(ts, t * 1e6, side="right") - 1
    return np.where(idx >= 0, pos[np.maximum(idx, 0)], 0) * plan.step_mm


def peaks(traj: Trajectory) -> dict[str, float]:
    """Largest position, speed and acceleration magnitudes on a fine grid (mm, mm/s, mm/s²)."""
    tf = np.linspace(0.0, traj.duration_s, int(min(400_000, max(2000, traj.duration_s * 4000))))
    x = traj.position(tf)
    return {
        "position_max_mm": float(x.max()),
        "position_min_mm": float(x.min()),
        "speed_max_mm_s": float(np.abs(traj.velocity(tf)).max()),
        "accel_max_mm_s2": float(np.abs(traj.acceleration(tf)).max()),
    }


def preview(traj: Trajectory, ratio: Ratio, rig: WavemakerRig, plan: StepPlan | None = None) -> dict[str, Any]:
    """JSON-able series for the page's plot; ``planned_mm`` only when a plan was made."""
    t = time_axis(traj.duration_s)
    x = traj.position(t)
    out: dict[str, Any] = {
        "t_s": _r(t, 5),
        "plunger_mm": _r(x, 5),
        "eta_mm": _r(predicted_wave(traj, t, x, ratio, rig), 5),
    }
    if plan is not None:
        out["planned_mm"] = _r(planned_positions(plan, t), 6)
    return out


def _r(a: np.ndarray, digits: int) -> list[float]:
    return [float(v) for v in np.round(np.asarray(a, dtype=float), digits)]
