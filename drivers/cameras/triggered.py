"""Two hardware-triggered cameras paired by trigger count, every lost frame accounted for.

:class:`TriggeredPair` starts both cameras (already configured in trigger mode) and drains each on its own
thread, so a camera waiting for a late frame never holds the other's buffers.  ``get(count)`` waits for the
two frames of trigger ``count`` and returns a :class:`PairOutcome`: both frames, or — when a camera has
moved past ``count`` without a good frame for it — which camera lost it and how (``incomplete``: the frame
came with lost packets and was discarded by the driver; ``dropped``: it never came).  A camera that
delivers nothing at all for ``timeout_s`` raises :class:`CameraStopped` naming it and the last trigger it
delivered.  Frames wait here until asked for, at most ``keep`` per camera (older ones are given up:
``overrun``, the host fell that far behind).

A camera's watermark is the newest trigger count it has shown in any state: :attr:`.aravis.AravisCamera.seen`
where the driver has it (incomplete frames count), else the newest good frame's count.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from ..errors import CameraError
from .base import Camera, GrabbedFrame
from .pairing import frame_key


class CameraStopped(CameraError):
    """A triggered camera delivered nothing (good or not) within the timeout, or its driver failed."""


@dataclass
class PairOutcome:
    """Trigger ``count``: ``frames`` (in camera order) or ``None`` with ``missing`` {camera: why}."""

    count: int
    frames: tuple[GrabbedFrame, GrabbedFrame] | None
    missing: dict[str, str] = field(default_factory=dict)


@dataclass
class _Feed:
    camera: Camera
    good: dict[int, GrabbedFrame] = field(default_factory=dict)
    watermark: int = 0
    last_progress: float = 0.0
    error: str = ""
    overrun: int = 0
    lost: dict[str, int] = field(default_factory=lambda: {"incomplete": 0, "dropped": 0})


class TriggeredPair:
    def __init__(
        self, cameras: Sequence[Camera], grab_slice_s: float = 0.05, keep: int = 64, late_s: float = 0.3
    ) -> None:
        if len(cameras) != 2 or cameras[0].name == cameras[1].name:
            raise CameraError(f"a triggered pair needs two distinct cameras, got {[c.name for c in cameras]}")
        self.names = [c.name for c in cameras]
        self._feeds = [_Feed(c) for c in cameras]
        self.grab_slice_s, self.keep, self.late_s = grab_slice_s, keep, late_s
        self._cond = threading.Condition()
        self._halt = threading.Event()
        self._threads: list[threading.Thread] = []

    def start(self) -> None:
        """Start acquisition on both cameras (trigger mode: nothing comes until the first pulse)."""
        now = time.monotonic()
        for f in self._feeds:
            f.camera.start()
            f.last_progress = now
        self._halt.clear()
        self._threads = [
            threading.Thread(target=self._drain, args=(f,), name=f"{f.camera.name}-drain", daemon=True)
            for f in self._feeds
        ]
        for t in self._threads:
            t.start()

    def _drain(self, feed: _Feed) -> None:
        cam = feed.camera
        while not self._halt.is_set():
            try:
                frame = cam.grab(self.grab_slice_s)
            except Exception as exc:  # the driver lost the camera
                with self._cond:
                    feed.error = f"{type(exc).__name__}: {exc}"
                    self._cond.notify_all()
                return
            seen = getattr(cam, "seen", None)
            with self._cond:
                mark = feed.watermark
                if frame is not None:
                    key = frame_key(frame)
                    feed.good[key] = frame
                    mark = max(mark, key)
                    while len(feed.good) > self.keep:
                        del feed.good[min(feed.good)]
                        feed.overrun += 1
                if isinstance(seen, int):
                    mark = max(mark, seen)
                if mark > feed.watermark:
                    feed.watermark = mark
                    feed.last_progress = time.monotonic()
                    self._cond.notify_all()

    def _why_lost(self, feed: _Feed, count: int) -> str:
        ids = getattr(feed.camera, "incomplete_ids", ())
        return "incomplete" if count in ids else "dropped"

    def get(self, count: int, timeout_s: float = 1.0, last: bool = False) -> PairOutcome:
        """The pair of trigger ``count`` (1, 2, …), waiting up to ``timeout_s`` s for a camera to move past it.

        A camera that delivers nothing by then has stopped (:class:`CameraStopped`), unless ``count`` is the run's
        ``last`` trigger: no newer frame can come to tell a lost frame from a stopped camera, so its frame is
        counted lost (``dropped``) and the run keeps what it recorded instead of ending aborted."""
        end = time.monotonic() + timeout_s
        with self._cond:
            passed_at: float | None = None
            while True:
                pending = [f for f in self._feeds if count not in f.good and f.watermark < count]
                if not pending:  # a camera past ``count`` without it: its incomplete frame may still come (Aravis
                    unexplained = [
                        f
                        for f in self._feeds
                        if count not in f.good  # hands over a frame missing
                        and count not in getattr(f.camera, "incomplete_ids", ())  # packets after
                        and f.watermark < count + 2
                    ]  # its successor), until two newer ones came
                    now = time.monotonic()
                    passed_at = now if passed_at is None else passed_at
                    if not unexplained or now - passed_at >= self.late_s:
                        break
                    self._cond.wait(min(self.late_s, 0.05))
                    continue
                broken = [f for f in pending if f.error]
                if broken:
                    f = broken[0]
                    raise CameraStopped(f"camera {f.camera.name} failed after trigger {f.watermark}: {f.error}")
                left = end - time.monotonic()
                if left <= 0 and last:
                    break
                if left <= 0:
                    f = pending[0]
                    raise CameraStopped(
                        f"camera {f.camera.name} delivered no frame for trigger {count} within "
                        f"{timeout_s:g} s (last frame: trigger {f.watermark}; "
                        f"{f.camera.statistics().as_dict()})"
                    )
                self._cond.wait(min(left, 0.1))
            got = [f.good.pop(count, None) for f in self._feeds]
            for f in self._feeds:
                for k in [k for k in f.good if k < count]:
                    del f.good[k]
            missing: dict[str, str] = {}
            for f, g in zip(self._feeds, got, strict=True):
                if g is None:
                    why = self._why_lost(f, count)
                    missing[f.camera.name] = why
                    f.lost[why] += 1
        if missing:
            return PairOutcome(count, None, missing)
        a, b = got
        assert a is not None and b is not None
        return PairOutcome(count, (a, b))

    def stop(self) -> None:
        self._halt.set()
        for t in self._threads:
            if t is not threading.current_thread():
                t.join(2)
        self._threads = []
        for f in self._feeds:
            f.camera.stop_acquisition()

    def stats(self) -> dict[str, dict[str, Any]]:
        """Per camera: the driver's counters (delivered, incomplete, dropped), pairs lost to it by reason, frames
        given up while the host was behind, the newest trigger count seen, and the transport's counters where the
        driver has them (``stream``)."""
        out: dict[str, dict[str, Any]] = {}
        with self._cond:
            for f in self._feeds:
                out[f.camera.name] = {
                    **f.camera.statistics().as_dict(),
                    "pairs_lost": dict(f.lost),
                    "overrun": f.overrun,
                    "last_trigger": f.watermark,
                }
        for f in self._feeds:  # the transport's own view (Aravis: frames missing whole, no free buffer, …)
            stream = getattr(f.camera, "stream_statistics", None)
            if callable(stream):
                try:
                    st = stream()
                except Exception:
                    continue
                keep = ("n_missing_frames", "n_underruns", "n_timeouts", "n_missing_packets", "n_ignored_packets")
                out[f.camera.name]["stream"] = {k: st[k] for k in keep if k in st}
        return out
