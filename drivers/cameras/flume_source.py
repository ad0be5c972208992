"""Scene irradiance for the simulated cameras: the virtual flume rendered once per wave phase, cached.

Rendering 2048×1536 frames costs ~0.1 s each, so :class:`FlumeSource` renders the (periodic) regular
wave at ``phases`` instants per period per binning level, caches them (uint16, LRU), and returns the
irradiance at any time by linear interpolation between neighbouring phases; an exposure longer than a
phase step is integrated over sub-samples (motion blur).  Both cameras come out of one render.

Irradiance is in DN of an 8-bit sensor at the reference exposure :data:`REF_EXPOSURE_US` and gain
:data:`REF_GAIN_DB` (the thesis' 6000 µs and 10 dB), noise-free; the sensor model lives in
:mod:`.sim`.  Binning ``b`` renders the same scene with focal length / b and image size / b.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ...pipeline.flume.ledclock import LedClock
from ...pipeline.flume.render import FlumeRenderer, Optics
from ...pipeline.flume.scene import FlumeScene
from ...pipeline.flume.surfaces import RegularWave

REF_EXPOSURE_US = 6000.0
REF_GAIN_DB = 10.0
F32 = NDArray[np.float32]


class FlumeSource:
    """Cached, time-interpolated irradiance of every camera of a virtual flume."""

    def __init__(
        self,
        scene: FlumeScene | None = None,
        surface: RegularWave | None = None,
        phases: int = 16,
        seed: int = 0,
        cache_size: int = 40,
        led: LedClock | None = None,
    ) -> None:
        self.scene = scene or FlumeScene()
        self.surface = surface or RegularWave()
        self.period_s = 1.0 / self.surface.freq_hz
        self.phases = phases
        self.seed = seed
        self.led = led if led is not None else LedClock(peak_dn=4000.0)  # LEDs outshine the dots
        self.sensor_size = self.scene.cameras[0].image_size
        self._renderers: dict[int, FlumeRenderer] = {}
        self._cache: OrderedDict[tuple[int, int], list[NDArray[np.uint16]]] = OrderedDict()
        self._cache_size = cache_size
        self._lock = threading.Lock()
        self._render_lock = threading.Lock()
        self.renders = 0
        rig = self.scene.rig()
        self.best_focus_mm = [
            float(np.linalg.norm(np.asarray(c.position_mm) - np.asarray(c.target_mm))) for c in self.scene.cameras
        ]
        self._cams = rig.cameras

    @property
    def n_cameras(self) -> int:
        return len(self.scene.cameras)

    def renderer(self, binning: int) -> FlumeRenderer:
        with self._lock:
            r = self._renderers.get(binning)
            if r is None:
                cams = [
                    replace(
                        c,
                        focal_px=c.focal_px / binning,
                        image_size=(c.image_size[0] // binning, c.image_size[1] // binning),
                    )
                    for c in self.scene.cameras
                ]
                scene = replace(self.scene, cameras=cams)
                optics = Optics(noise_dn=0.0, bit_depth=16, blur_px=0.9 / binning)
                r = FlumeRenderer(scene=scene, surface=self.surface, optics=optics, seed=self.seed)
                self._renderers[binning] = r
            return r

    def led_centres(self, index: int, binning: int) -> NDArray[np.float64]:
        """LED clock centres (n, 2) px in camera ``index`` at ``binning`` (pixel centres at integers)."""
        return self.led.centres_px(self.renderer(binning).rig.cameras[index])

    def _phase(self, binning: int, k: int) -> list[NDArray[np.uint16]]:
        k %= self.phases
        key = (binning, k)
        with self._lock:
            hit = self._cache.get(key)
            if hit is not None:
                self._cache.move_to_end(key)
                return hit
        with self._render_lock:  # one render at a time (2 cores); re-check after waiting
            with self._lock:
                hit = self._cache.get(key)
            if hit is None:
                frame = self.renderer(binning).render(k * self.period_s / self.phases)
                hit = [np.asarray(im, dtype=np.uint16) for im in frame.images]
                self.renders += 1
                with self._lock:
                    self._cache[key] = hit
                    while len(self._cache) > self._cache_size:
                        self._cache.popitem(last=False)
        return hit

    def warm(self, binning: int, stop: threading.Event | None = None) -> None:
        """Render every phase of ``binning`` now (call from a background thread; ``stop`` ends it early)."""
        for k in range(self.phases):
            if stop is not None and stop.is_set():
                return
            self._phase(binning, k)

    def at(self, index: int, binning: int, t_s: float) -> F32:
        """Irradiance (H, W) float32 of camera ``index`` at time ``t_s`` (s), interpolated between phases."""
        x = (t_s % self.period_s) / self.period_s * self.phases
        k = int(np.floor(x))
        a = np.float32(x - k)
        scale = np.float32(255.0 / 65535.0)  # the renderer's 16-bit output back to 8-bit DN
        p0 = self._phase(binning, k)[index]
        if a < 1e-3:
            return p0.astype(np.float32) * scale
        p1 = self._phase(binning, k + 1)[index]
        return (p0.astype(np.float32) * ((1 - a) * scale)) + p1.astype(np.float32) * (a * scale)

    def integrate(self, index: int, binning: int, t0_s: float, exposure_s: float) -> F32:
        """Mean irradiance over the exposure ``[t0_s, t0_s + exposure_s)`` (motion blur)."""
        step = self.period_s / self.phases
        m = int(min(max(1, np.ceil(4 * exposure_s / step)), 16))
        acc = self.at(index, binning, t0_s + exposure_s / (2 * m))
        for j in range(1, m):
            acc += self.at(index, binning, t0_s + (j + 0.5) * exposure_s / m)
        if m > 1:
            acc /= np.float32(m)
        return acc
