"""Frame folders for offline reconstruction (sessions/reconstruct/frames.py) and calibration image sets
(sessions/reconstruct/calib_images.py), exercised directly on images written here."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from tankside.sessions.errors import SessionsError
from tankside.sessions.reconstruct.calib_images import image_files, image_pairs
from tankside.sessions.reconstruct.frames import FrameSource, PairReader, read_image


def _frames(folder: Path, n: int, suffix: str = ".png", colour: bool = False, start: int = 0) -> list[np.ndarray]:
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for i in range(start, start + n):
        img = np.full((12, 16), 10 * i, np.uint8)
        img[i % 12, :] = 255
        cv2.imwrite(str(folder / f"f{i:03d}{suffix}"), cv2.cvtColor(img, cv2.COLOR_GRAY2BGR) if colour else img)
        out.append(img)
    return out


def test_pairs_come_in_order_and_colour_frames_are_made_grey(tmp_path: Path) -> None:
    left = _frames(tmp_path / "L", 6)
    right = _frames(tmp_path / "R", 6, colour=True)
    pairs = list(PairReader(tmp_path / "L", tmp_path / "R", prefetch=2))
    assert [i for i, _a, _b in pairs] == list(range(6))
    for i, a, b in pairs:
        assert a.ndim == 2 and np.array_equal(a, left[i])
        assert b.ndim == 2 and b.dtype == np.uint8 and np.array_equal(b, right[i])


def test_bad_sources_are_refused_naming_them(tmp_path: Path) -> None:
    _frames(tmp_path / "L", 3)
    _frames(tmp_path / "R", 2)
    with pytest.raises(SessionsError, match=r"left has 3 frames .* right has 2"):
        PairReader(tmp_path / "L", tmp_path / "R")
    (tmp_path / "empty").mkdir()
    with pytest.raises(SessionsError, match="folder holds no PNG or TIFF frames"):
        FrameSource(tmp_path / "empty")
    with pytest.raises(SessionsError, match="no such folder or video file"):
        FrameSource(tmp_path / "nope")
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not an image")
    with pytest.raises(SessionsError, match="cannot decode image"):
        read_image(bad)


def test_calibration_images_in_natural_order_and_paired(tmp_path: Path) -> None:
    for name in ("img10.jpg", "img2.jpg", "img1.jpg"):
        cv2.imwrite(str(tmp_path / name), np.zeros((4, 4), np.uint8))
    (tmp_path / "notes.txt").write_text("not an image")
    assert [p.name for p in image_files(tmp_path)] == ["img1.jpg", "img2.jpg", "img10.jpg"]
    assert [p.name for p in image_files(str(tmp_path / "img1*.jpg"))] == ["img1.jpg", "img10.jpg"]
    _frames(tmp_path / "A", 2)
    _frames(tmp_path / "B", 3)
    with pytest.raises(SessionsError, match=r"2 left images .* but 3 right images"):
        image_pairs(tmp_path / "A", tmp_path / "B")
    with pytest.raises(SessionsError, match="no such folder"):
        image_files(tmp_path / "missing")
