"""Probe calibration fit: gain, offset, R², residuals, hysteresis, history."""

from __future__ import annotations

import numpy as np
import pytest
from tankside.pipeline.errors import ProbeCalibrationError
from tankside.pipeline.probes import calibration as pc


def _routine_positions() -> tuple[np.ndarray, list[str]]:
    moves = [4.0] * 13 + [-4.0] * 26 + [4.0] * 13
    pos = np.concatenate([[0.0], np.cumsum(moves)])
    return pos, ["start"] + ["up"] * 13 + ["down"] * 26 + ["up"] * 13


def test_fit_recovers_line_and_hysteresis() -> None:
    pos, passes = _routine_positions()
    gain, offset = -0.0123, 2.5  # volts per mm, volts
    reading = offset + gain * (-pos)
    reading[np.array(passes) == "down"] += 0.0123 * 0.2  # down pass reads 0.2 mm high
    cal = pc.fit("P2", pos, reading, passes)
    assert cal.points == 53
    assert cal.gain == pytest.approx(gain, rel=0.02)
    assert cal.hysteresis_mm == pytest.approx(0.2, rel=1e-3)  # Δ / fitted gain
    assert 0.99 < cal.r2 < 1.0
    clean = pc.fit("P2", pos, offset + gain * (-pos), passes)
    assert clean.gain == pytest.approx(gain, rel=1e-12) and clean.hysteresis_mm < 1e-9 and clean.r2 == pytest.approx(1)
    level = pc.apply(clean, np.array([offset, offset + gain * 10]))
    assert level == pytest.approx([0.0, 10.0])


def test_point_means_skip_settling() -> None:
    s = np.r_[np.full(50, 100.0), np.full(150, 10.0)]
    assert pc.point_means([s])[0] == 10.0
    assert pc.point_means([s], 0.0)[0] == pytest.approx(32.5)
    with pytest.raises(ProbeCalibrationError, match="no samples"):
        pc.point_means([np.array([])])


def test_bad_input_and_history(tmp_path) -> None:
    with pytest.raises(ProbeCalibrationError, match="same level"):
        pc.fit("P1", np.zeros(5), np.arange(5.0))
    pos, passes = _routine_positions()
    for g in (1.0, 1.1):
        pc.store(pc.fit("P1", pos, 3 + g * (-pos), passes), tmp_path)
    current, history = pc.load(tmp_path, "P1")
    assert current.gain == pytest.approx(1.1) and [h.gain for h in history] == pytest.approx([1.0, 1.1])
    with pytest.raises(ProbeCalibrationError, match="no calibration"):
        pc.load(tmp_path, "P9")
    with pytest.raises(ProbeCalibrationError, match="probe name"):
        pc.store(pc.fit("../x", pos, -pos, passes), tmp_path)
