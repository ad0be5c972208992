"""Exact step schedules for the stepper plunger, and the limit checks that guard them.

Two methods (thesis §2.3.2), the planner records which one it used:

* ``step-time`` — exact amplitude (eq. 2.22–2.23): every micro-step at the time the trajectory
  reaches it.  A pure regular wave uses the closed form ``t_i = arccos(1 − 2i/N)/(2πf)`` (N micro-
  steps per stroke, amplitude rounded to one micro-step); any other trajectory steps when it crosses
  the half-step levels (position = nearest micro-step), times refined by Newton's method.
* ``pulse-rate`` — exact frequency (tone method, eq. 2.18–2.21, 2.24–2.25): the period is cut into P
  equal slices; slice i gets ``n_i = round(x(τ_i)/Δs) − round(x(τ_{i−1})/Δs)`` pulses at the constant
  rate ``n_pps,i = n_i / Δτ``, so frequency is exact and the amplitude still lands on a micro-step.

Times are rounded to whole microseconds from the motion start (absolute, so no drift): period error
is at most 1 µs per period.  The plan holds runs of equal intervals (steps, direction, interval);
:meth:`StepPlan.segments` turns its steps into the firmware's ramp segments
(:mod:`.step_segments`), each step within 2 µs of the plan and a few tens of segments per period.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tankside.pipeline.errors import PlanLimitError, WaveformError
from tankside.pipeline.wavemaker import step_segments
from tankside.pipeline.wavemaker.rig import WavemakerRig
from tankside.pipeline.wavemaker.waveforms import Trajectory

MAX_SEGMENT_STEPS = 65535
METHODS = {
    "step-time": "step-time (exact amplitude, thesis eq. 2.22-2.23)",
    "pulse-rate": "pulse-rate (tone, exact frequency, thesis eq. 2.18-2.21 and 2.24-2.25)",
}


@dataclass
class StepPlan:
    """Segments: ``t_us`` end time, ``steps``, ``direction`` (+1/−1), ``interval_us``, ``position_steps``
    after the segment (relative to the start position); ``step_mm`` micro-step size; ``header``."""

    t_us: np.ndarray
    steps: np.ndarray
    direction: np.ndarray
    interval_us: np.ndarray
    position_steps: np.ndarray
    step_mm: float
    header: dict[str, Any] = field(default_factory=dict)
    _segments: list[step_segments.Segment] | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def total_steps(self) -> int:
        return int(self.steps.sum())

    @property
    def duration_us(self) -> int:
        return int(self.t_us[-1]) if self.t_us.size else 0

    def segments(self) -> list[step_segments.Segment]:
        """The firmware's APPEND segments (protocol v2, :class:`.step_segments.Segment` tuples): ramp
        segments fit greedily to :meth:`step_times`, every step the board makes within
        ``step_segments.TOLERANCE_US`` (2 µs) of the plan's time, never a shorter interval than the
        plan's shortest, the same step counts and directions.  Computed once per plan (a 60 s
        irregular sea takes seconds), then a copy of the cached list is returned."""
        if self._segments is None:
            t, _ = self.step_times()
            dirs = np.repeat(np.where(self.direction > 0, 1, -1), self.steps.astype(np.int64))
            self._segments = step_segments.fit(t, dirs)
        return list(self._segments)

    def step_times(self) -> tuple[np.ndarray, np.ndarray]:
        """Every step: time (µs, int64) and position after it (micro-steps)."""
        n = self.steps.astype(np.int64)
        start = np.concatenate([[0], self.t_us[:-1]]) if self.t_us.size else np.zeros(0, np.int64)
        seg = np.repeat(np.arange(n.size), n)
        k = np.arange(seg.size) - np.repeat(np.cumsum(n) - n, n) + 1
        t = start[seg] + k * self.interval_us[seg]
        pos = np.cumsum(self.direction[seg].astype(np.int64))
        return t.astype(np.int64), pos

    def write_csv(self, path: str | Path) -> None:
        """PLAN.csv: ``#`` header lines, then ``t_us,steps,direction,position_um`` rows (atomic write)."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        um = self.position_steps * (self.step_mm * 1000.0)
        with open(tmp, "w") as fh:
            for k, v in self.header.items():
                fh.write(f"# {k}: {v if isinstance(v, str) else json.dumps(v)}\n")
            fh.write("t_us,steps,direction,position_um\n")
            body = np.column_stack([self.t_us, self.steps, self.direction]).astype(np.int64)
            lines = [f"{a},{b},{c},{p:.10g}" for (a, b, c), p in zip(body.tolist(), um.tolist(), strict=True)]
            fh.write("\n".join(lines) + ("\n" if lines else ""))
        tmp.replace(path)

    @classmethod
    def read_csv(cls, path: str | Path) -> StepPlan:
        """Read a PLAN.csv back; checks that times, steps and positions are consistent."""
        header: dict[str, Any] = {}
        rows: list[str] = []
        with open(path) as fh:
            for line in fh:
                if line.startswith("#"):
                    key, _, val = line[1:].strip().partition(":")
                    header[key.strip()] = val.strip()
                elif line.strip():
                    rows.append(line)
        if not rows or rows[0].strip() != "t_us,steps,direction,position_um":
            raise WaveformError(f"{path}: column line 't_us,steps,direction,position_um' missing")
        if "step_mm" not in header:
            raise WaveformError(f"{path}: header line '# step_mm:' missing")
        step_mm = float(header["step_mm"])
        data = np.array([r.split(",") for r in rows[1:]], dtype=float).reshape(-1, 4)
        t, s, d = (data[:, i].astype(np.int64) for i in range(3))
        prev = np.concatenate([[0], t[:-1]])
        dt = t - prev
        safe = np.maximum(s, 1)
        interval = np.where(s > 0, dt // safe, dt)
        bad = (s < 0) | (s > MAX_SEGMENT_STEPS) | (np.abs(d) != 1) | (interval <= 0) | ((s > 0) & (dt % safe != 0))
        if bad.any():
            i = int(np.nonzero(bad)[0][0])
            raise WaveformError(f"{path}: row {i + 1} is not a valid segment (t_us {t[i]}, steps {s[i]}, dir {d[i]})")
        pos = np.cumsum(s * d)
        if not np.allclose(pos * step_mm * 1000.0, data[:, 3], atol=1e-3):
            raise WaveformError(f"{path}: position_um column does not match the summed steps")
        return cls(t, s, d, interval, pos, step_mm, header)


def check_trajectory(traj: Trajectory, rig: WavemakerRig, dt_s: float | None = None) -> None:
    """Refuse a trajectory that exceeds frequency, travel, speed or acceleration limits."""
    if traj.frequency_hz is not None and traj.frequency_hz > rig.max_frequency_hz:
        raise PlanLimitError("max_frequency_hz", traj.frequency_hz, rig.max_frequency_hz, "Hz", 0.0, "frequency")
    if dt_s is None:
        dt_s = min(1e-3, 1.0 / (200.0 * (traj.frequency_hz or 1.0) * max(1, len(traj.harmonics_mm))))
    t = np.arange(0.0, traj.duration_s, dt_s)
    t = np.append(t, traj.duration_s)
    checks = (
        ("travel_max_mm", traj.position, rig.travel_max_mm, "mm", "plunger position", 1.0),
        ("travel_min_mm", traj.position, rig.travel_min_mm, "mm", "plunger position", -1.0),
        ("max_speed_mm_s", lambda tt: np.abs(traj.velocity(tt)), rig.max_speed_mm_s, "mm/s", "plunger speed", 1.0),
        (
            "max_accel_mm_s2",
            lambda tt: np.abs(traj.acceleration(tt)),
            rig.max_accel_mm_s2,
            "mm/s^2",
            "plunger acceleration",
            1.0,
        ),
    )
    for name, fn, limit, unit, what, sign in checks:
        over = np.nonzero(sign * fn(t) > sign * limit)[0]
        if over.size:
            i = int(over[0])
            lo, hi = (float(t[i - 1]), float(t[i])) if i > 0 else (0.0, 0.0)
            for _ in range(40):  # bisect to the first crossing between the two grid points
                mid = 0.5 * (lo + hi)
                if sign * float(fn(np.array([mid]))[0]) > sign * limit:
                    hi = mid
                else:
                    lo = mid
            raise PlanLimitError(name, float(fn(np.array([hi]))[0]), limit, unit, hi, what)


def _arccos_steps(traj: Trajectory, step_mm: float) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Eq. 2.22: per cycle N up-steps at arccos(1 − 2i/N)/ω, then N down-steps mirrored in time."""
    assert traj.frequency_hz is not None
    a = traj.harmonics_mm[0]
    n = round(2 * a / step_mm)
    if n < 1:
        raise WaveformError(f"amplitude {a} mm is below half a micro-step ({step_mm / 2} mm)")
    w = 2 * math.pi * traj.frequency_hz
    period = 1.0 / traj.frequency_hz
    i = np.arange(1, n + 1)
    up = np.arccos(1 - 2 * i / n) / w  # step to level i (i = 1..N)
    down = period - np.arccos(1 - 2 * np.arange(n - 1, -1, -1) / n) / w  # step to level j = N-1..0
    one = np.concatenate([up, down])
    dirs = np.concatenate([np.ones(n, np.int64), -np.ones(n, np.int64)])
    cycles = traj.cycles
    t = (one[None, :] + period * np.arange(cycles)[:, None]).ravel()
    info = {"amplitude_mm": {"requested": a, "planned": n * step_mm / 2}, "stroke_steps": n}
    return t, np.tile(dirs, cycles), info


def _crossing_steps(traj: Trajectory, step_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """Times where x(t) crosses the half-step levels (k ± ½)Δs, Newton-refined; directions ±1."""
    dt = 1e-4
    t = np.append(np.arange(0.0, traj.duration_s, dt), traj.duration_s)
    x = traj.position(t)
    q = np.floor(x / step_mm + 0.5).astype(np.int64)
    dq = np.diff(q)
    idx = np.nonzero(dq)[0]
    m = np.abs(dq[idx])
    rep = np.repeat(idx, m)
    sign = np.sign(dq[rep])
    k = np.arange(rep.size) - np.repeat(np.cumsum(m) - m, m) + 1
    level = (q[rep] + sign * (k - 0.5)) * step_mm
    ta, tb = t[rep], t[rep + 1]
    xa, xb = x[rep], x[rep + 1]
    tc = ta + (level - xa) / (xb - xa) * (tb - ta)
    for _ in range(4):
        v = traj.velocity(tc)
        ok = np.abs(v) > 1e-9
        step = np.where(ok, (traj.position(tc) - level) / np.where(ok, v, 1.0), 0.0)
        tc = np.clip(tc - step, ta, tb)
    order = np.argsort(tc, kind="stable")
    return tc[order], sign[order]


def _pulse_rate_steps(traj: Trajectory, step_mm: float, pieces: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Equal slices; in slice i, n_i pulses evenly spaced at rate n_i/Δτ (eq. 2.25)."""
    slice_s = (1.0 / traj.frequency_hz / pieces) if traj.frequency_hz else 0.01
    n_slices = max(1, round(traj.duration_s / slice_s))
    tau = np.arange(n_slices + 1) * slice_s
    tau[-1] = min(tau[-1], traj.duration_s)
    q = np.floor(traj.position(tau) / step_mm + 0.5).astype(np.int64)
    dq = np.diff(q)
    m = np.abs(dq)
    sl = np.repeat(np.arange(dq.size), m)
    k = np.arange(sl.size) - np.repeat(np.cumsum(m) - m, m) + 1
    t = tau[sl] + k / m[sl] * (tau[sl + 1] - tau[sl])
    return t, np.sign(dq[sl]), slice_s


def _segments(t_us: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, ...]:
    interval = np.diff(np.concatenate([[0], t_us]))
    n = t_us.size
    brk = np.nonzero((np.diff(interval) != 0) | (np.diff(dirs) != 0))[0] + 1
    starts = np.concatenate([[0], brk])
    lengths = np.diff(np.concatenate([starts, [n]]))
    # split runs longer than a segment can hold
    extra = (lengths - 1) // MAX_SEGMENT_STEPS
    if extra.any():
        starts = np.concatenate([s + MAX_SEGMENT_STEPS * np.arange(e + 1) for s, e in zip(starts, extra, strict=True)])
        lengths = np.diff(np.concatenate([starts, [n]]))
    ends = starts + lengths - 1
    pos = np.cumsum(dirs)
    return t_us[ends], lengths, dirs[starts], interval[starts], pos[ends]


def plan(
    traj: Trajectory,
    rig: WavemakerRig,
    method: str = "step-time",
    pieces: int = 200,
    waveform_params: dict[str, Any] | None = None,
) -> StepPlan:
    """Plan the steps of ``traj`` on ``rig``; raises :class:`PlanLimitError` before producing anything
    that exceeds a limit (frequency, travel, speed, acceleration, step rate)."""
    if method not in METHODS:
        raise WaveformError(f"method {method!r} unknown; choose one of {sorted(METHODS)}")
    check_trajectory(traj, rig)
    ds = rig.step_mm
    info: dict[str, Any] = {}
    if method == "step-time" and traj.is_pure_regular:
        t, dirs, info = _arccos_steps(traj, ds)
        how = "closed form arccos (eq. 2.22)"
    elif method == "step-time":
        t, dirs = _crossing_steps(traj, ds)
        how = "half-step level crossings, Newton-refined"
    else:
        t, dirs, slice_s = _pulse_rate_steps(traj, ds, pieces)
        how = f"{pieces} slices per period" if traj.frequency_hz else "10 ms slices"
        info["slice_us"] = slice_s * 1e6
    t_us = np.rint(t * 1e6).astype(np.int64)
    dirs = dirs.astype(np.int64)
    if t_us.size == 0:
        raise WaveformError("the trajectory never moves by half a micro-step: nothing to plan")
    interval = np.diff(np.concatenate([[0], t_us]))
    min_interval = 1e6 / rig.max_step_rate_hz
    fast = np.nonzero(interval < min_interval)[0]
    if fast.size:
        i = int(fast[0])
        rate = 1e6 / interval[i] if interval[i] > 0 else math.inf
        raise PlanLimitError("max_step_rate_hz", rate, rig.max_step_rate_hz, "Hz", float(t_us[i]) / 1e6, "step rate")
    seg_t, seg_n, seg_d, seg_i, seg_p = _segments(t_us, dirs)
    travel = np.nonzero((seg_p * ds > rig.travel_max_mm + 1e-12) | (seg_p * ds < rig.travel_min_mm - 1e-12))[0]
    if travel.size:
        i = int(travel[0])
        raise PlanLimitError(
            "travel_max_mm" if seg_p[i] > 0 else "travel_min_mm",
            float(seg_p[i] * ds),
            rig.travel_max_mm if seg_p[i] > 0 else rig.travel_min_mm,
            "mm",
            seg_t[i] / 1e6,
            "plunger position",
        )
    header: dict[str, Any] = {
        "tankside": "wavemaker plan v1",
        "waveform": traj.kind,
        "parameters": waveform_params if waveform_params is not None else traj.params,
        "microstepping": rig.microstepping,
        "steps_per_rev": rig.steps_per_rev,
        "lead_mm_per_rev": rig.lead_mm_per_rev,
        "step_mm": repr(ds),
        "method": f"{METHODS[method]}: {how}",
        "total_steps": int(seg_n.sum()),
        "duration_us": int(seg_t[-1]),
        **info,
    }
    if traj.frequency_hz:
        header["period_error_max"] = _period_error(t_us, dirs, traj)
    return StepPlan(seg_t, seg_n, seg_d, seg_i, seg_p, ds, header)


def _period_error(t_us: np.ndarray, dirs: np.ndarray, traj: Trajectory) -> str:
    """Largest |Δt − T| / T between successive returns to the start level at full amplitude (outside
    the ramps), as a percentage; each return is the step that brings the plunger back to 0."""
    assert traj.frequency_hz is not None
    period_us = 1e6 / traj.frequency_hz
    pos = np.cumsum(dirs)
    returns = t_us[(pos == 0) & (dirs < 0)].astype(float)
    ramp_us = traj.ramp_cycles * period_us
    end_us = traj.duration_s * 1e6 - ramp_us
    steady = returns[(returns >= ramp_us) & (returns <= end_us + 0.5 * period_us)]
    if steady.size < 2:
        return "n/a (fewer than two full cycles)"
    err = np.abs(np.diff(steady) - period_us).max() / period_us * 100
    return f"{err:.6f} %"
