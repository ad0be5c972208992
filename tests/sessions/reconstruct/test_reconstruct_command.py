"""``tankside reconstruct`` end to end on rendered PNG/TIFF/video folders, and its bad-input contract."""

from __future__ import annotations

import json
import sys

import cv2
import numpy as np
import pytest
import xarray as xr
from flume_scenes import renderer
from tankside.pipeline.calibration.formats import calibration_hash, write_dlt_csv, write_json
from tankside.pipeline.flume.render import Optics
from tankside.pipeline.stereo.camera import StereoRig
from tankside.server.cli import build_app
from typer.testing import CliRunner

runner = CliRunner()
N = 6


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("run")
    r = renderer(seed=2)
    truth = []
    for side in ("left", "right"):
        (root / side).mkdir()
    for i in range(N):
        f = r.render(i / 100.0)
        cv2.imwrite(str(root / "left" / f"f{i:03d}.png"), f.images[0])
        cv2.imwrite(str(root / "right" / f"f{i:03d}.png"), f.images[1])
        truth.append(f.points)
    write_json(r.rig, root / "cal.json")
    return root, np.array(truth), r


def invoke(*args: str):
    return runner.invoke(build_app(), [str(a) for a in args])


def test_reconstruct_writes_the_contract_file(run_dir, tmp_path):
    root, truth, _ = run_dir
    out = tmp_path / "run.nc"
    res = invoke("reconstruct", "--left", root / "left", "--right", root / "right", "--calibration",
                 root / "cal.json", "--grid", "27x50", "--fps", "50", "--out", out)  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "wrote" in res.output
    with xr.open_dataset(out) as ds:
        for v in ("x", "y", "z"):
            assert ds[v].dims == ("time", "row", "col") and ds[v].attrs["units"] == "mm"
            assert ds[v].dtype == np.float64
        assert ds.sizes == {"time": N, "row": 27, "col": 50, "camera": 2}
        np.testing.assert_allclose(ds["time"].values, np.arange(N) / 50.0)
        assert ds["time"].attrs["units"] == "s"
        assert list(ds["row"].values) == list(range(27)) and list(ds["col"].values) == list(range(50))
        for v in ("n_detected", "n_indexed", "n_rejected"):
            assert ds[v].dims == ("time",)
        assert ds.attrs["calibration_sha256"] == calibration_hash(root / "cal.json")
        assert ds.attrs["tankside_version"]
        z = ds["z"].values
        xyz = np.stack([ds["x"].values, ds["y"].values, z], axis=-1)
        n_idx = ds["n_indexed"].values
    measured = np.isfinite(z)
    assert (measured.sum(axis=(1, 2)) == n_idx).all()
    err = xyz[measured] - truth[measured]
    assert np.sqrt(np.mean(err[:, 2] ** 2)) < 0.08
    assert np.abs(err[:, :2]).max() < 0.5  # every point at its own node: raw and unfilled
    assert not list(tmp_path.glob(".run.nc.*"))  # no temporary left


def test_sixteen_bit_tiff_and_dlt_csv_calibration(tmp_path):
    r = renderer(seed=4, optics=Optics(spot_mm=0.9, blur_px=0.8, bit_depth=16))
    for side in ("L", "R"):
        (tmp_path / side).mkdir()
    for i in range(3):
        f = r.render(i / 100.0)
        cv2.imwrite(str(tmp_path / "L" / f"{i}.tif"), f.images[0])
        cv2.imwrite(str(tmp_path / "R" / f"{i}.tif"), f.images[1])
    # a DLT file in DLTdv8's 1-based convention
    write_dlt_csv(r.rig, tmp_path / "dlt.csv", pixel_origin="matlab")
    out = tmp_path / "o.nc"
    res = invoke("reconstruct", "--left", tmp_path / "L", "--right", tmp_path / "R", "--calibration",
                 tmp_path / "dlt.csv", "--pixel-origin", "matlab", "--grid", "27x50", "--out", out)  # fmt: skip
    assert res.exit_code == 0, res.output
    with xr.open_dataset(out) as ds:
        assert int(ds["n_indexed"].min()) > 1300


def test_video_input(tmp_path):
    r = renderer(seed=5)
    paths = [tmp_path / "left.avi", tmp_path / "right.avi"]
    writers = [cv2.VideoWriter(str(p), cv2.VideoWriter_fourcc(*"MJPG"), 25, (1024, 768), False) for p in paths]
    assert all(w.isOpened() for w in writers)
    for i in range(4):
        f = r.render(i / 100.0)
        for w, img in zip(writers, f.images, strict=True):
            w.write(img)
    for w in writers:
        w.release()
    write_json(r.rig, tmp_path / "cal.json")
    out = tmp_path / "v.nc"
    res = invoke("reconstruct", "--left", paths[0], "--right", paths[1], "--calibration", tmp_path / "cal.json",
                 "--grid", "27x50", "--out", out)  # fmt: skip
    assert res.exit_code == 0, res.output
    with xr.open_dataset(out) as ds:
        assert ds.sizes["time"] == 4 and int(ds["n_indexed"].min()) > 1200  # lossy MJPG still indexes


