"""QTM TSV import against samples written here in QTM's documented layout; TRACKS.nc round trip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from qtm_files import write_qtm_3d, write_qtm_6d
from tankside.pipeline.wec.markers import MarkerTracks
from tankside.pipeline.wec.rigid_body import angles_from_rotation
from tankside.sessions.errors import OutputError, ProductError
from tankside.sessions.wec.qtm import read_qtm_tsv, read_trace_csv
from tankside.sessions.wec.tracks_nc import read_tracks, write_tracks


def test_qtm_3d_export(tmp_path: Path) -> None:
    t = np.arange(50) / 100.0
    xyz = np.stack([np.stack([100 + t, 2 * t, 30 + np.sin(t)], 1), np.stack([50 - t, t, 10 + 0 * t], 1)], 1)
    xyz[7, 1] = np.nan  # QTM writes a missing marker as 0 0 0
    d = read_qtm_tsv(write_qtm_3d(tmp_path / "piston.tsv", t, xyz, ["slide", "shell"]))
    assert d.kind == "3D" and d.names == ["slide", "shell"] and d.frequency_hz == 100.0
    assert d.events == [("start", 3, 0.02)] and d.trajectory_types == ["Measured", "Measured"]
    assert d.header["FILE_VERSION"] == ["2.0.0"] and d.frame[0] == 1
    assert np.allclose(d.t_s, t)
    assert np.all(np.isnan(d.xyz[7, 1])) and np.isfinite(d.xyz[7, 0]).all()
    ok = np.isfinite(xyz)
    assert np.allclose(d.xyz[ok], xyz[ok], atol=5e-4)
    bare = read_qtm_tsv(write_qtm_3d(tmp_path / "bare.tsv", t, xyz, ["slide", "shell"], freq=50, with_columns=False))
    assert np.allclose(bare.t_s, np.arange(50) / 50.0)  # no time column: frame / FREQUENCY


def test_qtm_6d_export(tmp_path: Path) -> None:
    t = np.arange(20) / 100.0
    rpy = np.stack([0.5 + 0 * t, 10 * np.sin(2 * np.pi * 0.7 * t), -3 + 0 * t], 1)
    pos = np.stack([-195 + t, 2 + 0 * t, 1 + t], 1)
    d = read_qtm_tsv(write_qtm_6d(tmp_path / "fender_6D.tsv", t, pos, rpy))
    assert d.kind == "6D" and d.names == ["FENDER"]
    assert d.rotation is not None and d.angles is not None and d.residual_mm is not None
    assert np.allclose(np.degrees(d.angles[:, 0]), rpy, atol=1e-6)
    assert np.allclose(np.degrees(angles_from_rotation(d.rotation[:, 0])), rpy, atol=1e-3)  # matrix agrees
    assert np.allclose(d.xyz[:, 0], pos, atol=1e-6) and np.allclose(d.residual_mm, 0.8)


def test_qtm_rotation_layout_matches_a_real_export(tmp_path: Path) -> None:
    """A row of a real QTM 6D export (small angles): Rot[] is column by column and R = Rx·Ry·Rz."""
    row = (
        "1\t0.00000\t-194.91974\t2.24150\t0.99661\t-0.65630\t0.09391\t0.05772\t4.98536\t1.00000\t0.00099\t"
        "-0.00165\t-0.00101\t0.99993\t-0.01145\t0.00164\t0.01145\t0.99993\t"
    )
    text = (
        "NO_OF_FRAMES\t1\nNO_OF_CAMERAS\t4\nNO_OF_BODIES\t1\nFREQUENCY\t100\nDATA_INCLUDED\t6D\nBODY_NAMES\tPSVH\n"
        "Frame\tTime\tPSVH X\tY\tZ\tRoll\tPitch\tYaw\tResidual\t"
        + "\t".join(f"Rot[{k}]" for k in range(9))
        + "\n"
        + row
        + "\n"
    )
    (tmp_path / "r.tsv").write_text(text)
    d = read_qtm_tsv(tmp_path / "r.tsv")
    assert d.rotation is not None
    assert np.allclose(np.degrees(angles_from_rotation(d.rotation[0, 0])), [-0.6563, 0.09391, 0.05772], atol=0.003)


def test_qtm_bad_files(tmp_path: Path) -> None:
    t = np.arange(10) / 100.0
    xyz = np.ones((10, 1, 3))
    with pytest.raises(ProductError, match="NO_OF_FRAMES"):
        read_qtm_tsv(write_qtm_3d(tmp_path / "cut.tsv", t, xyz, ["a"], frames=12))
    (tmp_path / "nohead.tsv").write_text("1\t0.0\t1\t2\t3\n")
    with pytest.raises(ProductError, match="MARKER_NAMES"):
        read_qtm_tsv(tmp_path / "nohead.tsv")
    (tmp_path / "wide.tsv").write_text("DATA_INCLUDED\t3D\nMARKER_NAMES\ta\n1\t0.0\t1\t2\t3\t4\n")
    with pytest.raises(ProductError, match="columns"):
        read_qtm_tsv(tmp_path / "wide.tsv")


def test_trace_csv(tmp_path: Path) -> None:
    (tmp_path / "p.csv").write_text("t_s,pitch_deg\n0,1.5\n0.01,\n0.02,1.7\n")
    t, cols = read_trace_csv(tmp_path / "p.csv")
    assert np.allclose(t, [0, 0.01, 0.02]) and np.isnan(cols["pitch_deg"][1])
    (tmp_path / "q.csv").write_text("time,x\n0,1\n")
    with pytest.raises(ProductError, match="t_s"):
        read_trace_csv(tmp_path / "q.csv")


def test_tracks_nc_round_trip_and_atomic(tmp_path: Path) -> None:
    T, N = 12, 3
    rng = np.random.default_rng(0)
    tr = MarkerTracks(
        t_s=np.arange(T) / 100.0,
        xyz=rng.normal(size=(T, N, 3)),
        residual_px=rng.random((T, N)),
        uv=rng.random((T, 2, N, 2)) * 600,
        status=np.zeros((T, N), np.int8),
        names=["a", "b", "c"],
    )
    tr.xyz[3, 1] = np.nan
    tr.status[3, 1] = 2
    out = write_tracks(tmp_path / "TRACKS.nc", tr, {"calibration_sha256": "abc"})
    back = read_tracks(out)
    assert back.names == ["a", "b", "c"]
    assert np.allclose(back.xyz, tr.xyz, equal_nan=True) and np.array_equal(back.status, tr.status)
    assert np.allclose(back.uv, tr.uv) and np.allclose(back.residual_px, tr.residual_px, atol=1e-6)
    import xarray as xr

    with xr.open_dataset(out) as ds:
        assert ds["x"].attrs["units"] == "mm" and ds.attrs["calibration_sha256"] == "abc"
        assert ds.attrs["fps"] == pytest.approx(100.0)
    with pytest.raises(OutputError, match="does not exist"):
        write_tracks(tmp_path / "nowhere" / "T.nc", tr)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["TRACKS.nc"]  # no temporary left behind
