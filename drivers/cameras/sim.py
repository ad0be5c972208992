"""Simulated cameras on the virtual flume, reacting to their settings as a real sensor does.

Sensor model (per pixel, 8-bit DN; Mono12 scales ×4095/255):
  signal = irradiance × (exposure / 6000 µs) × 10^((gain − 10 dB)/20) + black level 2 DN
  noise σ² = signal × g / K0 + (0.5 DN × g)²,  g = 10^(gain/20) linear gain, K0 = 39 e⁻/DN at 0 dB
  (shot noise + read noise, both amplified by the gain), then clipped at full scale (saturation).
Motion blur: the irradiance is integrated over the exposure.  Focus ring: a Gaussian defocus of
σ = 60 px × |focus − best| / best (native pixels; best = camera-to-target distance).  The LED binary
clock in view shows the trigger source's board time, integrated over the exposure like everything else.

Trigger mode ``off`` free-runs at ``frame_rate_hz``; ``on`` exposes once per pulse of the camera's
:class:`~.trigger.TriggerSource` (plus ``trigger_delay_s``, a simulated per-camera latency), and a
pulse missed while the camera is busy is counted as dropped.
"""

from __future__ import annotations

import queue
import threading
import time
from dataclasses import replace
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ...pipeline.flume.ledclock import lit_fractions
from ..errors import CameraError, SettingOutOfBounds
from .base import Bounds, Camera, CameraInfo, CameraSettings, GrabbedFrame
from .flume_source import REF_EXPOSURE_US, REF_GAIN_DB, FlumeSource
from .trigger import SoftwareTrigger, TriggerSource

K0_E_PER_DN = 39.0
READ_NOISE_DN = 0.5
BLACK_DN = 2.0
DEFOCUS_PX_PER_REL = 60.0
READOUT_US = 500.0