def test_bad_input_exits_nonzero_and_leaves_no_file(run_dir, tmp_path):
    root, _, r = run_dir
    out = tmp_path / "bad.nc"
    base = ["reconstruct", "--left", root / "left", "--right", root / "right", "--calibration", root / "cal.json"]

    # unequal frame counts
    short = tmp_path / "short"
    short.mkdir()
    for p in sorted((root / "right").iterdir())[:-1]:
        (short / p.name).write_bytes(p.read_bytes())
    res = invoke("reconstruct", "--left", root / "left", "--right", short, "--calibration", root / "cal.json",
                 "--grid", "27x50", "--out", out)  # fmt: skip
    assert res.exit_code != 0 and f"left has {N} frames" in res.output

    # an unreadable image, named in the message
    broken = tmp_path / "broken"
    broken.mkdir()
    for p in sorted((root / "right").iterdir()):
        (broken / p.name).write_bytes(p.read_bytes())
    (broken / "f003.png").write_bytes(b"not a png")
    res = invoke("reconstruct", "--left", root / "left", "--right", broken, "--calibration", root / "cal.json",
                 "--grid", "27x50", "--out", out)  # fmt: skip
    assert res.exit_code != 0 and "f003.png" in res.output and "cannot decode" in res.output

    # a calibration with the wrong number of cameras
    one = tmp_path / "one.json"
    write_json(StereoRig([r.rig[0]]), one)
    res = invoke(*base[:-1], one, "--grid", "27x50", "--out", out)
    assert res.exit_code != 0 and "1 camera(s), expected 2" in res.output

    # a grid that cannot be found
    res = invoke(*base, "--grid", "20x30", "--out", out)
    assert res.exit_code != 0 and "20x30" in res.output
    res = invoke(*base, "--grid", "27by50", "--out", out)
    assert res.exit_code != 0 and "ROWSxCOLS" in res.output

    # a missing folder, a bad frame rate
    res = invoke("reconstruct", "--left", tmp_path / "nowhere", "--right", root / "right", "--calibration",
                 root / "cal.json", "--grid", "27x50", "--out", out)  # fmt: skip
    assert res.exit_code != 0 and "nowhere" in res.output
    res = invoke(*base, "--grid", "27x50", "--fps", "0", "--out", out)
    assert res.exit_code != 0 and "--fps 0.0 Hz" in res.output

    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".bad.nc")]


def test_an_existing_output_survives_a_failed_run(run_dir, tmp_path):
    root, _, _ = run_dir
    out = tmp_path / "keep.nc"
    out.write_bytes(b"earlier result")
    res = invoke("reconstruct", "--left", root / "left", "--right", root / "right", "--calibration",
                 root / "cal.json", "--grid", "20x30", "--out", out)  # fmt: skip
    assert res.exit_code != 0
    assert out.read_bytes() == b"earlier result"


def test_calibration_show_and_convert(run_dir, tmp_path):
    root, _, _ = run_dir
    res = invoke("calibrate", "convert", root / "cal.json", "--out", tmp_path / "c.yml", "--out", tmp_path / "c.csv")
    assert res.exit_code == 0, res.output
    res = invoke("calibrate", "show", tmp_path / "c.yml")
    assert res.exit_code == 0 and "2 camera(s)" in res.output
    doc = json.loads((root / "cal.json").read_text())
    assert doc["units"] == "mm" and len(doc["cameras"]) == 2 and len(doc["cameras"][0]["P"]) == 3


def test_cli_start_up_imports_no_heavy_module():
    """`tankside --help` and `tankside reconstruct --help` register every command without importing a heavy
    module (scipy, xarray, OpenCV, numba, FastAPI, matplotlib): those load inside the command that runs (start-up
    well under a second; measured in the issue-18 notes); every command module adds its commands."""
    import subprocess

    import typer
    from tankside.server import cli

    for module in cli.COMMAND_MODULES:
        sub = typer.Typer()
        if module.__name__.endswith((".wec_rao", ".wec_sea")):  # they join the wec group
            continue
        module.register(sub)
        assert sub.registered_commands or sub.registered_groups, module.__name__
    app = build_app()
    names = {c.name or c.callback.__name__ for c in app.registered_commands} | {g.name for g in app.registered_groups}
    assert {"reconstruct", "calibrate", "wavemaker", "wec", "rao", "record", "serve"} <= names
    for argv in (["--help"], ["reconstruct", "--help"]):
        code = (
            f"import sys; sys.argv = ['tankside', *{argv!r}]\n"
            "from tankside.server.cli import main\n"
            "try:\n    main()\nexcept SystemExit:\n    pass\n"
            "mods = ('scipy', 'xarray', 'numba', 'netCDF4', 'cv2', 'fastapi', 'matplotlib')\n"
            "heavy = [m for m in mods if m in sys.modules]\n"
            "print('HEAVY', heavy)\n"
        )
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
        assert ("--calibration" if argv[0] == "reconstruct" else "wavemaker") in out.stdout
        assert "HEAVY []" in out.stdout, (argv, out.stdout[-300:])
