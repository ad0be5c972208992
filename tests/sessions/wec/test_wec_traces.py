"""One motion trace out of CSV, QTM 3D and QTM 6D files (sessions/wec/traces.py), exercised directly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from qtm_files import write_qtm_3d, write_qtm_6d
from tankside.sessions.errors import ProductError
from tankside.sessions.wec.traces import load_trace, unit_of

T = np.arange(200) / 100.0


def test_csv_trace_takes_its_unit_from_the_column(tmp_path: Path) -> None:
    p = tmp_path / "pitch.csv"
    p.write_text("t_s,pitch_deg\n" + "".join(f"{t:g},{np.sin(t):.6f}\n" for t in T))
    tr = load_trace(p)
    assert tr.unit == "deg" and tr.name == "pitch_deg" and np.allclose(tr.values, np.sin(T), atol=1e-6)
    assert unit_of("heave_mm") == "mm"
    with pytest.raises(ProductError, match="does not name its unit"):
        unit_of("heave")


def test_qtm_3d_distance_and_6d_pitch(tmp_path: Path) -> None:
    xyz = np.full((len(T), 2, 3), 50.0)  # (0, 0, 0) would read as missing, as QTM writes it
    xyz[:, 1, 0] = 150.0 + 5.0 * np.sin(2 * np.pi * T)  # marker B moves along x, 100 ± 5 mm from marker A
    d = load_trace(write_qtm_3d(tmp_path / "m.tsv", T, xyz, ["A", "B"]))
    assert d.unit == "mm" and d.name == "distance A-B"
    assert np.allclose(d.values, xyz[:, 1, 0] - 50.0, atol=1e-3)
    rpy = np.zeros((len(T), 3))
    rpy[:, 1] = 4.0 * np.sin(2 * np.pi * T)
    p6 = write_qtm_6d(tmp_path / "b_6D.tsv", T, np.zeros((len(T), 3)), rpy)
    pitch = load_trace(p6)
    assert pitch.unit == "deg" and pitch.name == "FENDER pitch"
    assert np.allclose(pitch.values, rpy[:, 1], atol=1e-3)
    with pytest.raises(ProductError, match="no body 'HULL'"):
        load_trace(p6, column="HULL")


def test_unknown_files_and_quantities_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ProductError, match=r"unknown trace type '\.txt'"):
        load_trace(tmp_path / "x.txt")
    xyz = np.zeros((len(T), 1, 3))
    with pytest.raises(ProductError, match="distance needs two markers"):
        load_trace(write_qtm_3d(tmp_path / "one.tsv", T, xyz, ["A"]))
