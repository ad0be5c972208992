"""The camera interface every backend implements (sim, Aravis GenICam), and its value types.

A camera is a :class:`~tankside.drivers.base.Device` of kind ``"camera"``:
``describe()`` → :class:`CameraInfo` (model, serial, sensor size, pixel formats and the
:class:`Bounds` of every setting); ``configure(**changes)`` checks every change against the bounds
*before* touching the device and returns the settings **read back from the camera**;
``start()`` / ``grab(timeout_s)`` → :class:`GrabbedFrame` / ``stop_acquisition()``;
``statistics()`` → :class:`CameraStats` (delivered, incomplete, dropped).

Units: exposure µs, gain dB, frame rate Hz, ROI in pixels of the (binned) sensor, origin top-left.
Images are ``uint8`` (Mono8) or ``uint16`` (Mono12, values 0..4095) arrays of shape ``(H, W)``.
"""

from __future__ import annotations

import threading
from abc import abstractmethod
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..base import Device, DeviceState
from ..errors import CameraError, DeviceStopped, SettingOutOfBounds

TRIGGER_MODES = ("off", "on")  # off: free run at frame_rate_hz; on: one frame per trigger pulse


@dataclass(frozen=True)
class Bounds:
    """Closed interval ``[minimum, maximum]`` of one numeric setting, in ``unit``."""

    minimum: float
    maximum: float
    unit: str = ""

    def check(self, camera: str, name: str, value: float) -> None:
        """Raise :class:`SettingOutOfBounds` naming the value, unit and the bound it breaks."""
        u = f" {self.unit}" if self.unit else ""
        if not np.isfinite(value):
            raise SettingOutOfBounds(f"{camera}: {name} {value}{u} is not a finite number")
        if value < self.minimum:
            raise SettingOutOfBounds(f"{camera}: {name} {value:g}{u} is below the minimum {self.minimum:g}{u}")
        if value > self.maximum:
            raise SettingOutOfBounds(f"{camera}: {name} {value:g}{u} exceeds the maximum {self.maximum:g}{u}")


@dataclass(frozen=True)
class CameraSettings:
    """What a camera is set to (as read back from it).

    ``roi`` is ``(x, y, width, height)`` px of the binned sensor; ``focus_mm`` is the focus ring's
    distance (only simulated lenses report it; ``None`` for a manual lens the driver cannot read).
    """

    exposure_us: float = 6000.0
    gain_db: float = 10.0
    frame_rate_hz: float = 25.0
    roi: tuple[int, int, int, int] = (0, 0, 0, 0)
    binning: int = 1
    pixel_format: str = "Mono8"
    trigger_mode: str = "off"
    trigger_source: str = "Software"
    focus_mm: float | None = None

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["roi"] = list(self.roi)
        return d


SETTING_NAMES = frozenset(f.name for f in fields(CameraSettings))


@dataclass(frozen=True)
class CameraInfo:
    """Static description of a camera."""

    name: str
    backend: str
    model: str
    serial: str
    vendor: str
    sensor_size: tuple[int, int]  # (width, height) px, unbinned
    pixel_formats: tuple[str, ...]
    bounds: dict[str, Bounds]
    trigger_sources: tuple[str, ...] = ("Software",)
    binnings: tuple[int, ...] = (1,)

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["bounds"] = {k: asdict(b) for k, b in self.bounds.items()}
        return d


@dataclass
class CameraStats:
    """Counters since ``start()``: frames delivered good, incomplete (lost packets, never passed on as
    good), dropped (triggered or expected but never delivered: late, overwritten, buffer underrun)."""

    delivered: int = 0
    incomplete: int = 0
    dropped: int = 0

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


@dataclass
class GrabbedFrame:
    """One good frame: image ``(H, W)``, the camera's frame id, exposure-start time (s, the station's
    monotonic clock for sim cameras, the camera's clock for hardware) and the trigger count (``None``
    when free-running)."""

    camera: str
    image: NDArray[Any]
    frame_id: int
    timestamp_s: float
    trigger_count: int | None = None
    settings: CameraSettings = field(default_factory=CameraSettings)
    received_s: float = 0.0  # station time.time() when the driver handed the frame over


