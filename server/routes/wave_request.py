"""A waveform request from the Wavemaker page → trajectory → checked step plan (or the refusal).

One definition of the waveforms and transfer (:func:`tankside.pipeline.wavemaker.request.make_trajectory`, the
CLI's too), one planner (:func:`tankside.pipeline.wavemaker.step_schedule.plan`); this module only maps the page's
fields (named with their units) onto them and turns refusals into a JSON-able description.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from tankside.pipeline.errors import PlanLimitError, WaveformError
from tankside.pipeline.wavemaker import plunger_transfer as pt
from tankside.pipeline.wavemaker import step_schedule as ss
from tankside.pipeline.wavemaker import waveforms as wf
from tankside.pipeline.wavemaker.request import load_transfer, make_trajectory
from tankside.pipeline.wavemaker.rig import WavemakerRig
from tankside.server.routes import wave_preview

CSV_MAX_BYTES = 2_000_000
CSV_ID = re.compile(r"^[0-9a-f]{16}$")
PEAK_OF = {
    "max_speed_mm_s": "speed_max_mm_s",
    "max_accel_mm_s2": "accel_max_mm_s2",
    "travel_max_mm": "position_max_mm",
    "travel_min_mm": "position_min_mm",
}


class WaveRequest(BaseModel):
    """The page's waveform fields; which ones a type needs is checked by ``make_trajectory``."""

    model_config = ConfigDict(extra="forbid")

    type: Literal["regular", "stokes", "solitary", "jonswap", "csv"]
    freq_hz: float | None = Field(default=None, gt=0, le=100)
    amp_mm: float | None = Field(default=None, gt=0, le=1000)
    wave_height_mm: float | None = Field(default=None, gt=0, le=1000)
    cycles: int = Field(default=3, ge=1, le=2000)
    ramp_cycles: int = Field(default=0, ge=0, le=100)
    hs_mm: float | None = Field(default=None, gt=0, le=1000)
    tp_s: float | None = Field(default=None, gt=0, le=100)
    gamma: float = Field(default=3.3, ge=1, le=20)
    duration_s: float | None = Field(default=None, gt=0, le=1200)
    seed: int = Field(default=1, ge=0, le=2**31 - 1)
    csv_id: str | None = Field(default=None, pattern=CSV_ID.pattern)
    method: Literal["step-time", "pulse-rate"] = "step-time"
    transfer: Literal["table", "theory"] = "table"


@dataclass
class Planned:
    traj: wf.Trajectory
    plan: ss.StepPlan
    ratio: wave_preview.Ratio


class Refused(Exception):
    """A request that cannot be planned; ``body`` is the JSON detail the page shows."""

    def __init__(self, body: dict[str, Any]) -> None:
        super().__init__(body["message"])
        self.body = body


def custom_dir(data_dir: Path) -> Path:
    return data_dir / "wavemaker" / "custom"


def store_csv(data_dir: Path, text: str) -> tuple[str, wf.Trajectory]:
    """Check an uploaded ``t_s,x_mm`` series and keep it under its content hash; returns (id, trajectory)."""
    raw = text.encode()
    if len(raw) > CSV_MAX_BYTES:
        raise WaveformError(f"CSV of {len(raw)} bytes exceeds the upload limit {CSV_MAX_BYTES} bytes")
    cid = hashlib.sha256(raw).hexdigest()[:16]
    folder = custom_dir(data_dir)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{cid}.csv"
    tmp = folder / f".{cid}.upload"
    tmp.write_bytes(raw)
    try:
        traj = wf.from_csv(tmp)
    except (WaveformError, UnicodeDecodeError) as exc:
        tmp.unlink()
        raise WaveformError(str(exc).replace(str(tmp), "uploaded CSV")) from None
    tmp.replace(path)
    return cid, traj


