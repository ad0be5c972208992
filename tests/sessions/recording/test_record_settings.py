"""Recording settings checks and the measured rate limits (sessions/recording/settings.py), exercised directly."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from tankside.sessions.errors import RecordingError
from tankside.sessions.recording.settings import LIMITS_FILE, RecordSettings, limit_key, measured_limit


def test_frames_and_a_valid_setting() -> None:
    s = RecordSettings(duration_s=2.5, fps=40.0)
    s.check()
    assert s.frames == 100


@pytest.mark.parametrize(
    ("kw", "why"),
    [
        ({"duration_s": 0.0}, r"duration 0.0 s must be in \(0, 3600\] s"),
        ({"duration_s": 5.0, "fps": 2000.0}, r"frame rate 2000.0 Hz must be in \(0, 1000\] Hz"),
        ({"duration_s": 5.0, "mode": "video"}, "mode 'video' must be raw or dots"),
        ({"duration_s": 1.0, "preroll_s": 1.0}, r"pre-roll 1.0 s must be in \[0, duration 1.0 s\)"),
    ],
)
def test_each_bad_setting_names_value_unit_and_limit(kw: dict, why: str) -> None:
    with pytest.raises(RecordingError, match=why):
        RecordSettings(**kw).check()


def test_measured_limit_is_read_per_size_and_mode(tmp_path: Path) -> None:
    assert measured_limit(tmp_path, 640, 480, "raw") is None  # nothing measured here yet
    (tmp_path / LIMITS_FILE).write_text(json.dumps({limit_key(640, 480, "raw"): {"sustainable_fps": 87.5}}))
    assert limit_key(640, 480, "raw") == "raw:640x480"
    assert measured_limit(tmp_path, 640, 480, "raw") == 87.5
    assert measured_limit(tmp_path, 640, 480, "dots") is None
