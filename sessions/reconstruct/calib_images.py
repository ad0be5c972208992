"""Calibration image sets from other people's tools: a folder of any image OpenCV reads (PNG, TIFF, JPEG, BMP,
…; OpenCV's own stereo sample is ``left01.jpg … left14.jpg``), or a glob pattern ('data/left*.jpg') when both
cameras share one folder.  Files are taken in natural name order (``img2`` before ``img10``)."""

from __future__ import annotations

import glob
import re
from pathlib import Path

import cv2
from tankside.sessions.errors import FrameSourceError

_SKIP = {".txt", ".csv", ".json", ".yml", ".yaml", ".xml", ".md", ".mat", ".npz", ".nc", ".zip"}


def _natural(p: Path) -> list[object]:
    return [int(s) if s.isdigit() else s.lower() for s in re.split(r"(\d+)", p.name)]


def image_files(spec: str | Path) -> list[Path]:
    """The images of ``spec`` (a folder, or a glob pattern), in natural name order; other files are left out."""
    s = str(spec)
    if any(ch in s for ch in "*?["):
        files = [Path(f) for f in glob.glob(s)]
        where = f"pattern {s!r}"
    else:
        p = Path(s)
        if not p.is_dir():
            raise FrameSourceError(
                f"{p}: no such folder (give a folder of images or a quoted pattern like 'data/left*.jpg')"
            )
        files = list(p.iterdir())
        where = f"folder {p}"
    imgs = sorted(
        (f for f in files if f.is_file() and f.suffix.lower() not in _SKIP and cv2.haveImageReader(str(f))),
        key=_natural,
    )
    if not imgs:
        raise FrameSourceError(f"{where} holds no image OpenCV can read (PNG, TIFF, JPEG, BMP, …)")
    return imgs


def image_pairs(left: str | Path, right: str | Path) -> tuple[list[Path], list[Path]]:
    """Left and right images paired by order; refused when the counts differ (both counts named)."""
    a, b = image_files(left), image_files(right)
    if len(a) != len(b):
        raise FrameSourceError(
            f"{len(a)} left images ({left}) but {len(b)} right images ({right}): pairs must match one to one"
        )
    return a, b
