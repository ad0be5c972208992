"""`tankside wec track|compare|decay|power` end to end through the real Typer app."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from qtm_files import write_qtm_3d
from tankside.pipeline.calibration.formats import write_json
from tankside.pipeline.flume.render import FlumeRenderer, Optics
from tankside.pipeline.flume.scene import CameraSpec, FlumeScene
from tankside.pipeline.wec.markers import MarkerTracks
from tankside.server.cli import build_app
from tankside.sessions.wec.tracks_nc import read_tracks, write_tracks
from typer.testing import CliRunner

runner = CliRunner()


def _cli(*args: str):  # type: ignore[no-untyped-def]
    return runner.invoke(build_app(), [str(a) for a in args])


def _decay_csv(path: Path, zeta: float, fn: float = 0.7) -> Path:
    t = np.arange(0, 30, 0.01)
    wn = 2 * np.pi * fn
    x = 5.0 * np.exp(-zeta * wn * t) * np.cos(wn * np.sqrt(1 - zeta**2) * t)
    path.write_text("t_s,pitch_deg\n" + "\n".join(f"{a:.4f},{b:.6f}" for a, b in zip(t, x, strict=True)) + "\n")
    return path


def test_decay_json_contract(tmp_path: Path) -> None:
    p = _decay_csv(tmp_path / "decay.csv", 0.136)
    res = _cli("wec", "decay", p, "--json")
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert {"damping_ratio", "natural_frequency_hz", "damped_frequency_hz", "peaks_used"} <= set(d)
    assert "critical_damping" not in d
    assert d["damping_ratio"] == pytest.approx(0.136, rel=0.01)
    assert d["natural_frequency_hz"] == pytest.approx(0.7, rel=0.01)
    res = _cli("wec", "decay", p, "--inertia", "1.4533", "--stiffness", "62.4", "--json")
    assert json.loads(res.output)["critical_damping"] == pytest.approx(2 * np.sqrt(1.4533 * 62.4))


def test_decay_table_with_no_pto(tmp_path: Path) -> None:
    a, b = _decay_csv(tmp_path / "six.csv", 0.136), _decay_csv(tmp_path / "nopto.csv", 0.089)
    res = _cli("wec", "decay", a, b, "--no-pto", b, "--inertia", "1.4533", "--stiffness", "62.4", "--json")
    assert res.exit_code == 0, res.output
    rows = {Path(r["trace"]).name: r for r in json.loads(res.output)["tests"]}
    assert rows["six.csv"]["pto_damping_ratio"] == pytest.approx(0.047, abs=0.002)
    assert rows["nopto.csv"]["pto_damping_ratio"] == 0.0
    text = _cli("wec", "decay", a, b, "--no-pto", b)
    assert "PTO damping ratio" in text.output
    bad = _cli("wec", "decay", a, "--no-pto", b)
    assert bad.exit_code == 2 and "--no-pto" in bad.output


def test_power_json(tmp_path: Path) -> None:
    t = np.arange(0, 40, 0.005)
    th_deg = 5.0 * np.sin(2 * np.pi * 0.6 * t)
    p = tmp_path / "pitch.csv"
    p.write_text("t_s,pitch_deg\n" + "\n".join(f"{a:.4f},{b:.6f}" for a, b in zip(t, th_deg, strict=True)))
    win = f"5:{5 + 10 / 0.6:.6f}"
    res = _cli(
        "wec", "power", p, "--damping", "0.876", "--stiffness", "62.4", "--scale", "10", "--window", win, "--json"
    )
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    expect = 0.876 * np.deg2rad(5.0) ** 2 * (2 * np.pi * 0.6) ** 2 / 2
    assert d["mean_power_w"] == pytest.approx(expect, rel=2e-3)
    assert d["mean_power_full_w"] == pytest.approx(expect * 10**3.5, rel=2e-3)
    assert d["damping_full"] == pytest.approx(0.876 * 10**4.5)
    bad = _cli("wec", "power", p, "--damping", "-1")
    assert bad.exit_code == 2 and "damping -1" in bad.output
    (tmp_path / "nounit.csv").write_text("t_s,pitch\n0,1\n")
    bad = _cli("wec", "power", tmp_path / "nounit.csv", "--damping", "1")
    assert bad.exit_code == 2 and "unit" in bad.output


def test_compare_json_against_qtm_tsv(tmp_path: Path) -> None:
    tq = np.arange(0, 20, 0.01)
    piston = 150 + 6 * np.sin(2 * np.pi * 0.3 * tq)
    ref = np.stack([np.stack([piston, 0 * tq, 0 * tq], 1), np.tile([0.0, 0.0, 1e-3], (tq.size, 1))], 1)
    q = write_qtm_3d(tmp_path / "qtm.tsv", tq, ref, ["slide", "shell"])
    ts = np.arange(0.5, 19, 0.02)  # stereo: 50 Hz, 0.2 s late, other world frame
    d_true = 150 + 6 * np.sin(2 * np.pi * 0.3 * (ts - 0.2))
    rng = np.random.default_rng(0)
    xyz = np.zeros((ts.size, 2, 3))
    xyz[:, 0] = np.stack([0 * ts + 10, d_true, 0 * ts + 5], 1) + rng.normal(0, 0.02, (ts.size, 3))
    xyz[:, 1] = [10.0, 0.0, 5.0]
    tr = MarkerTracks(
        t_s=ts,
        xyz=xyz,
        residual_px=np.zeros((ts.size, 2)),
        uv=np.zeros((ts.size, 2, 2, 2)),
        status=np.zeros((ts.size, 2), np.int8),
        names=["M0", "M1"],
    )
    nc = write_tracks(tmp_path / "TRACKS.nc", tr)
    res = _cli("wec", "compare", nc, q, "--json")
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert {"mean_percent_difference", "sd_percent_difference", "rmse_mm", "lag_s"} <= set(d)
    assert d["lag_s"] == pytest.approx(0.2, abs=0.003)
    assert 0.01 < d["rmse_mm"] < 0.04  # the 0.02 mm noise per axis, not the lag
    assert d["mean_percent_difference"] < 0.03


def _write_pairs(root: Path, r: FlumeRenderer, truth: np.ndarray) -> None:
    for side in ("left", "right"):
        (root / side).mkdir(parents=True)
    for i, p in enumerate(truth):
        f = r.render_points(p[None])
        cv2.imwrite(str(root / "left" / f"{i:04d}.png"), f.images[0])
        cv2.imwrite(str(root / "right" / f"{i:04d}.png"), f.images[1])


def test_track_end_to_end(tmp_path: Path) -> None:
    specs = [CameraSpec(position_mm=(-150.0, y, 1950.0), image_size=(640, 480)) for y in (-400.0, 400.0)]
    r = FlumeRenderer(scene=FlumeScene(cameras=specs), optics=Optics(spot_mm=1.0), seed=7)
    t = np.arange(25) / 100.0
    truth = np.stack(
        [
            np.stack([10 * np.sin(2 * np.pi * t), 0 * t, 50 + 0 * t], 1),
            np.stack([-20 + 0 * t, 30 + 0 * t, 60 + 5 * np.sin(2 * np.pi * t)], 1),
        ],
        1,
    )
    _write_pairs(tmp_path, r, truth)
    write_json(r.rig, tmp_path / "cal.json")
    out = tmp_path / "TRACKS.nc"
    args = [
        "wec",
        "track",
        "--left",
        tmp_path / "left",
        "--right",
        tmp_path / "right",
        "--calibration",
        tmp_path / "cal.json",
        "--out",
        out,
        "--markers",
        "2",
    ]
    res = _cli(*args)
    assert res.exit_code == 0, res.output
    tr = read_tracks(out)
    order = np.linalg.norm(tr.xyz[0][:, None] - truth[0][None], axis=2).argmin(axis=1)
    assert np.nanmax(np.linalg.norm(tr.xyz - truth[:, order], axis=2)) < 0.15 and tr.measured.all()
    out.unlink()
    bad = _cli(*args[:-1], "3")  # --markers 3: refused, nothing written
    assert bad.exit_code == 2 and "expected 3" in bad.output and not out.exists()
    bad = _cli(*args[:-4])  # --left/--right without --out: refused, nothing written
    assert bad.exit_code == 2 and "--out TRACKS.nc is needed" in bad.output
    bad = _cli(*args, "--fps", "0")
    assert bad.exit_code == 2 and "--fps 0" in bad.output and not out.exists()
    run = _cli("wec", "track", "17", "--out", out, "--data", tmp_path / "nodata")
    assert run.exit_code == 2 and "run 17" in run.output and "no run archive" in run.output
    from tankside.sessions.archive.index import Archive

    Archive(tmp_path / "data").close()  # an empty archive: the run id is unknown
    run = _cli("wec", "track", "17", "--out", out, "--data", tmp_path / "data")
    assert run.exit_code == 2 and "no run with id 17" in run.output and not out.exists()


def test_wec_help() -> None:
    for sub in ("track", "compare", "decay", "power"):
        res = _cli("wec", sub, "--help")
        assert res.exit_code == 0 and "Usage" in res.output


def test_decay_refuses_a_person_standing_up_with_the_figures(tmp_path: Path) -> None:
    """Not a free decay (sit, stand, sit, stand, sit): exit 2, the figures measured, no ζ printed."""
    t = np.arange(0, 25, 0.01)
    u = lambda t0, d: 0.5 - 0.5 * np.cos(np.pi * np.clip((t - t0) / d, 0, 1))  # noqa: E731
    z = (
        820
        + 450 * (u(4, 1.6) - u(10.5, 1.9) + u(15, 1.4) - u(19.2, 2.1))
        + np.random.default_rng(3).normal(0, 1.5, t.size)
    )
    p = tmp_path / "head.csv"
    p.write_text("t_s,z_mm\n" + "\n".join(f"{a:.2f},{b:.3f}" for a, b in zip(t, z, strict=True)) + "\n")
    for args in ((), ("--json",)):
        res = _cli("wec", "decay", p, *args)
        assert res.exit_code == 2 and "not a free decay" in res.output and "ζ" not in res.output
        assert "the swings do not shrink" in res.output and "noise RMS 1.5" in res.output
    ok = _cli("wec", "decay", _decay_csv(tmp_path / "d.csv", 0.089), "--json")
    q = json.loads(ok.output)["quality"]
    assert q["extrema"] >= 4 and q["envelope_r2"] > 0.99 and q["start_auto"] and q["prominence_auto"]
    text = _cli("wec", "decay", tmp_path / "d.csv")
    assert "quality:" in text.output and "(found)" in text.output
