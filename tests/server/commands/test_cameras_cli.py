"""``tankside cameras list|grab`` contract on the simulated cameras (the Aravis grab is in
tests/drivers/test_cameras_aravis.py, next to the fake-camera fixture)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
from tankside.server.cli import build_app
from typer.testing import CliRunner

runner = CliRunner()


def test_grab_sim_json_contract(tmp_path: Path) -> None:
    r = runner.invoke(
        build_app(),
        [
            "cameras",
            "grab",
            "--backend",
            "sim",
            "--device",
            "sim1",
            "--frames",
            "4",
            "--binning",
            "4",
            "--exposure-us",
            "3000",
            "--gain",
            "6",
            "--fps",
            "20",
            "--out",
            str(tmp_path),
            "--json",
        ],
    )
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["frames_delivered"] == 4 and d["frames_dropped"] == 0 and d["frames_incomplete"] == 0
    assert d["exposure_us"] == 3000 and d["gain"] == 6
    # paced by the frame rate: never faster than asked (slower only when this shared machine is busy — rates are
    # measured by the benchmarks, not asserted by tests)
    assert 0 < d["fps_measured"] <= 20 * 1.05
    pngs = sorted(tmp_path.glob("*.png"))
    assert len(pngs) == 4
    img = cv2.imread(str(pngs[0]), cv2.IMREAD_UNCHANGED)
    assert img.shape == (384, 512) and img.max() > 50


def test_grab_refuses_out_of_bounds_setting(tmp_path: Path) -> None:
    r = runner.invoke(
        build_app(),
        ["cameras", "grab", "--backend", "sim", "--frames", "1", "--gain", "40", "--out", str(tmp_path / "x")],
    )
    assert r.exit_code == 2
    assert "gain_db 40 dB exceeds the maximum 24 dB" in r.output
    assert not (tmp_path / "x").exists()


def test_list_json_has_the_sim_cameras() -> None:
    r = runner.invoke(build_app(), ["cameras", "list", "--json"])
    assert r.exit_code == 0, r.output
    ids = [c["id"] for c in json.loads(r.stdout)["cameras"]]
    assert ids[:2] == ["sim0", "sim1"]