class SimCamera(Camera):
    """Camera ``index`` of a :class:`FlumeSource`; shares its trigger source with its partner."""

    backend = "sim"

    def __init__(
        self,
        name: str,
        index: int,
        source: FlumeSource,
        trigger: TriggerSource | None = None,
        seed: int = 0,
        trigger_delay_s: float = 0.0,
    ) -> None:
        super().__init__(name)
        self.index, self.source = index, source
        self.trigger = trigger if trigger is not None else SoftwareTrigger()
        self.trigger_delay_s = trigger_delay_s
        w, h = source.sensor_size
        self._s = CameraSettings(roi=(0, 0, w, h), focus_mm=source.best_focus_mm[index])
        self._rng = np.random.default_rng(seed * 104729 + index)
        self._noise: dict[tuple[int, int], NDArray[np.float32]] = {}
        self._out: queue.Queue[GrabbedFrame] = queue.Queue(maxsize=4)
        self._thread: threading.Thread | None = None
        self._halt_ev = threading.Event()
        self._frame_id = 0

    @property
    def simulated(self) -> bool:
        return True

    def describe(self) -> CameraInfo:
        best = self.source.best_focus_mm[self.index]
        return CameraInfo(
            name=self.name,
            backend="sim",
            model="Virtual flume camera (MER2-301-125U3M-like)",
            serial=f"SIM{self.index:04d}",
            vendor="Tankside",
            sensor_size=self.source.sensor_size,
            pixel_formats=("Mono8", "Mono12"),
            bounds={
                "exposure_us": Bounds(20.0, 1_000_000.0, "µs"),
                "gain_db": Bounds(0.0, 24.0, "dB"),
                "frame_rate_hz": Bounds(0.1, 125.0, "Hz"),
                "focus_mm": Bounds(round(0.5 * best), round(2.0 * best), "mm"),
            },
            trigger_sources=("Software", "Line0"),
            binnings=(1, 2, 4),
        )

    def settings(self) -> CameraSettings:
        return self._s

    def validate(self, info: CameraInfo, s: CameraSettings, changes: dict[str, Any]) -> None:
        super().validate(info, s, changes)
        if s.trigger_mode == "off" and ("exposure_us" in changes or "frame_rate_hz" in changes):
            period_us = 1e6 / s.frame_rate_hz
            if s.exposure_us + READOUT_US > period_us:
                raise SettingOutOfBounds(
                    f"{self.name}: exposure {s.exposure_us:g} µs exceeds the maximum "
                    f"{period_us - READOUT_US:g} µs at {s.frame_rate_hz:g} Hz "
                    f"(frame period minus {READOUT_US:g} µs readout)"
                )

    def _apply(self, current: CameraSettings, wanted: CameraSettings) -> None:
        w, h = self.source.sensor_size
        if wanted.roi[2] == 0 and wanted.roi[3] == 0:
            wanted = replace(wanted, roi=(0, 0, w // wanted.binning, h // wanted.binning))
        wanted = replace(wanted, roi=tuple(int(v) for v in wanted.roi))  # type: ignore[arg-type]
        self._s = wanted

    # --- acquisition -----------------------------------------------------------------------
    def _start(self) -> None:
        self._halt_ev.clear()
        self._out = queue.Queue(maxsize=4)
        pulses = self.trigger.subscribe()  # before start() returns: no pulse after it is missed
        if isinstance(self.trigger, SoftwareTrigger):
            self.trigger.start()
        self._thread = threading.Thread(target=self._run, args=(pulses,), name=f"{self.name}-sim", daemon=True)
        self._thread.start()

    def _stop(self) -> None:
        self._halt_ev.set()
        t = self._thread
        if t is not None and t is not threading.current_thread():
            t.join(3)
        self._thread = None

    def grab(self, timeout_s: float = 1.0) -> GrabbedFrame | None:
        try:
            return self._out.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def _run(self, pulses: queue.Queue[tuple[int, float]]) -> None:
        t_next = time.monotonic()
        last_count: int | None = None
        try:
            while not self._halt_ev.is_set():
                s = self._s
                count: int | None = None
                if s.trigger_mode == "on":
                    try:
                        count, t_pulse = pulses.get(timeout=0.1)
                    except queue.Empty:
                        continue
                    if last_count is not None and count > last_count + 1:
                        self._stats.dropped += count - last_count - 1
                    last_count = count
                    t_exp = t_pulse + self.trigger_delay_s
                else:
                    last_count = None
                    t_exp = max(t_next, time.monotonic())  # a late render slows the camera, never bunches frames
                    t_next = t_exp + 1.0 / s.frame_rate_hz
                end = t_exp + s.exposure_us * 1e-6
                delay = end - time.monotonic()
                if delay > 0 and self._halt_ev.wait(delay):
                    break
                self._frame_id += 1
                img = self.expose(t_exp, s)
                frame = GrabbedFrame(self.name, img, self._frame_id, t_exp, count, s, time.time())
                if self._out.full():
                    try:
                        self._out.get_nowait()
                        self._stats.dropped += 1
                    except queue.Empty:
                        pass
                self._out.put_nowait(frame)
                self._stats.delivered += 1
        finally:
            self.trigger.unsubscribe(pulses)

    # --- image formation -------------------------------------------------------------------
    def defocus_sigma_px(self, s: CameraSettings) -> float:
        """Defocus blur σ in pixels of the binned sensor."""
        best = self.source.best_focus_mm[self.index]
        focus = best if s.focus_mm is None else s.focus_mm
        return DEFOCUS_PX_PER_REL * abs(focus - best) / best / s.binning

    def _noise_slice(self, h: int, w: int) -> NDArray[np.float32]:
        bank = self._noise.get((h, w))
        if bank is None:
            bank = self._rng.standard_normal((h + 61, w + 67), dtype=np.float32)
            self._noise[(h, w)] = bank
        dy, dx = int(self._rng.integers(0, 61)), int(self._rng.integers(0, 67))
        return bank[dy : dy + h, dx : dx + w]

    def expose(self, t_exp: float, s: CameraSettings) -> NDArray[Any]:
        """The image the sensor reads out for an exposure starting at ``t_exp`` (station monotonic s)."""
        b = s.binning
        exp_s = s.exposure_us * 1e-6
        irr = self.source.integrate(self.index, b, t_exp, exp_s)
        sigma = self.defocus_sigma_px(s)
        led = self.source.led
        centres = self.source.led_centres(self.index, b)
        board = self.trigger.board_time_s(t_exp)
        led.draw(irr, centres, lit_fractions(board, exp_s, led.ms_bits, led.s_bits), max(1.0, 2.5 / b))
        if sigma > 0.3:
            irr = np.asarray(cv2.GaussianBlur(irr, (0, 0), sigma), dtype=np.float32)
        x, y, w, h = s.roi
        irr = irr[y : y + h, x : x + w]
        g = 10.0 ** (s.gain_db / 20.0)
        k = np.float32(s.exposure_us / REF_EXPOSURE_US * 10.0 ** ((s.gain_db - REF_GAIN_DB) / 20.0))
        signal = irr * k + np.float32(BLACK_DN)
        var = signal * np.float32(g / K0_E_PER_DN) + np.float32((READ_NOISE_DN * g) ** 2)
        img = signal + np.sqrt(var) * self._noise_slice(h, w)
        if s.pixel_format == "Mono12":
            return np.clip(np.rint(img * np.float32(4095.0 / 255.0)), 0, 4095).astype(np.uint16)
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)

    def use_trigger(self, trigger: TriggerSource) -> None:
        """Pace trigger mode ``on`` by ``trigger`` (a :class:`~.trigger.BoardTrigger` for the rig controller's
        pulses on Line0) from the next :meth:`start`; refused while acquiring."""
        with self._lock:
            if self._acquiring:
                raise CameraError(f"{self.name}: stop acquisition before changing the trigger source")
            self.trigger = trigger

    def close(self) -> None:
        super().close()


def sim_pair(
    names: tuple[str, str] = ("cam0", "cam1"),
    source: FlumeSource | None = None,
    trigger: TriggerSource | None = None,
    seed: int = 0,
) -> list[SimCamera]:
    """Two simulated cameras on one flume and one trigger source."""
    src = source or FlumeSource(seed=seed)
    trig = trigger or SoftwareTrigger()
    return [SimCamera(n, i, src, trig, seed=seed) for i, n in enumerate(names)]
