"""``tankside calibrate dlt`` and ``plate`` through the CLI, checked against the exact virtual cameras."""

from __future__ import annotations

import json

import cv2
import numpy as np
from flume_scenes import renderer
from tankside.pipeline.calibration.formats import read_calibration
from tankside.pipeline.calibration.targets import two_level_plate
from tankside.server.cli import build_app
from typer.testing import CliRunner

runner = CliRunner()
PTS = np.random.default_rng(3).uniform([-200, -100, -10], [200, 100, 10], (30, 3))


def test_dlt_from_control_points_csv(tmp_path):
    r = renderer()
    X = np.random.default_rng(0).uniform([-250, -120, -40], [250, 120, 40], (20, 3))
    uv = [c.project(X) + np.random.default_rng(i).normal(0, 0.05, (20, 2)) for i, c in enumerate(r.rig.cameras)]
    table = np.column_stack([X, uv[0], uv[1]])
    src = tmp_path / "points.csv"
    np.savetxt(src, table, delimiter=",", header="X,Y,Z,u0,v0,u1,v1", comments="")
    res = runner.invoke(build_app(), ["calibrate", "dlt", "--points", str(src), "--out", str(tmp_path / "c.json"),
                                      "--json"])  # fmt: skip
    assert res.exit_code == 0, res.output
    report = json.loads(res.output.splitlines()[0])
    assert len(report) == 2 and all(0.02 < c["rms_px"] < 0.08 for c in report)
    rig = read_calibration(tmp_path / "c.json")
    for a, b in zip(rig.cameras, r.rig.cameras, strict=True):
        assert np.abs(a.project(PTS) - b.project(PTS)).max() < 0.1
    bad = tmp_path / "few.csv"
    np.savetxt(bad, table[:5], delimiter=",")
    res = runner.invoke(build_app(), ["calibrate", "dlt", "--points", str(bad), "--out", str(tmp_path / "x.json")])
    assert res.exit_code != 0 and "at least 6" in res.output and not (tmp_path / "x.json").exists()


def test_dlt_from_a_two_level_plate_image(tmp_path):
    r = renderer()
    plate = two_level_plate(9, 14, 30.0, 2.0)
    plate[..., 0] -= 195.0  # centre the plate under the cameras
    plate[..., 1] -= 120.0
    f = r.render_points(plate)
    paths = []
    for k in range(2):
        p = tmp_path / f"plate{k}.png"
        cv2.imwrite(str(p), f.images[k])
        paths += ["--image", str(p)]
    out = tmp_path / "plate.json"
    res = runner.invoke(build_app(), ["calibrate", "plate", *paths, "--plate", "9x14", "--pitch", "30", "--out",
                                      str(out)])  # fmt: skip
    assert res.exit_code == 0, res.output
    rig = read_calibration(out)
    # plate frame = world frame shifted by the plate's origin
    shift = plate[0, 0]
    for a, b in zip(rig.cameras, r.rig.cameras, strict=True):
        local = PTS[:, :3] - shift
        assert np.abs(a.project(local) - b.project(PTS)).max() < 0.2
