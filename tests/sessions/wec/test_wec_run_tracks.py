"""sessions/wec/run_tracks.py directly, on a raw-mode run directory laid out as the recorder does (virtual-flume
renders of four markers on a float in free pitch decay, :func:`track_helpers.prepared_marker_run`): opening the
run, the first pair's candidates, tracking every complete frame (a frame missing from the journal leaves a gap),
storing tracks.nc into the archive, and the refusals in words.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from tankside.pipeline.errors import MarkerError
from tankside.pipeline.wec.rigid_body import rigid_body_poses
from tankside.sessions.archive import run_files as rf
from tankside.sessions.archive.index import Archive
from tankside.sessions.archive.journal import Journal
from tankside.sessions.errors import ProductError
from tankside.sessions.wec.run_tracks import (
    calibration_sha256,
    first_pair_candidates,
    open_run_frames,
    run_rig,
    store_run_tracks,
    track_run_dir,
)
from tankside.sessions.wec.tracks_nc import read_tracks
from track_helpers import decay_pitch_rad, prepared_marker_run

FPS = 25.0
SECONDS = 2.0
ZETA, FN = 0.06, 1.2


@pytest.fixture(scope="module")
def archived(tmp_path_factory: pytest.TempPathFactory) -> tuple[Archive, int, Path]:
    a = Archive(tmp_path_factory.mktemp("data"))
    run_id, _ = prepared_marker_run(a, seconds=SECONDS, fps=FPS, zeta=ZETA, fn=FN)
    return a, run_id, a.run_dir(a.get_run(run_id))


def copy_run(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def test_open_run_frames_reads_the_run_directory(archived: tuple[Archive, int, Path]) -> None:
    _, _, d = archived
    run = open_run_frames(d)
    assert run.fps == FPS and run.frames == list(range(int(SECONDS * FPS)))
    left, right = run.pair(3)
    assert left.shape == right.shape == (240, 320) and left.dtype == np.uint8
    assert not np.array_equal(left, right)  # two cameras, two views
    assert run_rig(d)["body"]["motion"] == "decay"
    assert calibration_sha256(d) == hashlib.sha256((d / rf.CALIBRATION).read_bytes()).hexdigest()


def test_the_first_pair_shows_every_marker_and_matches_them(archived: tuple[Archive, int, Path]) -> None:
    c = first_pair_candidates(archived[2])
    assert c["frame"] == 0 and c["image_size"] == [[320, 240], [320, 240]]
    assert [len(cam) for cam in c["cameras"]] == [4, 4]
    assert c["match_error"] is None and sorted(i for i, _ in c["match"]) == [0, 1, 2, 3]
    assert sorted(j for _, j in c["match"]) == [0, 1, 2, 3]
    us = [c["cameras"][0][i][0] for i, _ in c["match"]]
    assert us == sorted(us)  # ordered by u in the left camera


def test_tracking_follows_the_true_pitch_and_reports_progress(archived: tuple[Archive, int, Path]) -> None:
    seen: list[tuple[int, int]] = []
    tracks, sha = track_run_dir(archived[2], markers=4, progress=lambda k, n: seen.append((k, n)))
    n = int(SECONDS * FPS)
    assert tracks.xyz.shape == (n, 4, 3) and tracks.measured.all()
    assert seen[0] == (1, n) and seen[-1] == (n, n) and len(seen) == n
    assert sha == calibration_sha256(archived[2])
    np.testing.assert_allclose(tracks.t_s, np.arange(n) / FPS)
    pitch = np.degrees(rigid_body_poses(tracks.xyz).angles[:, 1])
    t = np.arange(n) / FPS
    true = np.degrees(decay_pitch_rad(t, ZETA, FN) - decay_pitch_rad(t[:1], ZETA, FN))
    assert np.abs(np.abs(pitch) - np.abs(true)).max() < 0.3  # degrees, whatever the sign convention
    assert np.ptp(pitch) > 5.0  # the float really pitches (8° released)


def test_a_frame_missing_from_the_journal_leaves_a_gap(archived: tuple[Archive, int, Path], tmp_path: Path) -> None:
    d = copy_run(archived[2], tmp_path / "run")
    records = [r for r in Journal.read(d / rf.JOURNAL) if not (r.get("k") == "frame" and r["id"] == 7)]
    (d / rf.JOURNAL).unlink()
    j = Journal(d / rf.JOURNAL)
    for r in records:
        j.write(r.pop("k"), **{k: v for k, v in r.items() if k != "at"})
    j.close()
    tracks, _ = track_run_dir(d, markers=4)
    assert tracks.t_s.size == int(SECONDS * FPS) - 1
    assert 7 / FPS not in tracks.t_s and tracks.t_s[7] == pytest.approx(8 / FPS)


def test_stored_tracks_are_in_the_run_directory_and_its_products(archived: tuple[Archive, int, Path]) -> None:
    a, run_id, d = archived
    tracks, sha = track_run_dir(d, markers=4)
    path = store_run_tracks(a, run_id, tracks, {"calibration_sha256": sha})
    assert path == d / rf.TRACKS
    assert a.get_run(run_id).products["tracks"] == rf.TRACKS
    assert a.get_run(run_id).products["raw"] == "raw.zarr"  # the others are kept
    back = read_tracks(path)
    np.testing.assert_allclose(back.xyz, tracks.xyz)


def test_bad_values_are_refused_before_any_frame_is_read(tmp_path: Path) -> None:
    with pytest.raises(MarkerError, match=r"maximum residual 0.0 px must be finite and > 0 px"):
        track_run_dir(tmp_path, max_residual_px=0.0)
    with pytest.raises(MarkerError, match=r"marker count 0 must be ≥ 1"):
        track_run_dir(tmp_path, markers=0)


def test_runs_that_cannot_be_tracked_are_named(archived: tuple[Archive, int, Path], tmp_path: Path) -> None:
    d = copy_run(archived[2], tmp_path / "run")
    (d / rf.CALIBRATION).rename(tmp_path / "cal.json")
    with pytest.raises(ProductError, match=r"has no calibration.json: nothing to track"):
        open_run_frames(d)
    (tmp_path / "cal.json").rename(d / rf.CALIBRATION)
    meta = json.loads((d / rf.RUN_JSON).read_text())
    (d / rf.RUN_JSON).write_text(json.dumps({**meta, "settings": {**meta["settings"], "mode": "dots"}}))
    with pytest.raises(ProductError, match=r"dots mode \(no raw frames\): markers need raw frames"):
        open_run_frames(d)
    (d / rf.RUN_JSON).write_text(json.dumps(meta))
    (d / rf.JOURNAL).write_bytes(b"")
    with pytest.raises(ProductError, match=r"the journal lists no complete frame"):
        open_run_frames(d)
    (d / rf.RUN_JSON).write_text("not json")
    assert run_rig(d) == {}
