"""A measured trace against a reference one from files (sessions/wec/compare.py), exercised directly on CSVs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from tankside.sessions.errors import ProductError
from tankside.sessions.wec.compare import compare_files


def _csv(path: Path, t: np.ndarray, column: str, v: np.ndarray) -> Path:
    path.write_text(f"t_s,{column}\n" + "".join(f"{a:.4f},{b:.6f}\n" for a, b in zip(t, v, strict=True)))
    return path


def motion(t: np.ndarray) -> np.ndarray:
    """A marker distance (mm) with two tones, so the lag is unambiguous."""
    return 100 + 20 * np.sin(2 * np.pi * 0.7 * t) + 5 * np.sin(2 * np.pi * 1.9 * t)


def test_lag_and_statistics_of_two_clocks(tmp_path: Path) -> None:
    t = np.arange(0, 20, 0.01)
    ref = _csv(tmp_path / "qtm.csv", t, "distance_mm", motion(t))
    meas = _csv(tmp_path / "stereo.csv", t, "distance_mm", motion(t - 0.25) * 1.01)  # 0.25 s late, 1 % long
    res, s, q, extra = compare_files(meas, ref)
    assert s.unit == q.unit == "mm" and extra == {}
    assert res.lag_s == pytest.approx(0.25, abs=0.01)
    assert res.mean_percent_difference == pytest.approx(1.0, abs=0.2)
    assert res.n_samples > 1500


def test_units_must_agree(tmp_path: Path) -> None:
    t = np.arange(0, 5, 0.01)
    ref = _csv(tmp_path / "q.csv", t, "pitch_deg", np.sin(t))
    meas = _csv(tmp_path / "s.csv", t, "heave_mm", np.sin(t))
    with pytest.raises(ProductError, match="reference pitch_deg is in deg, measured heave_mm in mm"):
        compare_files(meas, ref)
