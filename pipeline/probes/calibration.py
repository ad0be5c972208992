"""Wave-probe calibration: a straight-line fit of probe reading against water level, with history.

Points come from the auto-calibration routine: rail position p (mm, up +) and the probe samples of
each dwell.  Moving the probe up lowers the water on it, so the water level relative to the probe is
``level_mm = −p``; the fit is ``reading = offset + gain · level_mm`` (gain in reading units per mm,
e.g. ADC counts/mm) and recordings convert back with :func:`apply`.  Hysteresis is the largest
difference, in mm, between the up- and down-pass readings at the same level.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from tankside.pipeline.errors import ProbeCalibrationError


@dataclass(frozen=True)
class ProbeCalibration:
    """Result of one calibration (gain per mm, offset, R², residuals in mm, hysteresis in mm)."""

    probe: str
    gain: float
    offset: float
    r2: float
    points: int
    level_mm: list[float]
    reading: list[float]
    residual_mm: list[float]
    passes: list[str]
    hysteresis_mm: float
    residual_rms_mm: float
    created_unix: float = field(default_factory=time.time)
    meta: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def point_means(samples: list[np.ndarray], settle_fraction: float = 0.25) -> np.ndarray:
    """Mean of each dwell, skipping the first ``settle_fraction`` of its samples (probe settling)."""
    if not 0 <= settle_fraction < 1:
        raise ProbeCalibrationError(f"settle fraction {settle_fraction} must be in [0, 1)")
    out = []
    for i, s in enumerate(samples):
        s = np.asarray(s, dtype=float)
        if s.size == 0:
            raise ProbeCalibrationError(f"calibration point {i} has no samples")
        out.append(s[int(s.size * settle_fraction) :].mean())
    return np.array(out)


def fit(
    probe: str,
    position_mm: np.ndarray,
    reading: np.ndarray,
    passes: list[str] | None = None,
    meta: dict[str, Any] | None = None,
) -> ProbeCalibration:
    """Least-squares line through (level = −position, reading); positions in mm, shapes (N,)."""
    pos = np.asarray(position_mm, dtype=float)
    y = np.asarray(reading, dtype=float)
    if pos.shape != y.shape or pos.ndim != 1 or pos.size < 3:
        raise ProbeCalibrationError(f"need >= 3 matching points, got positions {pos.shape}, readings {y.shape}")
    level = -pos
    if np.ptp(level) <= 0:
        raise ProbeCalibrationError("all calibration points are at the same level: no slope to fit")
    gain, offset = np.polyfit(level, y, 1)
    if gain == 0:
        raise ProbeCalibrationError("probe reading does not change with level (gain 0)")
    pred = offset + gain * level
    ss_res = float(np.sum((y - pred) ** 2))
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else 0.0
    resid_mm = (y - pred) / gain
    passes = passes or ["?"] * pos.size
    if len(passes) != pos.size:
        raise ProbeCalibrationError(f"{len(passes)} pass labels for {pos.size} points")
    hyst = 0.0
    up = {round(lv, 6): r for lv, r, ps in zip(level, resid_mm, passes, strict=True) if ps in ("up", "start")}
    for lv, r, ps in zip(level, resid_mm, passes, strict=True):
        if ps == "down" and round(lv, 6) in up:
            hyst = max(hyst, abs(r - up[round(lv, 6)]))
    return ProbeCalibration(
        probe,
        float(gain),
        float(offset),
        r2,
        int(pos.size),
        level.tolist(),
        y.tolist(),
        resid_mm.tolist(),
        list(passes),
        float(hyst),
        float(np.sqrt(np.mean(resid_mm**2))),
        meta=meta or {},
    )


class RoutinePoint(Protocol):
    """One point of the rail routine: where the rail stood (mm) and the probe's ADC counts there."""

    @property
    def position_mm(self) -> float: ...

    @property
    def samples(self) -> np.ndarray: ...


class RoutineSettings(Protocol):
    """The routine's settings: the pass label of every point (``passes()``) and its fields (``__dict__``)."""

    def passes(self) -> list[str]: ...


def fit_points(
    probe: str,
    points: list[RoutinePoint],
    settings: RoutineSettings,
    settle: float,
    source: str,
    channel: int | None = None,
) -> ProbeCalibration:
    """Fit a routine's points (dwell means after the ``settle`` fraction of each dwell): the one fit of
    ``tankside probe calibrate`` and the Probes page; ``source`` (the board's port) and ``channel`` (the board's
    probe input the routine sampled, when one was chosen) are kept in the metadata."""
    meta: dict[str, Any] = {"port": source, "settings": vars(settings), "settle_fraction": settle}
    if channel is not None:
        meta["channel"] = int(channel)
    return fit(
        probe,
        np.array([pt.position_mm for pt in points]),
        point_means([pt.samples for pt in points], settle),
        settings.passes(),
        meta=meta,
    )


def routine_probe(probe: str | None, channel: int | None) -> tuple[str, int]:
    """The name and board input of a calibration routine (the CLI's and the Probes page's one rule): ``channel`` c
    is stored as ``probe{c}`` (:func:`channel_probe`); a name alone is board input 0 (the routine's own input, as
    before a channel could be chosen).  :class:`ProbeCalibrationError` for neither, a negative channel, or a name
    that is not the channel's."""
    if channel is None:
        if not probe:
            raise ProbeCalibrationError("give the board probe input (channel) to calibrate, or a probe name")
        return probe, 0
    if channel < 0:
        raise ProbeCalibrationError(f"probe channel {channel} is negative: board inputs count from 0")
    name = channel_probe(channel)
    if probe and probe != name:
        raise ProbeCalibrationError(
            f"probe {probe!r} on channel {channel}: a board input's calibration is stored as {name!r} (the name "
            f"recordings convert channel {channel} with); leave the name out"
        )
    return name, int(channel)


def channel_probe(channel: int) -> str:
    """The probe name of board probe input ``channel``: its calibration is ``probes/probe{channel}.json``, the one a
    recording converts that channel's counts with."""
    return f"probe{int(channel)}"


def apply(cal: ProbeCalibration, reading: np.ndarray) -> np.ndarray:
    """Probe readings → water level (mm) relative to the calibration's level 0."""
    return (np.asarray(reading, dtype=float) - cal.offset) / cal.gain


def _path(data_dir: str | Path, probe: str) -> Path:
    if not probe or any(c in probe for c in "/\\.") or len(probe) > 64:
        raise ProbeCalibrationError(f"probe name {probe!r} must be 1-64 characters without / \\ or .")
    return Path(data_dir) / "probes" / f"{probe}.json"


def store(cal: ProbeCalibration, data_dir: str | Path) -> Path:
    """Make ``cal`` the probe's current calibration, keeping earlier ones in its history (atomic)."""
    path = _path(data_dir, cal.probe)
    doc: dict[str, Any] = {"probe": cal.probe, "current": None, "history": []}
    if path.exists():
        doc = json.loads(path.read_text())
    doc["history"].append(cal.to_dict())
    doc["current"] = cal.to_dict()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1))
    tmp.replace(path)
    return path


def load(data_dir: str | Path, probe: str) -> tuple[ProbeCalibration, list[ProbeCalibration]]:
    """Current calibration and the full history (oldest first) of ``probe``."""
    path = _path(data_dir, probe)
    if not path.exists():
        raise ProbeCalibrationError(f"probe {probe} has no calibration in {path.parent}")
    doc = json.loads(path.read_text())
    return ProbeCalibration(**doc["current"]), [ProbeCalibration(**h) for h in doc["history"]]
