"""QTM TSV exports of every documented layout (QTM 2.x/2010 to 2026), read right or refused naming the line.

Each file is written by :mod:`qtm_files` the way QTM writes it; the truth is known, so a misread shows.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from qtm_files import body_motion, qtm_3d, qtm_6d, zyx_angles
from tankside.pipeline.wec.rigid_body import angles_from_rotation
from tankside.server.cli import build_app
from tankside.sessions.errors import ProductError
from tankside.sessions.wec.qtm import read_qtm_tsv
from typer.testing import CliRunner

T = np.arange(200) / 100.0


def _markers() -> np.ndarray:
    xyz = np.stack(
        [np.stack([100 + 10 * np.sin(T), 2 * T, 30 + np.cos(T)], 1), np.stack([50 - T, T, 10 + 0 * T], 1)], 1
    )
    xyz[7, 1] = np.nan
    xyz[8:12, 0] = np.nan
    return xyz


def _import(path: Path) -> dict:  # type: ignore[type-arg]
    res = CliRunner().invoke(build_app(), ["wec", "import", str(path), "--json"])
    assert res.exit_code == 0, res.output
    return json.loads(res.output)  # type: ignore[no-any-return]


@pytest.mark.parametrize("frame_time", [True, False])
def test_3d_qtm_2010_layout(tmp_path: Path, frame_time: bool) -> None:
    """QTM 2.x: no FILE_VERSION, no TRAJECTORY_TYPES, no column-name row; missing markers as 0 0 0."""
    xyz = _markers()
    p = qtm_3d(tmp_path / "m2010.tsv", T, xyz, ["slide", "shell"], version="2010", frame_time=frame_time, freq=100)
    d = read_qtm_tsv(p)
    assert d.kind == "3D" and d.names == ["slide", "shell"] and np.allclose(d.t_s, T)
    ok = np.isfinite(xyz)
    assert np.allclose(d.xyz[ok], xyz[ok], atol=1e-5) and np.isnan(d.xyz[~ok]).all()
    assert d.missing[:, 0].sum() == 4 and d.missing[:, 1].sum() == 1
    info = _import(p)
    assert info["kind"] == "3d" and info["rate_hz"] == 100 and info["frames"] == 200 and info["t0_s"] == 0
    assert info["markers"] == [{"name": "slide", "missing_frames": 4}, {"name": "shell", "missing_frames": 1}]
    assert info["bodies"] == [] and info["layout"]["file_version"] == "before 2.0.0"


def test_3d_current_layout_checks_column_names(tmp_path: Path) -> None:
    xyz = _markers()
    d = read_qtm_tsv(qtm_3d(tmp_path / "m.tsv", T + 3.0, xyz, ["slide", "shell"]))
    assert d.layout["column_names"] and d.trajectory_types == ["Measured", "Measured"]
    assert d.t_s[0] == pytest.approx(3.0)  # a trimmed export: time starts where the trim did
    bad = qtm_3d(tmp_path / "swapped.tsv", T, xyz, ["slide", "shell"], column_labels=["shell", "slide"])
    with pytest.raises(
        ProductError,
        match=r"line 13, column 3: column 'shell X' names 'shell' where MARKER_NAMES "
        r"lists 'slide'",
    ):
        read_qtm_tsv(bad)


def test_6d_several_bodies_current_layout(tmp_path: Path) -> None:
    bodies = [(f"B{k}", *body_motion(T, seed=k)) for k in range(2)]
    d = read_qtm_tsv(qtm_6d(tmp_path / "two_6D.tsv", T, bodies))
    assert d.kind == "6D" and d.names == ["B0", "B1"] and d.angles is not None and not d.notes
    for k, (_, pos, R) in enumerate(bodies):
        assert np.allclose(d.xyz[:, k], pos, atol=1e-5)
        assert np.allclose(d.angles[:, k], angles_from_rotation(R), atol=2e-5)
    assert d.angle_names == ["Roll", "Pitch", "Yaw"] and not d.missing.any()


@pytest.mark.parametrize("column_names", [False, True])
def test_6d_older_layout_separators_no_frame_time(tmp_path: Path, column_names: bool) -> None:
    """Three bodies, an empty column between them, no Frame/Time: 3·16 + 2 = 50 columns, the width of one body
    block less than 'with Frame/Time' would be for … exactly 50 too; today's reader took B0's X, Y as frame, time."""
    bodies = [(f"B{k}", *body_motion(T, seed=k)) for k in range(3)]
    p = qtm_6d(
        tmp_path / "old_6D.tsv",
        T,
        bodies,
        frame_time=False,
        separators=True,
        column_names=column_names,
        version="2010",
        freq=100,
    )
    d = read_qtm_tsv(p)
    assert d.angles is not None
    assert np.allclose(d.t_s, T)  # frame / FREQUENCY, not body 0's Y
    for k, (_, pos, R) in enumerate(bodies):
        assert np.allclose(d.xyz[:, k], pos, atol=1e-5)
        assert np.allclose(d.angles[:, k], angles_from_rotation(R), atol=2e-5)
    assert d.layout["separator_columns"] == 2 and not d.layout["time_column"]
    info = _import(p)
    assert info["kind"] == "6d" and [b["name"] for b in info["bodies"]] == ["B0", "B1", "B2"]


def test_6d_unsolved_frames_are_missing(tmp_path: Path) -> None:
    bodies = [(f"B{k}", *body_motion(T, seed=k)) for k in range(2)]
    p = qtm_6d(tmp_path / "gaps_6D.tsv", T, bodies, unsolved={0: [5, 6, 7], 1: [150]})
    d = read_qtm_tsv(p)
    assert d.angles is not None and d.residual_mm is not None
    assert np.flatnonzero(d.missing[:, 0]).tolist() == [5, 6, 7] and np.flatnonzero(d.missing[:, 1]).tolist() == [150]
    assert np.isnan(d.xyz[5:8, 0]).all() and np.isnan(d.angles[5:8, 0]).all() and np.isnan(d.residual_mm[150, 1])
    assert np.isfinite(d.xyz[4, 0]).all()
    info = _import(p)
    assert info["bodies"] == [{"name": "B0", "missing_frames": 3}, {"name": "B1", "missing_frames": 1}]


def test_6d_custom_euler_order_is_recomputed_from_rot(tmp_path: Path) -> None:
    """An older export with ' Yaw  Pitch  Roll' columns (R = Rz·Ry·Rx): not read as roll, pitch, yaw."""
    pos, R = body_motion(T, seed=3, yaw0_deg=40.0)
    p = qtm_6d(tmp_path / "ypr_6D.tsv", T, [("float", pos, R)], euler="Yaw Pitch Roll")
    text = p.read_text().replace("\tYaw\tPitch\tRoll\t", "\t Yaw\t Pitch\t Roll\t")  # leading blanks, as written
    p.write_text(text)
    d = read_qtm_tsv(p)
    assert d.angles is not None and d.file_angles is not None
    assert np.allclose(d.angles[:, 0], angles_from_rotation(R), atol=2e-5)
    assert np.allclose(d.file_angles[:, 0], zyx_angles(R), atol=2e-5)  # the columns as the file has them
    assert d.angle_names == ["Yaw", "Pitch", "Roll"]
    assert len(d.notes) == 1 and "Yaw, Pitch, Roll" in d.notes[0] and "recomputed from Rot" in d.notes[0]


def test_refusals_name_the_line(tmp_path: Path) -> None:
    bodies = [(f"B{k}", *body_motion(T[:20], seed=k)) for k in range(2)]
    p = qtm_6d(tmp_path / "n.tsv", T[:20], bodies)
    text = p.read_text()
    (tmp_path / "count.tsv").write_text(text.replace("NO_OF_BODIES\t2", "NO_OF_BODIES\t3"))
    with pytest.raises(ProductError, match=r"line 4: NO_OF_BODIES is 3 but BODY_NAMES \(line 11\) lists 2"):
        read_qtm_tsv(tmp_path / "count.tsv")
    (tmp_path / "angle.tsv").write_text(text.replace("\tResidual\tRot[0]", "\tResidue\tRot[0]", 1))
    with pytest.raises(ProductError, match=r"line 12, column \d+: column name 'Residue' where 'B0' Residual"):
        read_qtm_tsv(tmp_path / "angle.tsv")
    lines = text.splitlines()
    lines[15] = lines[15].replace("\t", "\tabc\t", 1)
    (tmp_path / "cell.tsv").write_text("\n".join(lines) + "\n")
    with pytest.raises(ProductError, match=r"line 16"):
        read_qtm_tsv(tmp_path / "cell.tsv")
    keywords = ("Frame", "NO_", "FREQ", "TIME", "DESC", "DATA", "FILE", "ANALOG")
    no_head = "\n".join(ln for ln in text.splitlines() if not ln.startswith(keywords))
    (tmp_path / "width.tsv").write_text(no_head.replace("BODY_NAMES\tB0\tB1", "BODY_NAMES\tB0") + "\n")
    with pytest.raises(ProductError, match=r"line 2: rows have 34 columns; 1 body: 16 \(\+2 for frame and time"):
        read_qtm_tsv(tmp_path / "width.tsv")
    res = CliRunner().invoke(build_app(), ["wec", "import", str(tmp_path / "count.tsv"), "--json"])
    assert res.exit_code == 2 and "NO_OF_BODIES is 3" in res.output