def _ratio(req: WaveRequest, traj: wf.Trajectory, table: pt.TransferTable, rig: WavemakerRig) -> wave_preview.Ratio:
    """H/S(f) for the predicted wave: the design ratio when theory set it, else the measured table."""
    if req.transfer == "theory" and req.wave_height_mm is not None and traj.harmonics_mm:
        design = req.wave_height_mm / (2 * traj.harmonics_mm[0])
        return lambda f: np.full_like(np.asarray(f, dtype=float), design)
    if "height_per_stroke" in traj.params:
        design = float(traj.params["height_per_stroke"])
        return lambda f: np.full_like(np.asarray(f, dtype=float), design)
    return lambda f: np.asarray(table.ratio(f, rig.depth_mm), dtype=float)


def plan_request(req: WaveRequest, rig: WavemakerRig, data_dir: Path) -> Planned:
    """Trajectory and checked plan; raises :class:`Refused` (bad input or a rig limit) otherwise."""
    table = load_transfer(data_dir)
    csv_path = None
    if req.csv_id is not None:
        csv_path = custom_dir(data_dir) / f"{req.csv_id}.csv"
        if not csv_path.exists():
            raise Refused({"message": f"custom series {req.csv_id} not found: upload the CSV again"})
    try:
        traj, params = make_trajectory(
            req.type,
            rig,
            table,
            freq=req.freq_hz,
            amp=req.amp_mm,
            wave_height=req.wave_height_mm,
            cycles=req.cycles,
            ramp=req.ramp_cycles,
            hs=req.hs_mm,
            tp=req.tp_s,
            gamma=req.gamma,
            duration=req.duration_s,
            seed=req.seed,
            csv_path=csv_path,
            transfer=req.transfer,
        )
    except WaveformError as exc:
        raise Refused({"message": str(exc)}) from None
    if params is None and req.type == "csv":
        params = {"file": f"wavemaker/custom/{req.csv_id}.csv"}
    ratio = _ratio(req, traj, table, rig)
    try:
        plan = ss.plan(traj, rig, method=req.method, waveform_params=params)
    except PlanLimitError as exc:
        body = {
            "message": str(exc),
            "limit": exc.limit,
            "value": exc.value,
            "limit_value": exc.limit_value,
            "unit": exc.unit,
            "t_s": exc.t_s,
            "preview": wave_preview.preview(traj, ratio, rig),
        }
        peak = PEAK_OF.get(exc.limit)
        if peak is not None:  # the value at the first crossing is the limit itself; say how far it goes
            body["peak_value"] = wave_preview.peaks(traj)[peak]
        raise Refused(body) from None
    except WaveformError as exc:
        raise Refused({"message": str(exc)}) from None
    return Planned(traj, plan, ratio)


def summary(p: Planned, rig: WavemakerRig) -> dict[str, Any]:
    """What the page shows beside the plot: plan size, method, peaks against the limits."""
    h = p.plan.header
    interval = p.plan.interval_us[p.plan.steps > 0]
    out = {
        "waveform": h["waveform"],
        "method": h["method"],
        "segments": int(p.plan.t_us.size),
        "total_steps": int(h["total_steps"]),
        "duration_s": h["duration_us"] / 1e6,
        "step_mm": p.plan.step_mm,
        "step_rate_max_hz": float(1e6 / interval.min()) if interval.size else 0.0,
        **wave_preview.peaks(p.traj),
    }
    for k in ("period_error_max", "amplitude_mm"):
        if k in h:
            out[k] = h[k]
    return out


def limits(rig: WavemakerRig) -> dict[str, Any]:
    """The limits the page shows beside the inputs (mm, mm/s, mm/s², Hz)."""
    keys = (
        "max_frequency_hz",
        "max_speed_mm_s",
        "max_accel_mm_s2",
        "travel_min_mm",
        "travel_max_mm",
        "max_step_rate_hz",
        "microstepping",
        "lead_mm_per_rev",
        "depth_mm",
        "watchdog_ms",
    )
    d = rig.to_dict()
    return {k: d[k] for k in keys} | {"step_mm": rig.step_mm}
