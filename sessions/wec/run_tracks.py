"""Marker tracking of an archived run: what ``tankside wec track RUN_ID`` and the Review page use.

A run directory (``Archive.run_dir``) holds ``run.json`` (``settings.fps``, ``settings.mode``),
``calibration.json`` (the stereo rig), ``raw.zarr`` (:class:`~tankside.sessions.archive.rawstore.RawReader`)
and ``journal.jsonl`` (which frames are complete, :func:`~tankside.sessions.archive.journal.complete_frames`).
Markers need the raw frames: a dots-mode run keeps only every ``decimate``-th frame and cannot be tracked.

* :func:`first_pair_candidates` — the marker centroids detected in the first complete frame pair of each
  camera (px, origin top-left, pixel centres at integers) and the automatic epipolar match when it is
  unambiguous, else the reason it is not (the user then clicks the pairs);
* :func:`track_run_dir` — :func:`~tankside.pipeline.wec.markers.track_markers` over every complete frame pair, in
  journal order; returns the tracks and the SHA-256 of the calibration file they were triangulated with.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.calibration.formats import read_json
from tankside.pipeline.errors import MarkerError
from tankside.pipeline.stereo.camera import StereoRig
from tankside.pipeline.stereo.detection import detect_dots
from tankside.pipeline.wec.markers import MarkerConfig, MarkerTracks, match_first_pair, track_markers
from tankside.sessions.archive import run_files as rf
from tankside.sessions.archive.journal import complete_frames
from tankside.sessions.archive.rawstore import RawReader
from tankside.sessions.errors import ProductError

TRACKS_FILE = rf.TRACKS  # the run directory's tracks file (sessions/archive/run_files.py)


@dataclass
class RunFrames:
    """The pieces of a run directory that tracking reads: settings, rig, raw frames, complete frame ids."""

    run_dir: Path
    meta: dict[str, Any]
    rig: StereoRig
    reader: RawReader
    frames: list[int]

    @property
    def fps(self) -> float:
        return float(self.meta["settings"]["fps"])

    def pair(self, frame: int) -> tuple[NDArray[Any], NDArray[Any]]:
        imgs = self.reader.frame(frame)
        return imgs[0], imgs[1]


def open_run_frames(run_dir: str | Path) -> RunFrames:
    """Open a raw-mode run directory for tracking; :class:`ProductError` names what is missing."""
    d = Path(run_dir)
    for name in (rf.RUN_JSON, rf.CALIBRATION, rf.RAW, rf.JOURNAL):
        if not (d / name).exists():
            raise ProductError(f"run directory {d} has no {name}: nothing to track")
    meta = json.loads((d / rf.RUN_JSON).read_text())
    if meta.get("settings", {}).get("mode") == "dots":
        raise ProductError("run was recorded in dots mode (no raw frames): markers need raw frames")
    frames = complete_frames(d)
    if not frames:
        raise ProductError(f"run directory {d}: the journal lists no complete frame")
    try:
        reader = RawReader(d / rf.RAW)
    except (KeyError, OSError, ValueError) as exc:
        raise ProductError(f"run directory {d}: raw.zarr cannot be read ({exc})") from None
    if len(reader.cams) < 2:
        raise ProductError(f"run directory {d}: raw.zarr holds {len(reader.cams)} camera(s); markers need 2")
    return RunFrames(d, meta, read_json(d / rf.CALIBRATION), reader, frames)


def run_rig(run_dir: str | Path) -> dict[str, Any]:
    """The ``rig`` block of a run's run.json (plan frequency, the simulated body…); {} when absent or unreadable."""
    try:
        rig = json.loads((Path(run_dir) / rf.RUN_JSON).read_text()).get("rig")
    except (OSError, ValueError, AttributeError):
        return {}
    return rig if isinstance(rig, dict) else {}


def calibration_sha256(run_dir: str | Path) -> str:
    return hashlib.sha256((Path(run_dir) / rf.CALIBRATION).read_bytes()).hexdigest()


def first_pair_candidates(run_dir: str | Path, cfg: MarkerConfig | None = None) -> dict[str, Any]:
    """Markers seen in the first complete frame pair, and the automatic match.

    Returns ``frame`` (its id), ``image_size`` [[w, h] per camera], ``cameras`` [[[u, v], …] per camera] px,
    ``match`` [[i_left, i_right], …] (ordered by u in the left camera) or None, and ``match_error`` (why there is
    no automatic match: ambiguous epipolar pairing, no markers) or None.
    """
    cfg = cfg or MarkerConfig()
    rf = open_run_frames(run_dir)
    f0 = rf.frames[0]
    imgs = rf.pair(f0)
    found = [detect_dots(img, cfg.detector) for img in imgs]
    uv = [m.uv[m.ok] for m in found]
    match: list[list[int]] | None = None
    error: str | None = None
    try:
        i0, i1 = match_first_pair(rf.rig, uv[0], uv[1], cfg.epipolar_px)
        match = [[int(a), int(b)] for a, b in zip(i0, i1, strict=True)]
        if not match:
            match, error = None, "no marker of the left camera lies on the epipolar line of one in the right camera"
    except MarkerError as exc:
        error = str(exc)
    return {
        "frame": f0,
        "image_size": [[int(i.shape[1]), int(i.shape[0])] for i in imgs],
        "cameras": [[[round(float(u), 3), round(float(v), 3)] for u, v in c] for c in uv],
        "match": match,
        "match_error": error,
    }


def track_run_dir(
    run_dir: str | Path,
    markers: int | None = None,
    initial_uv: NDArray[np.float64] | None = None,
    max_residual_px: float = 1.0,
    fps: float | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[MarkerTracks, str]:
    """Track the markers of a raw-mode run; returns (tracks, calibration SHA-256).

    ``initial_uv`` (N, 2, 2) px: the first pair by hand [marker, camera, (u, v)]; None = automatic (epipolar).
    ``progress(done, total)`` is called after every frame pair.  Bad values raise before any frame is read.
    Times are frame id / fps (s), so a frame the recorder dropped leaves a gap instead of shifting the rest.
    """
    if not (max_residual_px > 0 and np.isfinite(max_residual_px)):
        raise MarkerError(f"maximum residual {max_residual_px} px must be finite and > 0 px")
    if markers is not None and markers < 1:
        raise MarkerError(f"marker count {markers} must be ≥ 1")
    rf = open_run_frames(run_dir)
    rate = float(fps or rf.fps)
    total = len(rf.frames)

    def pairs() -> Iterator[tuple[NDArray[Any], NDArray[Any]]]:
        for k, f in enumerate(rf.frames):
            yield rf.pair(f)
            if progress is not None:
                progress(k + 1, total)

    tracks = track_markers(
        pairs(),
        rf.rig,
        MarkerConfig(max_residual_px=max_residual_px),
        fps=rate,
        n_markers=markers,
        initial_uv=initial_uv,
    )
    tracks.t_s = np.asarray(rf.frames, dtype=np.float64) / rate  # frame id / fps: a dropped frame leaves a gap
    return tracks, calibration_sha256(rf.run_dir)


def store_run_tracks(archive: Any, run_id: int, tracks: MarkerTracks, attrs: dict[str, object]) -> Path:
    """Write a run's ``tracks.nc`` atomically into its directory and record it in its products; returns the path."""
    from tankside.sessions.wec.tracks_nc import write_tracks

    row = archive.get_run(run_id)
    path = write_tracks(archive.run_dir(row) / TRACKS_FILE, tracks, attrs)
    archive.update_run(run_id, products={**(row.products or {}), "tracks": TRACKS_FILE})
    return Path(path)
