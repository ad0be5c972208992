"""`tankside wec compare` against QTM 6D exports of several layouts: Euler orders, several bodies, yaw across ±180°,
and a QTM clock that starts 35 s after the stereo one."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from qtm_files import qtm_6d
from tankside.pipeline.wec.markers import MarkerTracks
from tankside.pipeline.wec.rigid_body import rotation_from_angles
from tankside.server.cli import build_app
from tankside.sessions.wec.tracks_nc import write_tracks
from typer.testing import CliRunner

BODY = np.array([[60.0, 0, 0], [0, 45.0, 0], [-50.0, -20.0, 0], [0, 0, 35.0]])  # four stickers, mm


def _cli(*args: object):  # type: ignore[no-untyped-def]
    return CliRunner().invoke(build_app(), [str(a) for a in args])


def _rpy(t: np.ndarray, yaw0: float = 0.0, yaw_amp: float = 15.0, tilt: float = 1.0) -> np.ndarray:
    return np.stack(
        [
            tilt * 10 * np.sin(2 * np.pi * 0.5 * t) * np.sin(2 * np.pi * 0.0473 * t),
            tilt * 8 * np.sin(2 * np.pi * 0.7 * t) * np.sin(2 * np.pi * 0.04 * t + 0.3),
            yaw0 + yaw_amp * np.sin(2 * np.pi * 0.2 * t) * np.sin(2 * np.pi * 0.03 * t + 0.2),
        ],
        1,
    )


def _tracks(path: Path, t: np.ndarray, rpy_deg: np.ndarray) -> Path:
    R = np.stack([rotation_from_angles(*np.deg2rad(a)) for a in rpy_deg])
    pos = np.stack([100 + 0 * t, 20 * np.sin(t), 5 * np.cos(t)], 1)
    xyz = np.einsum("tij,kj->tki", R, BODY) + pos[:, None] + np.random.default_rng(5).normal(0, 0.02, (len(t), 4, 3))
    tr = MarkerTracks(
        t_s=t,
        xyz=xyz,
        residual_px=np.zeros((len(t), 4)),
        uv=np.zeros((len(t), 2, 4, 2)),
        status=np.zeros((len(t), 4), np.int8),
        names=["M0", "M1", "M2", "M3"],
    )
    return write_tracks(path, tr)


def _body(t: np.ndarray, rpy_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    R = np.stack([rotation_from_angles(*np.deg2rad(a)) for a in rpy_deg])
    return np.stack([-195 + 0 * t, 2 + 0 * t, 1 + 0 * t], 1), R


def test_custom_euler_order_compared_in_the_standard_one(tmp_path: Path) -> None:
    """QTM columns ' Yaw Pitch Roll' (R = Rz·Ry·Rx): roll against them was yaw; now from Rot[], and said."""
    ts, tq = np.arange(0, 40, 0.02), np.arange(0, 40, 0.01)
    nc = _tracks(tmp_path / "T.nc", ts, _rpy(ts))
    ref = qtm_6d(tmp_path / "ypr_6D.tsv", tq, [("FLOAT", *_body(tq, _rpy(tq)))], euler="Yaw Pitch Roll")
    for q in ("roll", "pitch", "yaw"):
        res = _cli("wec", "compare", nc, ref, "--quantity", q, "--json")
        assert res.exit_code == 0, res.output
        d = json.loads(res.output)
        assert d["rmse_deg"] < 0.05 and abs(d["lag_s"]) < 0.003, (q, d)
        assert "Yaw, Pitch, Roll" in d["reference_notes"][0] and d["lag_confidence"] == "sure"
    text = _cli("wec", "compare", nc, ref, "--quantity", "roll")
    assert "note: body 'FLOAT': angle columns Yaw, Pitch, Roll" in text.output and "correlation" in text.output


def test_second_body_of_an_older_multi_body_export(tmp_path: Path) -> None:
    ts, tq = np.arange(0, 40, 0.02), np.arange(0, 40, 0.01)
    nc = _tracks(tmp_path / "T.nc", ts, _rpy(ts))
    other = _body(tq, _rpy(tq[::-1]))
    ref = qtm_6d(
        tmp_path / "old_6D.tsv",
        tq,
        [("FRAME", *other), ("FLOAT", *_body(tq, _rpy(tq))), ("PTO", *other)],
        frame_time=False,
        separators=True,
        column_names=False,
        version="2010",
    )
    res = _cli("wec", "compare", nc, ref, "--quantity", "pitch", "--column", "FLOAT", "--json")
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["rmse_deg"] < 0.05
    bad = _cli("wec", "compare", nc, ref, "--quantity", "pitch", "--column", "HULL")
    assert bad.exit_code == 2 and "no body 'HULL' (BODY_NAMES lists FRAME, FLOAT, PTO)" in bad.output


def test_yaw_across_180_and_a_clock_35_s_late(tmp_path: Path) -> None:
    """Pure yaw about 170° ± 25° (QTM wraps it at ±180°), QTM's clock zero 35 s into the stereo record."""
    ts = np.arange(0, 60, 0.02)
    tq = np.arange(0, 60, 0.01)
    rpy_s = _rpy(ts, yaw0=170.0, yaw_amp=25.0, tilt=0.0)
    nc = _tracks(tmp_path / "T.nc", ts, rpy_s)
    ref = qtm_6d(
        tmp_path / "yaw_6D.tsv", tq, [("FLOAT", *_body(tq, _rpy(tq + 35.0, yaw0=170.0, yaw_amp=25.0, tilt=0.0)))]
    )
    res = _cli("wec", "compare", nc, ref, "--quantity", "yaw", "--remove-offset", "--json")
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert d["lag_s"] == pytest.approx(35.0, abs=0.003) and d["lag_confidence"] == "sure"
    assert d["rmse_deg"] < 0.05 and d["unwrapped"] and d["offset"] == pytest.approx(-170.0, abs=0.05)
    assert d["lag_overlap_s"] == pytest.approx(25.0, abs=0.1)
