"""Settings of one recording and the measured rate limits the recorder enforces before it starts."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from tankside.sessions.archive.rawstore import DEFAULT_CODEC
from tankside.sessions.errors import RecordingError

LIMITS_FILE = "recording_limits.json"  # measured sustainable rates, written by `tankside bench record`


@dataclass
class RecordSettings:
    duration_s: float
    fps: float = 100.0
    preroll_s: float = 0.5
    mode: str = "raw"  # raw | dots
    decimate: int = 10  # dots mode: keep raw frames every N frames
    codec: str = DEFAULT_CODEC
    writers: int = 2
    buffer_mb: float = 512.0  # frame memory the camera side holds before a frame is dropped (bounds station RAM)
    probe_hz: float = 100.0
    live: bool = True
    live_hz: float = 5.0  # raw mode: live preview reconstructions per second (the rest of the CPU stores frames)

    def check(self) -> None:
        if not 0 < self.duration_s <= 3600:
            raise RecordingError(f"duration {self.duration_s} s must be in (0, 3600] s")
        if not 0 < self.fps <= 1000:
            raise RecordingError(f"frame rate {self.fps} Hz must be in (0, 1000] Hz")
        if self.mode not in ("raw", "dots"):
            raise RecordingError(f"mode {self.mode!r} must be raw or dots")
        if self.preroll_s < 0 or self.preroll_s >= self.duration_s:
            raise RecordingError(f"pre-roll {self.preroll_s} s must be in [0, duration {self.duration_s} s)")

    @property
    def frames(self) -> int:
        return round(self.duration_s * self.fps)


def limit_key(width: int, height: int, mode: str) -> str:
    return f"{mode}:{width}x{height}"


def measured_limit(data_dir: Path, width: int, height: int, mode: str) -> float | None:
    """The measured sustainable frame rate (Hz) for this size and mode, if one was measured here."""
    p = Path(data_dir) / LIMITS_FILE
    if not p.exists():
        return None
    val = json.loads(p.read_text()).get(limit_key(width, height, mode), {}).get("sustainable_fps")
    return None if val is None else float(val)