class Camera(Device):
    """Base of every camera backend.  Subclasses implement the ``_`` methods."""

    kind = "camera"
    backend = "?"

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self._stats = CameraStats()
        self._acquiring = False
        self._settings_lock = threading.RLock()

    # --- description and settings ------------------------------------------------------
    @abstractmethod
    def describe(self) -> CameraInfo: ...

    @abstractmethod
    def settings(self) -> CameraSettings:
        """The settings as read back from the camera now."""

    def configure(self, **changes: Any) -> CameraSettings:
        """Check every change against :meth:`describe` bounds, then apply; returns the read-back settings.

        Nothing is applied when any change fails its check (the camera keeps all previous values).
        """
        unknown = set(changes) - SETTING_NAMES
        if unknown:
            raise CameraError(f"{self.name}: unknown setting(s) {', '.join(sorted(unknown))}")
        with self._settings_lock:
            self._check_usable()
            info = self.describe()
            current = self.settings()
            wanted = replace(current, **{k: v for k, v in changes.items() if v is not None})
            if changes.get("binning") is not None and changes.get("roi") is None:
                wanted = replace(wanted, roi=(0, 0, 0, 0))  # full (binned) sensor
            self.validate(info, wanted, changes)
            self._apply(current, wanted)
            return self.settings()

    def validate(self, info: CameraInfo, s: CameraSettings, changes: dict[str, Any]) -> None:
        """Raise for any requested value outside the camera's limits (naming value, unit and bound)."""
        b = info.bounds
        for key in ("exposure_us", "gain_db", "frame_rate_hz", "focus_mm"):
            if changes.get(key) is not None and key in b:
                b[key].check(self.name, key, float(changes[key]))
        if changes.get("focus_mm") is not None and "focus_mm" not in b:
            raise CameraError(f"{self.name}: this lens has no remote focus")
        if s.pixel_format not in info.pixel_formats:
            raise CameraError(f"{self.name}: pixel format {s.pixel_format!r} not in {list(info.pixel_formats)}")
        if s.trigger_mode not in TRIGGER_MODES:
            raise CameraError(f"{self.name}: trigger mode {s.trigger_mode!r} not in {list(TRIGGER_MODES)}")
        if s.trigger_source not in info.trigger_sources:
            raise CameraError(f"{self.name}: trigger source {s.trigger_source!r} not in {list(info.trigger_sources)}")
        if s.binning not in info.binnings:
            raise CameraError(f"{self.name}: binning {s.binning} not in {list(info.binnings)}")
        if "roi" in changes or "binning" in changes:
            w, h = info.sensor_size[0] // s.binning, info.sensor_size[1] // s.binning
            x, y, rw, rh = (int(v) for v in s.roi)
            if rw == 0 and rh == 0:
                return
            if rw < 16 or rh < 16:
                raise SettingOutOfBounds(f"{self.name}: ROI {rw}x{rh} px is below the minimum 16x16 px")
            if x < 0 or y < 0 or x + rw > w or y + rh > h:
                raise SettingOutOfBounds(
                    f"{self.name}: ROI x={x} y={y} {rw}x{rh} px exceeds the sensor {w}x{h} px (binning {s.binning})"
                )

    @abstractmethod
    def _apply(self, current: CameraSettings, wanted: CameraSettings) -> None:
        """Write the (already checked) settings to the device."""

    # --- acquisition ---------------------------------------------------------------------
    @property
    def acquiring(self) -> bool:
        return self._acquiring

    def start(self) -> None:
        """Start acquisition and reset the statistics."""
        with self._lock:
            self._check_usable()
            if self._acquiring:
                return
            self._stats = CameraStats()
            self._start()
            self._acquiring = True
            self._set_state(DeviceState.BUSY, "acquiring")

    def stop_acquisition(self) -> None:
        with self._lock:
            if self._acquiring:
                self._acquiring = False
                self._stop()
            if self._state == DeviceState.BUSY:
                self._set_state(DeviceState.OK, "")

    @abstractmethod
    def grab(self, timeout_s: float = 1.0) -> GrabbedFrame | None:
        """The next good frame, or ``None`` after ``timeout_s`` (incomplete frames are counted, skipped)."""

    def statistics(self) -> CameraStats:
        return replace(self._stats)

    @abstractmethod
    def _start(self) -> None: ...

    @abstractmethod
    def _stop(self) -> None: ...

    def _halt(self) -> None:
        self._acquiring = False
        self._stop()

    def _check_usable(self) -> None:
        if self._state == DeviceState.STOPPED:
            raise DeviceStopped(f"{self.name}: emergency-stopped; re-arm first")
        if self._state in (DeviceState.CLOSED, DeviceState.LOST):
            raise CameraError(f"{self.name}: camera is {self._state.value}")

    def health(self) -> dict[str, Any]:
        h = super().health()
        h["statistics"] = self._stats.as_dict()
        h["backend"] = self.backend
        return h

    def close(self) -> None:
        with self._lock:
            if self._acquiring:
                self._acquiring = False
                self._stop()
            super().close()
