"""The wavemaker rig: drive geometry and the limits every plan is checked against.

Defaults are the thesis' rig (§2.3.2, Table 2.1): NEMA 23 stepper, 4 mm lead screw, 200 full steps
per revolution, micro-stepping 1–32 (10 used in the thesis: 2000 micro-steps/rev), 0.10 m/s
maximum linear speed (1500 rpm), 6 Hz maximum frequency (at 4 mm stroke).  A rig TOML file may
override any field in its ``[wavemaker]`` table (same names).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

from tankside.pipeline.errors import WaveformError


@dataclass(frozen=True)
class WavemakerRig:
    """Drive geometry (mm, steps) and limits (mm, mm/s, mm/s², Hz) of the plunger wavemaker."""

    lead_mm_per_rev: float = 4.0
    full_steps_per_rev: int = 200
    microstepping: int = 10
    max_speed_mm_s: float = 100.0
    max_frequency_hz: float = 6.0
    max_accel_mm_s2: float = 8000.0
    travel_min_mm: float = -25.0
    travel_max_mm: float = 25.0
    max_step_rate_hz: float = 50000.0  # 1500 rpm at 2000 micro-steps/rev; the firmware enforces it too
    watchdog_ms: int = 250
    depth_mm: float = 50.0  # still-water depth at the plunger
    wedge_angle_deg: float = 45.0  # plunger wedge angle θ (right-angled isosceles section)
    waterline_width_mm: float = 20.0  # b in eq. 2.17: wetted width at the initial submergence
    homing_speed_mm_s: float = 5.0
    homing_max_travel_mm: float = 200.0

    def __post_init__(self) -> None:
        if not (isinstance(self.microstepping, int) and 1 <= self.microstepping <= 32):
            raise WaveformError(f"micro-stepping {self.microstepping} is outside the driver range 1..32")
        for name in (
            "lead_mm_per_rev",
            "max_speed_mm_s",
            "max_frequency_hz",
            "max_accel_mm_s2",
            "max_step_rate_hz",
            "depth_mm",
            "waterline_width_mm",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise WaveformError(f"rig {name} = {v} must be finite and > 0")
        if not self.travel_min_mm < 0 < self.travel_max_mm:
            raise WaveformError(f"rig travel {self.travel_min_mm}..{self.travel_max_mm} mm must contain 0 mm")

    @property
    def steps_per_rev(self) -> int:
        return self.full_steps_per_rev * self.microstepping

    @property
    def step_mm(self) -> float:
        """Plunger travel per micro-step, mm."""
        return self.lead_mm_per_rev / self.steps_per_rev

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_toml(cls, path: str | Path | None, **overrides: Any) -> WavemakerRig:
        """Rig from the ``[wavemaker]`` table of a TOML file (missing keys keep defaults), then overrides."""
        rig = cls()
        if path is not None:
            try:
                data = tomllib.loads(Path(path).read_text())
            except (OSError, tomllib.TOMLDecodeError) as exc:
                raise WaveformError(f"rig config {path}: {exc}") from None
            table = dict(data.get("wavemaker", {}))
            known = {f.name for f in fields(cls)}
            unknown = sorted(set(table) - known)
            if unknown:
                raise WaveformError(f"rig config {path}: unknown [wavemaker] keys {unknown}")
            rig = replace(rig, **table)
        given = {k: v for k, v in overrides.items() if v is not None}
        return replace(rig, **given) if given else rig
