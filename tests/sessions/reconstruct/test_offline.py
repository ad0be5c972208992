"""sessions/reconstruct/offline.py directly (the CLI's end-to-end contract is test_reconstruct_command.py): the
summary matches the file it wrote, progress is reported per pair, the grid given wins over a config's, a frame
that cannot be decoded mid-run leaves no file, and grid text parsing.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import xarray as xr
from flume_scenes import renderer
from tankside.pipeline.calibration.formats import write_json
from tankside.pipeline.stereo.reconstruction import ReconstructionConfig
from tankside.sessions.errors import SessionsError
from tankside.sessions.reconstruct.offline import parse_grid, reconstruct_run

N = 4


@pytest.fixture(scope="module")
def frames(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, np.ndarray]:
    root = tmp_path_factory.mktemp("frames")
    r = renderer(seed=5)
    for side in ("left", "right"):
        (root / side).mkdir()
    truth = []
    for i in range(N):
        f = r.render(i / 50.0)
        cv2.imwrite(str(root / "left" / f"{i:03d}.png"), f.images[0])
        cv2.imwrite(str(root / "right" / f"{i:03d}.png"), f.images[1])
        truth.append(f.points)
    write_json(r.rig, root / "cal.json")
    return root, np.array(truth)


def test_the_summary_describes_the_file_it_wrote(frames: tuple[Path, np.ndarray], tmp_path: Path) -> None:
    root, truth = frames
    seen: list[tuple[int, int]] = []
    s = reconstruct_run(
        root / "left", root / "right", root / "cal.json", (27, 50), tmp_path / "run.nc", fps=50.0,
        progress=lambda k, n: seen.append((k, n)),
    )  # fmt: skip
    assert seen == [(k, N) for k in range(1, N + 1)]
    assert s.out == str(tmp_path / "run.nc") and s.frames == N and s.pairs_per_s > 0 and s.seconds > 0
    with xr.open_dataset(s.out) as ds:
        assert ds.sizes["time"] == N
        np.testing.assert_allclose(ds["time"].values, np.arange(N) / 50.0)
        assert s.mean_indexed == pytest.approx(float(ds["n_indexed"].mean()))
        assert s.mean_rejected == pytest.approx(float(ds["n_rejected"].mean()))
        assert ds.attrs["grid_partial"] == int(s.grid_partial) and ds.attrs["grid_spacing_mm"] > 0
        assert ds.attrs["calibration_file"] == "cal.json" and ds.attrs["source_left"] == str(root / "left")
        z = ds["z"].values
    measured = np.isfinite(z)
    assert s.mean_indexed == measured.sum() / N > 0.99 * 27 * 50  # measured 1349.25 of 1350 nodes
    assert np.sqrt(np.mean((z[measured] - truth[..., 2][measured]) ** 2)) < 0.08  # mm


def test_the_grid_given_wins_over_the_configs(frames: tuple[Path, np.ndarray], tmp_path: Path) -> None:
    root, _ = frames
    cfg = ReconstructionConfig(rows=5, cols=5, max_reprojection_px=0.9)
    s = reconstruct_run(root / "left", root / "right", root / "cal.json", (27, 50), tmp_path / "run.nc", config=cfg)
    with xr.open_dataset(s.out) as ds:
        assert (ds.sizes["row"], ds.sizes["col"]) == (27, 50)
        assert ds.attrs["max_reprojection_px"] == 0.9  # the rest of the config is kept


def test_an_undecodable_frame_mid_run_leaves_no_file(frames: tuple[Path, np.ndarray], tmp_path: Path) -> None:
    root, _ = frames
    for side in ("left", "right"):
        (tmp_path / side).mkdir()
        for p in (root / side).iterdir():
            (tmp_path / side / p.name).write_bytes(p.read_bytes())
    (tmp_path / "left" / "002.png").write_bytes(b"not a png")
    out = tmp_path / "out"
    out.mkdir()
    with pytest.raises(SessionsError, match=r"002.png: cannot decode image"):
        reconstruct_run(tmp_path / "left", tmp_path / "right", root / "cal.json", (27, 50), out / "run.nc")
    assert list(out.iterdir()) == []  # neither the file nor its temporary


@pytest.mark.parametrize(("text", "grid"), [("27x50", (27, 50)), ("9 X 14", (9, 14)), ("27×50", (27, 50))])
def test_parse_grid(text: str, grid: tuple[int, int]) -> None:
    assert parse_grid(text) == grid


@pytest.mark.parametrize("text", ["27", "27x", "axb", "27x50x3", "-3x5"])
def test_parse_grid_names_bad_text(text: str) -> None:
    with pytest.raises(ValueError, match=rf"grid '{text}' must be ROWSxCOLS, e.g. 27x50"):
        parse_grid(text)
