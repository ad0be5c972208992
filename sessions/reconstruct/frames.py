"""Frame sources for offline reconstruction: folders of PNG/TIFF images or video files.

A folder's frames are its ``.png``/``.tif``/``.tiff`` files taken in name order; a video file is decoded
frame by frame with OpenCV (e.g. the thesis' ZCam E2 internal recordings).  Images come back as 2-D
``uint8`` or ``uint16`` arrays (colour is converted to grey).  :class:`PairReader` decodes the next pairs
on worker threads while the caller reconstructs, holding a bounded number of frames in memory.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np
from tankside.pipeline.types import Image
from tankside.sessions.errors import FrameSourceError

IMAGE_SUFFIXES = (".png", ".tif", ".tiff")
VIDEO_SUFFIXES = (".mp4", ".mov", ".avi", ".mkv", ".mxf")


def _to_gray(img: Image, name: str) -> Image:
    if img.ndim == 3:
        code = cv2.COLOR_BGRA2GRAY if img.shape[2] == 4 else cv2.COLOR_BGR2GRAY
        img = cv2.cvtColor(img, code)
    if img.dtype not in (np.uint8, np.uint16):
        raise FrameSourceError(f"{name}: pixel type {img.dtype} not supported (8- or 16-bit images only)")
    return img


def read_image(path: Path) -> Image:
    """Decode one 8/16-bit image file to a 2-D array; raises :class:`FrameSourceError` naming the file."""
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise FrameSourceError(f"{path}: cannot decode image (corrupt or not an image)")
    return _to_gray(img, str(path))


class FrameSource:
    """Frames of one camera from a folder of images or a video file."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.files: list[Path] = []
        self._video_count = 0
        if self.path.is_dir():
            self.files = sorted(p for p in self.path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
            if not self.files:
                raise FrameSourceError(f"{self.path}: folder holds no PNG or TIFF frames")
        elif self.path.is_file():
            cap = cv2.VideoCapture(str(self.path))
            if not cap.isOpened():
                raise FrameSourceError(f"{self.path}: cannot open as a video (and it is not a folder of frames)")
            self._video_count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
            cap.release()
        else:
            raise FrameSourceError(f"{self.path}: no such folder or video file")

    @property
    def is_video(self) -> bool:
        return not self.files

    def __len__(self) -> int:
        return len(self.files) if self.files else self._video_count

    def name(self, i: int) -> str:
        return str(self.files[i]) if self.files else f"{self.path}#frame{i}"

    def iter_video(self) -> Iterator[Image]:
        cap = cv2.VideoCapture(str(self.path))
        try:
            while True:
                ok, img = cap.read()
                if not ok:
                    break
                yield _to_gray(img, str(self.path))
        finally:
            cap.release()


class PairReader:
    """Iterate (index, left, right) over two frame sources with ``prefetch`` pairs decoded ahead.

    Raises :class:`FrameSourceError` before anything is read when the frame counts differ.
    """

    def __init__(self, left: str | Path, right: str | Path, prefetch: int = 4, workers: int = 2) -> None:
        self.left = FrameSource(left)
        self.right = FrameSource(right)
        if len(self.left) != len(self.right):
            raise FrameSourceError(
                f"left has {len(self.left)} frames ({self.left.path}), right has {len(self.right)} "
                f"({self.right.path}): frame i of left pairs with frame i of right, so counts must match"
            )
        self.prefetch = max(1, prefetch)
        self.workers = max(1, workers)

    def __len__(self) -> int:
        return len(self.left)

    def __iter__(self) -> Iterator[tuple[int, Image, Image]]:
        if self.left.is_video or self.right.is_video:
            yield from self._iter_video()
            return
        with ThreadPoolExecutor(max_workers=self.workers) as pool:
            queue: deque[tuple[int, Future[Image], Future[Image]]] = deque()
            n = len(self)
            nxt = 0
            while nxt < n or queue:
                while nxt < n and len(queue) < self.prefetch:
                    queue.append(
                        (
                            nxt,
                            pool.submit(read_image, self.left.files[nxt]),
                            pool.submit(read_image, self.right.files[nxt]),
                        )
                    )
                    nxt += 1
                i, fl, fr = queue.popleft()
                yield i, fl.result(), fr.result()

    def _iter_video(self) -> Iterator[tuple[int, Image, Image]]:
        def frames(src: FrameSource) -> Iterator[Image]:
            if src.is_video:
                yield from src.iter_video()
            else:
                for p in src.files:
                    yield read_image(p)

        count = 0
        for i, (a, b) in enumerate(zip(frames(self.left), frames(self.right), strict=False)):
            count += 1
            yield i, a, b
        if count == 0:
            raise FrameSourceError(f"{self.left.path}: no frame could be decoded")
