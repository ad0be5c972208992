"""Two motion-capture systems brought into one world frame (sessions/wec/align.py), exercised directly: stereo
TRACKS.nc against a QTM 3D export of the same markers in another frame and on a later clock."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from qtm_files import write_qtm_3d
from tankside.pipeline.wec.markers import MarkerTracks
from tankside.pipeline.wec.rigid_body import rotation_from_angles
from tankside.sessions.errors import ProductError
from tankside.sessions.wec.align import align_positions
from tankside.sessions.wec.tracks_nc import write_tracks


def _body(t: np.ndarray) -> np.ndarray:
    """Three markers on a float pitching 5° at 0.8 Hz about y and heaving 10 mm: (T, 3, 3) mm."""
    local = np.array([[0.0, 0.0, 0.0], [200.0, 0.0, 0.0], [0.0, 150.0, 20.0]])
    out = np.empty((len(t), 3, 3))
    for i, ti in enumerate(t):
        R = rotation_from_angles(0.0, np.deg2rad(5.0) * np.sin(2 * np.pi * 0.8 * ti), 0.0)
        out[i] = local @ R.T + [600.0, 50.0, 10.0 * np.sin(2 * np.pi * 0.8 * ti + 0.3)]
    return out


def test_reference_markers_are_mapped_onto_the_stereo_frame(tmp_path: Path) -> None:
    t = np.arange(0, 8, 0.02)
    xyz = _body(t)
    n = len(t)
    tracks = MarkerTracks(
        t_s=t,
        xyz=xyz,
        residual_px=np.zeros((n, 3)),
        uv=np.zeros((n, 2, 3, 2)),
        status=np.zeros((n, 3), np.int8),
        names=["a", "b", "c"],
    )
    tp = write_tracks(tmp_path / "TRACKS.nc", tracks)
    R = rotation_from_angles(0.0, 0.0, np.deg2rad(30.0))  # QTM's frame: turned 30° about z, shifted, 0.4 s later
    tq = np.arange(0, 8, 0.01) + 0.4
    ref = (_body(tq - 0.4) - [100.0, 0.0, 0.0]) @ R.T + [1000.0, -200.0, 300.0]
    qp = write_qtm_3d(tmp_path / "qtm.tsv", tq, ref, ["A", "B", "C"])
    al = align_positions(tp, qp, "z", marker=1)
    assert al.rms_mm < 0.5 and al.lag_s == pytest.approx(-0.4, abs=0.02)  # the reference clock runs 0.4 s late
    assert al.measured.unit == al.reference.unit == "mm" and al.reference.name == "B z (aligned)"
    back = np.interp(t, al.reference.t_s + al.lag_s, al.reference.values)
    ok = (t > 1) & (t < 7)
    assert np.allclose(back[ok], xyz[ok, 1, 2], atol=0.5)


def test_alignment_refusals_name_the_problem(tmp_path: Path) -> None:
    with pytest.raises(ProductError, match="applies to x, y or z positions, not 'pitch'"):
        align_positions(tmp_path / "TRACKS.nc", tmp_path / "q.tsv", "pitch")
    with pytest.raises(ProductError, match="needs the reference markers' 3D positions"):
        align_positions(tmp_path / "TRACKS.nc", tmp_path / "q.csv", "x")
