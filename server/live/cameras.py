"""Live camera previews for the Setup page: one worker thread per camera.

Each worker takes the newest frame, computes the focus metric (eq. 2.13, on a 2× downsampled frame
at preview size), histogram, saturation and suggested exposure, paints the Sobel peaking overlay
(eq. 2.14) when on, encodes a JPEG of at most :data:`PREVIEW_WIDTH` px and publishes it with its
metadata; WebSocket clients wait on :meth:`Preview.wait_newer`.  Simulated cameras run at binning 2
(1024×768) for the preview; GenICam cameras (``driver = "aravis"`` in the rig config) free-run at their
configured rate.  A configured camera that cannot be opened is shown *lost* in the device bar with the
reason, and the other camera still previews.

A recording borrows the cameras (:meth:`LiveCameras.lend` / :meth:`LiveCameras.give_back`): every preview
worker parks (it stops grabbing and never restarts its camera) until they come back, so a GenICam camera — one
controller, one stream — serves the run alone.

Previews work only while somebody watches: a preview that nobody has asked for a frame for
:data:`IDLE_AFTER_S` (a live socket asks at least once a second; reading :attr:`Preview.last`, as the sync
check does, asks too) stops analysing and encoding, and stops its camera's acquisition when the preview
started it, so an unwatched Setup page costs no CPU.  The next request wakes it; the first fresh frame follows
within a frame period plus the camera's start.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import cv2
from tankside.drivers.base import DeviceState, SimDevice
from tankside.drivers.cameras.aravis import AravisCamera
from tankside.drivers.cameras.base import Camera, GrabbedFrame
from tankside.drivers.cameras.flume_source import FlumeSource
from tankside.drivers.cameras.sim import SimCamera
from tankside.drivers.cameras.trigger import BoardTrigger, SoftwareTrigger, TriggerSource
from tankside.drivers.errors import CameraError
from tankside.drivers.registry import DeviceRegistry
from tankside.pipeline.camsetup.exposure import histogram, saturated_fraction, suggest_exposure
from tankside.pipeline.camsetup.focus import FocusError, FocusHistory, focus_metric, peaking_overlay, to_display8

if TYPE_CHECKING:
    from tankside.server.config import CameraConfig

PREVIEW_WIDTH = 1024
IDLE_AFTER_S = 3.0  # nobody asked for a frame this long: the preview stops working until asked again
JPEG_QUALITY = 70  # ~15 % smaller than 80 at 1024×768, dots still crisp


@dataclass
class Preview:
    camera: Camera
    peaking: bool = True
    peaking_threshold: float = 120.0
    focus_roi: tuple[int, int, int, int] | None = None
    history: FocusHistory = field(default_factory=lambda: FocusHistory(size=200))
    jpeg: bytes = b""
    meta: dict[str, Any] = field(default_factory=dict)
    _last: GrabbedFrame | None = None
    seq: int = 0
    cond: threading.Condition = field(default_factory=threading.Condition)
    viewers: int = 0
    skipped: int = 0  # frames dropped before encoding because a newer one had arrived
    wanted_at: float = field(default_factory=time.monotonic)  # when somebody last asked for a frame
    wake: threading.Event = field(default_factory=threading.Event)  # set by a request while the preview idles
    idle: bool = False  # True while the preview does no work (nobody watching)

    listeners: set[tuple[asyncio.AbstractEventLoop, asyncio.Event]] = field(default_factory=set)
    # peaking per viewer: how many live sockets want the overlay (True) or the plain image (False); each frame
    # is encoded in the variants someone watches (``jpeg`` is the one ``peaking`` says, for readers of latest())
    watching: dict[bool, int] = field(default_factory=lambda: {True: 0, False: 0})
    jpegs: dict[bool, bytes] = field(default_factory=dict)

    def watch(self, peaking: bool, delta: int) -> None:
        """A live socket starts (+1) or stops (−1) watching the ``peaking`` variant."""
        with self.cond:
            self.watching[peaking] = max(0, self.watching[peaking] + delta)

    def variants(self) -> tuple[bool, ...]:
        """The variants to encode: those watched, else the default one."""
        with self.cond:
            watched = tuple(v for v in (True, False) if self.watching[v] > 0)
        return watched or (self.peaking,)

    def jpeg_for(self, peaking: bool) -> bytes:
        """The newest frame as one viewer asked for it (the other variant until its first encode)."""
        with self.cond:
            return self.jpegs.get(peaking) or self.jpeg

    def want(self) -> None:
        """Somebody needs frames: keep (or get) the preview working."""
        self.wanted_at = time.monotonic()
        if self.idle:
            self.wake.set()

    def watched(self) -> bool:
        return time.monotonic() - self.wanted_at < IDLE_AFTER_S

    @property
    def last(self) -> GrabbedFrame | None:
        """The newest frame analysed (asking for it keeps the preview working)."""
        self.want()
        return self._last

    @last.setter
    def last(self, f: GrabbedFrame | None) -> None:
        self._last = f

    def wait_newer(self, seq: int, timeout_s: float = 1.0) -> tuple[int, bytes, dict[str, Any]]:
        self.want()
        with self.cond:
            self.cond.wait_for(lambda: self.seq > seq, timeout=timeout_s)
            return self.seq, self.jpeg, self.meta

    def latest(self) -> tuple[int, bytes, dict[str, Any]]:
        with self.cond:
            return self.seq, self.jpeg, self.meta

    async def next_frame(self, seq: int, timeout_s: float = 1.0) -> tuple[int, bytes, dict[str, Any]]:
        """The newest frame after ``seq`` (or the current one after ``timeout_s``), awaited on the event loop:
        the worker wakes the socket with ``call_soon_threadsafe``, no thread-pool hop per frame."""
        self.want()
        got = self.latest()
        if got[0] > seq:
            return got
        ev = asyncio.Event()
        key = (asyncio.get_running_loop(), ev)
        with self.cond:
            self.listeners.add(key)
        try:
            if self.latest()[0] == seq:
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(ev.wait(), timeout_s)
        finally:
            with self.cond:
                self.listeners.discard(key)
        return self.latest()

    def _notify(self) -> None:
        """Call with ``cond`` held, after a new frame is stored."""
        self.cond.notify_all()
        for loop, ev in list(self.listeners):
            with contextlib.suppress(RuntimeError):  # loop closed: its socket is gone
                loop.call_soon_threadsafe(ev.set)


class LiveCameras:
    """The station's cameras and their previews (created on first use of the camera API)."""

    def __init__(self, cameras: Sequence[CameraConfig | str], registry: DeviceRegistry | None = None) -> None:
        self.trigger = SoftwareTrigger(rate_hz=20.0)
        self.trigger_source = "software"  # or "board": the rig controller's pulses (BoardTrigger on its link)
        self._switch = threading.Lock()  # held while the trigger is swapped: workers do not restart cameras
        self.source = FlumeSource()
        self.cameras: dict[str, Camera] = {}
        self.errors: dict[str, str] = {}
        for i, c in enumerate(cameras[:2]):
            name = c if isinstance(c, str) else c.name
            cam: Camera
            if not isinstance(c, str) and c.driver == "aravis":
                try:
                    cam = AravisCamera(name, c.device_id, packet_size=c.packet_size)
                    cam.configure(trigger_mode="off")  # the preview free-runs; runs arm the hardware trigger
                except CameraError as exc:
                    self.errors[name] = str(exc)
                    placeholder = registry.get(name) if registry is not None and name in registry else None
                    if isinstance(placeholder, SimDevice):
                        placeholder.set_lost(str(exc))
                    continue
            else:
                cam = SimCamera(name, i, self.source, self.trigger)
                cam.configure(binning=2, frame_rate_hz=20.0, trigger_mode="on")  # paced by self.trigger
            self.cameras[name] = cam
            if registry is not None and hasattr(registry, "replace"):
                registry.replace(cam)  # the real twin takes over from the placeholder in the device bar
        self.previews = {n: Preview(c) for n, c in self.cameras.items()}
        self._stop = threading.Event()
        self._lent = threading.Event()  # set while a recording has the cameras
        self._parked = {n: threading.Event() for n in self.previews}  # worker n is not using its camera
        self._threads = [
            threading.Thread(target=self._work, args=(p,), name=f"preview-{n}", daemon=True)
            for n, p in self.previews.items()
        ]
        self._threads.append(
            threading.Thread(target=self.source.warm, args=(2, self._stop), name="flume-warm", daemon=True)
        )
        for t in self._threads:
            t.start()

    def _idle(self, p: Preview, started: bool) -> None:
        """Nobody watches ``p``: stop the camera if this worker started it, then sleep until asked (or closed)."""
        p.idle = True
        p.wake.clear()
        if started:
            with self._switch, contextlib.suppress(Exception):
                p.camera.stop_acquisition()
        self._parked[p.camera.name].set()  # idle: not using the camera (a recording may borrow it)
        while not self._stop.is_set() and not p.watched():
            p.wake.wait(0.5)
        p.idle = False

    def lend(self, timeout_s: float = 10.0) -> list[Camera]:
        """The cameras for a recording, in configuration order: each preview worker parks first (its current grab
        ends, at most ~0.5 s) and the cameras' acquisition is stopped; :meth:`give_back` resumes the previews."""
        self._lent.set()
        for n, ev in self._parked.items():
            if not ev.wait(timeout_s):
                raise CameraError(f"camera {n}: its preview did not let go within {timeout_s:g} s")
        for cam in self.cameras.values():
            with contextlib.suppress(Exception):
                cam.stop_acquisition()
        return list(self.cameras.values())

    def give_back(self) -> None:
        """The recording is over: previews may use the cameras again."""
        self._lent.clear()

    def _work(self, p: Preview) -> None:
        cam = p.camera
        started = False  # this worker started the camera's acquisition (so it may stop it when idle)
        parked = self._parked[cam.name]
        while not self._stop.is_set() and cam.state != DeviceState.CLOSED:
            if self._lent.is_set():  # a recording has the camera: hands off until it comes back
                parked.set()
                started = False
                self._stop.wait(0.1)
                continue
            parked.clear()
            if self._lent.is_set():
                continue
            if not p.watched():
                self._idle(p, started and cam.acquiring)
                started = False
                continue
            if not cam.acquiring:
                try:
                    with self._switch:
                        if not self._stop.is_set():
                            cam.start()
                            started = True
                except Exception:  # stopped by the e-stop or closed: wait for re-arm
                    self._stop.wait(0.5)
                    continue
            try:
                f = cam.grab(0.5)
                if f is None:
                    continue
                while (newer := cam.grab(0.0)) is not None:  # preview the newest frame: never queue up latency
                    f = newer
            except CameraError:  # acquisition stopped under us (close, e-stop, a run taking the camera)
                self._stop.wait(0.05)
                continue
            try:
                newer = self._publish(p, f)
                if newer is not None:  # it went stale while we worked on it: show the newer one instead
                    p.skipped += 1
                    self._publish(p, newer, last_chance=True)
            except Exception:  # a bad frame must not kill the preview
                continue

    def _publish(self, p: Preview, f: GrabbedFrame, last_chance: bool = False) -> GrabbedFrame | None:
        """Analyse, overlay, encode and publish ``f``; returns a newer frame instead (nothing published) when
        one arrived before encoding and ``last_chance`` is False."""
        img = f.image
        h, w = img.shape
        small = img
        if w > PREVIEW_WIDTH:
            k = PREVIEW_WIDTH / w
            small = cv2.resize(img, (PREVIEW_WIDTH, round(h * k)), interpolation=cv2.INTER_AREA)
        roi_error = ""
        if p.focus_roi is None:
            fm = focus_metric(small, downsample=2)
        else:  # the ROI is in the camera's image px: measure there (no preview rescale)
            try:
                fm = focus_metric(img, roi=p.focus_roi, downsample=2)
            except FocusError as exc:  # the image shrank under the ROI (binning, sensor ROI): whole frame
                roi_error = str(exc)
                fm = focus_metric(small, downsample=2)
        p.history.add(f.timestamp_s, fm)
        images = {v: peaking_overlay(small, p.peaking_threshold) if v else to_display8(small) for v in p.variants()}
        if not last_chance and (newer := p.camera.grab(0.0)) is not None:
            return newer
        jpegs: dict[bool, bytes] = {}
        for v, img8 in images.items():
            ok, enc = cv2.imencode(".jpg", img8, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
            if not ok:
                return None
            jpegs[v] = enc.tobytes()
        bgr = next(iter(images.values()))
        s = f.settings
        advice = suggest_exposure(img[::4, ::4], s.exposure_us, min_us=20.0, max_us=1e6)
        meta = {
            "type": "frame",
            "camera": f.camera,
            "frame_id": f.frame_id,
            "trigger_count": f.trigger_count,
            "t_capture_unix": time.time() - (time.monotonic() - f.timestamp_s),
            "t_sent_unix": time.time(),
            "width": int(bgr.shape[1]),
            "height": int(bgr.shape[0]),
            "focus": fm,
            "focus_best": p.history.best,
            "focus_history": [v for _, v in p.history.values][-100:],
            "histogram": histogram(img[::2, ::2], bins=64).tolist(),
            "saturated": saturated_fraction(img),
            "mean_dn": float(img[::4, ::4].mean()),
            "suggested_exposure_us": advice.suggested_us,
            "warning": advice.warning,
            "peaking": p.peaking,
            "peaking_threshold": p.peaking_threshold,
            "focus_roi": None if p.focus_roi is None else list(p.focus_roi),
            "focus_roi_error": roi_error,
            "settings": s.as_dict(),
            "statistics": p.camera.statistics().as_dict(),
            "preview_skipped": p.skipped,
        }
        with p.cond:
            p.seq += 1
            p.jpegs = jpegs
            p.jpeg, p.meta, p.last = jpegs.get(p.peaking) or next(iter(jpegs.values())), meta, f
            p._notify()
        return None

    def sim_cameras(self) -> list[SimCamera]:
        return [c for c in self.cameras.values() if isinstance(c, SimCamera)]

    def use_trigger(self, trigger: TriggerSource, rate_hz: float) -> dict[str, Any]:
        """Pace the simulated cameras by ``trigger`` (trigger mode on; Line0 for the board, else Software).

        The previous trigger (its polling or pacing thread) is closed.  Returns the cameras' read-back settings.
        """
        board = isinstance(trigger, BoardTrigger)
        out: dict[str, Any] = {}
        with self._switch:
            for cam in self.sim_cameras():
                cam.stop_acquisition()
                cam.use_trigger(trigger)
                s = cam.configure(
                    trigger_mode="on", trigger_source="Line0" if board else "Software", frame_rate_hz=rate_hz
                )
                out[cam.name] = s.as_dict()
            old, self.trigger = self.trigger, trigger
            self.trigger_source = "board" if board else "software"
            if old is not trigger:
                old.close()
        return out

    def trigger_state(self) -> dict[str, Any]:
        t = self.trigger
        d: dict[str, Any] = {"source": self.trigger_source, "pulses": t.count}
        if isinstance(t, BoardTrigger):
            d.update(rate_hz=t.rate_hz, polling=t.running, link_errors=t.errors, last_error=t.last_error)
        elif isinstance(t, SoftwareTrigger):
            d.update(rate_hz=t.rate_hz)
        return d

    def threads(self) -> list[threading.Thread]:
        """Every thread this object started that is still running (previews, warm-up, trigger pacing/polling)."""
        out = [t for t in self._threads if t.is_alive()]
        for t in (getattr(self.trigger, "_thread", None),):
            if isinstance(t, threading.Thread) and t.is_alive():
                out.append(t)
        for c in self.sim_cameras():
            t = getattr(c, "_thread", None)
            if isinstance(t, threading.Thread) and t.is_alive():
                out.append(t)
        return out

    def close(self) -> None:
        """Stop everything started here: preview workers, the flume warm-up, the cameras' acquisition threads,
        the trigger (software pacer or board poller), and close the cameras (idempotent)."""
        self._stop.set()
        for p in self.previews.values():
            p.wake.set()
        with self._switch:  # no worker restarts a camera from here on
            for c in self.cameras.values():
                c.stop_acquisition()
        for t in self._threads:
            if t is not threading.current_thread():
                t.join(3)
        self.trigger.close()
        for c in self.cameras.values():
            c.close()
