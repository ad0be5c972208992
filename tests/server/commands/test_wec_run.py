"""Issue 8 end to end on recorded runs: the simulated rig films a float carrying four sticker markers.

``tankside record --body decay`` → ``tankside wec track RUN_ID`` → ``wec decay`` (damping ratio and
frequency against the float's true ones, stored in run.json) → ``wec compare`` of the rigid-body pitch
against a QTM 6D export of the true motion (time lag and zero offset between the two systems).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from qtm_files import write_qtm_3d, write_qtm_6d
from tankside.pipeline.flume.body import PitchingBody
from tankside.server.cli import build_app
from tankside.sessions.wec.tracks_nc import read_tracks
from typer.testing import CliRunner

runner = CliRunner()


def _cli(*args: Any) -> Any:
    return runner.invoke(build_app(), [str(a) for a in args])


def _body(run_dir: Path) -> PitchingBody:
    b = json.loads((run_dir / "run.json").read_text())["rig"]["body"]
    return PitchingBody(**{**b, "hinge_mm": tuple(b["hinge_mm"]), "markers_mm": tuple(map(tuple, b["markers_mm"]))})


@pytest.fixture(scope="module")
def decay_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, PitchingBody]:
    data = tmp_path_factory.mktemp("wec") / "data"
    res = _cli("record", "--session", "wec decay", "--duration", "5", "--body", "decay", "--data-dir", data, "--json")
    assert res.exit_code == 0, res.output
    rec = json.loads(res.output)
    assert rec["state"] == "complete" and rec["frames_dropped"] == 0 and "surface" not in rec["products"]
    run_dir = data / rec["directory"]
    out = data.parent / "TRACKS.nc"
    res = _cli("wec", "track", rec["id"], "--data", data, "--markers", "4", "--out", out)
    assert res.exit_code == 0, res.output
    return run_dir, out, _body(run_dir)


def test_track_recorded_run_against_the_true_markers(decay_run: tuple[Path, Path, PitchingBody]) -> None:
    _run_dir, out, body = decay_run
    tr = read_tracks(out)
    assert tr.xyz.shape == (500, 4, 3) and tr.measured.all()
    truth = np.array([body.markers(t) for t in tr.t_s])
    order = np.linalg.norm(tr.xyz[0][:, None] - truth[0][None], axis=2).argmin(axis=1)
    assert sorted(order.tolist()) == [0, 1, 2, 3]
    err = np.linalg.norm(tr.xyz - truth[:, order], axis=2)  # one identity for the whole run: a swap shows here
    rmse = float(np.sqrt(np.mean(err**2)))
    print(f"\nrecorded 320×240 run: 3D RMSE {rmse * 1000:.1f} µm, max {err.max() * 1000:.1f} µm")
    assert rmse < 0.1 and err.max() < 0.4


def test_decay_of_the_recorded_run(decay_run: tuple[Path, Path, PitchingBody], tmp_path: Path) -> None:
    _run_dir, out, body = decay_run
    res = _cli(
        "wec",
        "decay",
        out,
        "--quantity",
        "pitch",
        "--start",
        body.release_s,
        "--json",
        "--inertia",
        "0.8",
        "--stiffness",
        "45",
        "--plot",
        tmp_path / "decay.png",
    )
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    print(
        f"\nζ {d['damping_ratio']:.5f} (true {body.damping_ratio}), f_n {d['natural_frequency_hz']:.5f} Hz "
        f"(true {body.natural_hz}), {d['peaks_used']} extrema"
    )
    assert d["damping_ratio"] == pytest.approx(body.damping_ratio, rel=0.01)
    assert d["natural_frequency_hz"] == pytest.approx(body.natural_hz, rel=0.01)
    assert d["damped_frequency_hz"] == pytest.approx(body.damped_hz, rel=0.01)
    assert d["critical_damping"] == pytest.approx(2 * np.sqrt(0.8 * 45))
    assert d["peaks_used"] >= 8
    assert cv2.imread(str(tmp_path / "decay.png")) is not None
    last = _cli("wec", "decay", out, "--quantity", "pitch", "--start", body.release_s, "--zero", "last", "--json")
    assert last.exit_code == 0, last.output  # the zero moves the trace by a constant: the decay is the same
    assert json.loads(last.output)["damping_ratio"] == pytest.approx(d["damping_ratio"], rel=1e-3)
    bad = _cli("wec", "decay", out, "--quantity", "pitch", "--zero", "middle")
    assert bad.exit_code == 2 and "angle zero 'middle' must be one of first, last, mean" in bad.output
    two = _cli("wec", "decay", out, out, "--plot", tmp_path / "two.png")
    assert two.exit_code == 2 and "--plot draws one trace; 2 given" in two.output
    assert not (tmp_path / "two.png").exists()


def test_pitch_against_a_qtm_6d_reference(decay_run: tuple[Path, Path, PitchingBody], tmp_path: Path) -> None:
    """QTM starts 0.137 s before the stereo trigger and defines the body level; the stereo body is zero at its
    first frame (held at the release angle).  compare finds the lag and the offset and reports eq. 4.5–4.7."""
    _run_dir, out, body = decay_run
    lead = 0.137
    t_q = np.arange(0.0, 5.2, 0.01)  # QTM clock: the stereo frame at t was taken at QTM time t + lead
    rng = np.random.default_rng(3)
    pitch = np.degrees(body.pitch_rad(t_q - lead)) + rng.normal(0, 0.005, t_q.size)
    zeros = np.zeros_like(t_q)
    ref = write_qtm_6d(
        tmp_path / "float_6D.tsv",
        t_q,
        np.stack([zeros, zeros, zeros + 50], 1),
        np.stack([zeros, pitch, zeros], 1),
        name="FLOAT",
    )
    fig = tmp_path / "pitch_vs_qtm.png"
    res = _cli(
        "wec",
        "compare",
        out,
        ref,
        "--quantity",
        "pitch",
        "--remove-offset",
        "--min-reference",
        "2",
        "--json",
        "--plot",
        fig,
    )
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    print(
        f"\npitch vs QTM 6D: lag {d['lag_s']:.4f} s, offset {d['offset']:.4f}°, RMSE {d['rmse_deg']:.4f}°, "
        f"mean difference {d['mean_percent_difference']:.3f} % (SD {d['sd_percent_difference']:.3f} %)"
    )
    assert d["lag_s"] == pytest.approx(-lead, abs=0.002)  # the stereo trace runs early on the QTM clock
    assert d["offset"] == pytest.approx(-body.pitch0_deg, abs=0.05)
    assert d["rmse_deg"] < 0.05 and d["mean_percent_difference"] < 1.0
    last = json.loads(
        _cli(
            "wec",
            "compare",
            out,
            ref,
            "--quantity",
            "pitch",
            "--remove-offset",
            "--zero",
            "last",
            "--min-reference",
            "2",
            "--json",
        ).output
    )  # zero at the last frame, t = 4.99 s
    assert last["offset"] == pytest.approx(-np.degrees(body.pitch_rad(4.99)), abs=0.05)
    assert last["rmse_deg"] == pytest.approx(d["rmse_deg"], rel=0.05)
    img = cv2.imread(str(fig))
    assert img is not None and img.shape[0] > 600  # three panels: traces, % difference, difference
    plain = _cli("wec", "compare", out, ref, "--quantity", "pitch", "--min-reference", "1", "--json")
    assert json.loads(plain.output)["rmse_deg"] > 5  # without the offset the zeros differ by the release angle


def test_positions_against_qtm_3d_in_its_own_frame(decay_run: tuple[Path, Path, PitchingBody], tmp_path: Path) -> None:
    """QTM's L-frame is turned 90° about Z and shifted from the stereo world; its clock leads by 0.08 s.
    --align-space maps its markers (in the tracks' order) onto the stereo ones before comparing z."""
    _run_dir, out, body = decay_run
    tr = read_tracks(out)
    t_q = np.arange(0.0, 5.1, 0.01)
    world = np.array([body.markers(t - 0.08) for t in t_q])  # (T, 4, 3) in the stereo world frame
    order = np.linalg.norm(tr.xyz[0][:, None] - world[8][None], axis=2).argmin(axis=1)  # frame 0 = QTM t 0.08 s
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    lab = (world[:, order] - np.array([300.0, -120.0, 40.0])) @ R  # lab = Rᵀ (world − shift)
    lab += np.random.default_rng(4).normal(0, 0.01, lab.shape)
    ref = write_qtm_3d(tmp_path / "float.tsv", t_q, lab, ["M0", "M1", "M2", "M3"])
    res = _cli("wec", "compare", out, ref, "--quantity", "z", "--pair", "2,0", "--align-space", "--json")
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    print(
        f"\nz of marker 2 vs QTM 3D after alignment: lag {d['lag_s']:.4f} s, frames aligned to "
        f"{d['space_rms_mm']:.4f} mm RMS, RMSE {d['rmse_mm']:.4f} mm, mean difference "
        f"{d['mean_percent_difference']:.4f} %"
    )
    assert d["lag_s"] == pytest.approx(-0.08, abs=0.002)
    assert np.allclose(d["rotation"], R, atol=2e-3)
    assert d["rmse_mm"] < 0.1 and d["space_rms_mm"] < 0.1 and d["mean_percent_difference"] < 0.2
    raw = json.loads(_cli("wec", "compare", out, ref, "--quantity", "z", "--pair", "2,0", "--json").output)
    assert raw["rmse_mm"] > 30  # as exported, z differs by the 40 mm shift
    bad = _cli("wec", "compare", out, ref, "--quantity", "pitch", "--align-space")
    assert bad.exit_code == 2 and "x, y or z positions" in bad.output


def test_body_run_refusals(tmp_path: Path) -> None:
    bad = _cli("record", "--session", "s", "--duration", "1", "--body", "heave", "--data-dir", tmp_path)
    assert bad.exit_code == 2 and "--body 'heave'" in bad.output
    bad = _cli(
        "record", "--session", "s", "--duration", "1", "--body", "decay", "--mode", "dots", "--data-dir", tmp_path
    )
    assert bad.exit_code == 2 and "--mode raw" in bad.output
    assert not (tmp_path / "runs").exists()


def test_rao_of_a_recorded_regular_wave_run(tmp_path: Path) -> None:
    """A 1.4 Hz, 1.0 mm plan; the float pitches 2.0°/mm of wave (2000 deg/m) after a one-period ramp."""
    from rec_helpers import calibrate_sim_probes, write_plan
    from tankside.sessions.recording.sim_rig import SimRigSpec

    data = tmp_path / "data"
    calibrate_sim_probes(data)  # a plan's recording streams the simulated board's probes: in mm once calibrated
    plan = write_plan(tmp_path / "PLAN.csv", freq_hz=1.4, amp_mm=1.0, cycles=8)
    res = _cli(
        "record",
        "--session",
        "sweep",
        "--plan",
        plan,
        "--duration",
        "5",
        "--body",
        "regular",
        "--data-dir",
        data,
        "--json",
    )
    assert res.exit_code == 0, res.output
    rec = json.loads(res.output)
    run_dir = data / rec["directory"]
    assert _body(run_dir).freq_hz == pytest.approx(1.4)
    missing = _cli("wec", "rao", "--run", rec["id"], "--data", data)
    assert missing.exit_code == 2 and "no tracks.nc yet" in missing.output
    tracked = _cli("wec", "track", rec["id"], "--data", data)  # no --out: the run's own tracks.nc
    assert tracked.exit_code == 0 and str(run_dir / "tracks.nc") in tracked.output, tracked.output
    from tankside.sessions.archive.index import Archive

    arch = Archive(data)
    assert arch.get_run(rec["id"]).products["tracks"] == "tracks.nc"
    arch.close()
    res = _cli("wec", "rao", "--run", rec["id"], "--data", data, "--window", "2:4.9", "--config", "no PTO", "--json")
    assert res.exit_code == 0, res.output
    row = json.loads(res.output)["tests"][0]
    true_rao = SimRigSpec.BODY_RAO_DEG_PER_MM * 1000.0
    print(
        f"\nRAO {row['rao']:.1f} deg/m (true {true_rao:g}), wave {row['wave_amplitude_mm']:.4f} mm, "
        f"pitch {row['motion_amplitude']:.4f}°, f {row['freq_hz']} Hz ({row['frequency_from']})"
    )
    assert row["frequency_from"] == "plan" and row["freq_hz"] == pytest.approx(1.4)
    assert row["rao"] == pytest.approx(true_rao, rel=0.01) and row["rao_unit"] == "deg/m"
    assert row["full_scale"]["rao"] == pytest.approx(row["rao"] / 10) and row["config"] == "no PTO"
