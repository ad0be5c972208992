"""`tankside calibrate` on files from other tools: OpenCV's stereo sample layout (JPEG pairs left01.jpg … in one
folder), DLTdv/Argus/easyWand coefficient files with a bottom-left pixel origin, and all-or-nothing outputs."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from flume_scenes import small_cameras
from tankside.pipeline.calibration.formats import read_calibration, write_dlt_csv, write_json
from tankside.pipeline.flume.scene import FlumeScene
from tankside.pipeline.flume.targets import board_pose, render_checkerboard
from tankside.pipeline.stereo.camera import StereoRig
from tankside.server.cli import build_app
from typer.testing import CliRunner

RIG = FlumeScene(cameras=small_cameras()).rig()
H = 768


def _cli(*args: object):  # type: ignore[no-untyped-def]
    return CliRunner().invoke(build_app(), [str(a) for a in args])


@pytest.fixture(scope="module")
def opencv_sample(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """OpenCV's samples/data layout: left01.jpg … left09.jpg, right01.jpg … in one folder with an XML list;
    pair 5 is bad (the right camera saw the board 3 mm later)."""
    d = tmp_path_factory.mktemp("sample")
    rng = np.random.default_rng(0)
    for i in range(9):
        Rb, o = board_pose(
            rng.uniform(-25, 25),
            rng.uniform(-25, 25),
            rng.uniform(-20, 20),
            (rng.uniform(-150, -50), rng.uniform(-100, 0), rng.uniform(-50, 50)),
        )
        shift = np.array([3.0, 0, 0]) if i == 4 else np.zeros(3)
        for side, cam, s in (("left", RIG[0], i), ("right", RIG[1], 50 + i)):
            img = render_checkerboard(cam, Rb, o + (shift if side == "right" else 0), (9, 6), 30.0, seed=s)
            cv2.imwrite(str(d / f"{side}{i + 1:02d}.jpg"), img, [cv2.IMWRITE_JPEG_QUALITY, 95])
    (d / "stereo_calib.xml").write_text(
        '<?xml version="1.0"?>\n<opencv_storage><imagelist>\n'
        + "".join(f'"left{i:02d}.jpg"\n"right{i:02d}.jpg"\n' for i in range(1, 10))
        + "</imagelist></opencv_storage>\n"
    )
    return d


def test_jpeg_pairs_in_one_folder_and_a_dropped_pair_named(opencv_sample: Path, tmp_path: Path) -> None:
    out = tmp_path / "stereo.json"
    res = _cli(
        "calibrate",
        "stereo",
        "--left",
        f"{opencv_sample}/left*.jpg",
        "--right",
        f"{opencv_sample}/right*.jpg",
        "--board",
        "9x6",
        "--square",
        "30",
        "--max-pair-error-px",
        "0.3",
        "--out",
        out,
    )
    assert res.exit_code == 0, res.output + res.stderr
    assert "warning: dropped 1 pair(s) above --max-pair-error-px 0.3 px: 4 (left05.jpg," in res.stderr
    rig = read_calibration(out)
    true = np.linalg.norm(RIG[0].center - RIG[1].center)
    assert np.linalg.norm(rig[0].center - rig[1].center) == pytest.approx(true, rel=3e-3)
    assert json.loads(out.read_text())["created"]["pairs_dropped"] == [4]


def test_pairs_over_the_cut_are_refused_or_kept_on_request(opencv_sample: Path, tmp_path: Path) -> None:
    args = [
        "calibrate",
        "stereo",
        "--left",
        f"{opencv_sample}/left*.jpg",
        "--right",
        f"{opencv_sample}/right*.jpg",
        "--board",
        "9x6",
        "--square",
        "30",
        "--max-pair-error-px",
        "0.01",
        "--out",
        tmp_path / "c.json",
    ]
    res = _cli(*args)
    assert res.exit_code == 2 and not (tmp_path / "c.json").exists()
    assert "exceed the maximum pair error 0.01 px" in res.stderr and "(need ≥ 3)" in res.stderr
    assert "--keep-all" in res.stderr
    kept = _cli(*args, "--keep-all")
    assert kept.exit_code == 0, kept.stderr
    assert "warning: 9 pair(s) used above --max-pair-error-px 0.01 px (--keep-all)" in kept.stderr


def test_show_a_dltdv_file_with_its_pixel_origin(tmp_path: Path) -> None:
    """DLTdv1–7/Argus/easyWand coefficients (11 rows × cameras, v up from the bottom edge, 1-based)."""
    dlt = tmp_path / "cal_dltCoefs.csv"
    write_dlt_csv(StereoRig([RIG[0], RIG[1], RIG[0]]), dlt, pixel_origin="bottom-left", image_height=H)
    plain = _cli("calibrate", "show", dlt)
    assert plain.exit_code == 0
    assert plain.stderr.count("behind the camera (negative depth)") == 3
    assert "--pixel-origin bottom-left" in plain.stderr
    ok = _cli("calibrate", "show", dlt, "--pixel-origin", "bottom-left", "--image-height", H)
    assert ok.exit_code == 0 and "behind" not in ok.stderr and "3 camera(s), pixel origin bottom-left" in ok.stdout
    rig = read_calibration(dlt, pixel_origin="bottom-left", image_height=H)
    assert np.allclose(rig[1].center, RIG[1].center, atol=1e-6)
    assert f"centre {np.round(RIG[0].center, 1).tolist()} mm" in ok.stdout
    bad = _cli("calibrate", "show", dlt, "--pixel-origin", "bottom-left")
    assert bad.exit_code == 2 and "needs the image height" in bad.stderr


def test_convert_writes_every_output_or_none(tmp_path: Path) -> None:
    src = tmp_path / "rig.json"
    write_json(RIG, src)
    res = _cli("calibrate", "convert", src, "--out", tmp_path / "a.csv", "--out", tmp_path / "b.txt")
    assert res.exit_code == 2 and "suffix '.txt'" in res.stderr and "nothing written" in res.stderr
    assert not (tmp_path / "a.csv").exists()
    three = tmp_path / "three.json"
    write_json(StereoRig([RIG[0], RIG[1], RIG[0]]), three)
    res = _cli("calibrate", "convert", three, "--out", tmp_path / "a.json", "--out", tmp_path / "b.yml")
    assert res.exit_code == 2 and "holds 3 camera(s), expected 2" in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rig.json", "three.json"]  # no output, no temporary
    res = _cli("calibrate", "convert", src, "--out", tmp_path / "a.csv", "--out", tmp_path / "b.yml")
    assert res.exit_code == 0 and (tmp_path / "a.csv").exists() and (tmp_path / "b.yml").exists()
