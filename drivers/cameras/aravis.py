"""GenICam cameras (GigE Vision, USB3 Vision) through Aravis' GObject bindings (``gi.repository.Aravis`` 0.8).

Needs Debian's ``gir1.2-aravis-0.8`` and PyGObject (see docker/system-deps.sh).  Tested against
``arv-fake-gv-camera-0.8 -i lo`` and the virtual-flume GigE cameras of ``tankside sim gige``
(:mod:`.gige_sim`).  ``Aravis.update_device_list()`` is called before every open: without it the camera
opens but no buffer ever arrives.  A camera is named by its Aravis device id, or by its serial number (the
rig file's ``device_id``), or ``None`` for the first one found.  GigE Vision and USB3 Vision devices open the
same way; a USB3 Vision camera Aravis lists but cannot open is usually a permissions problem (udev rule, see
docs/cameras.md).

Buffers whose status is not SUCCESS (``MISSING_PACKETS``, ``TIMEOUT``, ``SIZE_MISMATCH``, …) are
counted ``incomplete`` and given straight back to the stream — never passed on as frames.  Frames the
camera sent but the host never saw (gaps in the frame id, stream underruns) are counted ``dropped``.
Frame ids are the camera's 16-bit GVSP block ids (1..65535, 0 skipped), unwrapped here into a count since
:meth:`start` (a first id up to 64 counts from ``AcquisitionStart``; a larger one — a camera that does not
restart its ids, as Aravis' stock fake camera — is frame 1).  In trigger mode that count is the trigger
count (cameras armed before the first pulse, as the recorder does), so :attr:`GrabbedFrame.trigger_count`
carries it for pairing.  :attr:`AravisCamera.seen` is the newest count seen in any state (good or
incomplete): a pairing waiting for a lower count from this camera waits in vain.
Gain is the GenICam ``Gain`` feature (dB on SFNC cameras; the fake camera's 0..10 has no unit).
"""

from __future__ import annotations

import time
from collections import deque
from typing import Any

import numpy as np

from ..errors import CameraError
from .base import Bounds, Camera, CameraInfo, CameraSettings, GrabbedFrame
from .discovery import CameraEntry

_Aravis: Any = None
_why: str = ""
N_BUFFERS = 8  # stream buffers at least; more for small frames, up to BUFFER_BUDGET_BYTES
BUFFER_BUDGET_BYTES = 128 * 2**20
MAX_BUFFERS = 64
SOCKET_BUFFER_BYTES = 8 * 2**20  # GigE Vision receive socket (the kernel caps it at net.core.rmem_max)


def _load() -> Any:
    global _Aravis, _why
    if _Aravis is None and not _why:
        try:
            import gi

            gi.require_version("Aravis", "0.8")
            from gi.repository import Aravis

            _Aravis = Aravis
        except (ImportError, ValueError) as exc:
            _why = (
                f"Aravis GObject bindings unavailable ({exc}); install gir1.2-aravis-0.8 "
                "(docker/system-deps.sh) and PyGObject<3.51"
            )
    return _Aravis


def aravis_available() -> tuple[bool, str]:
    """(True, "") when ``gi.repository.Aravis`` 0.8 imports, else (False, why)."""
    return (_load() is not None), _why


def aravis_devices() -> list[CameraEntry]:
    """Every device Aravis can see now (GigE Vision on every interface, USB3 Vision)."""
    A = _load()
    if A is None:
        raise CameraError(_why)
    A.update_device_list()
    return [
        CameraEntry(
            A.get_device_id(i),
            "aravis",
            A.get_device_model(i) or "",
            A.get_device_serial_nbr(i) or "",
            A.get_device_vendor(i) or "",
            A.get_device_protocol(i) or "",
        )
        for i in range(A.get_n_devices())
    ]


def resolve_device(device_id: str | None) -> str | None:
    """The Aravis id for ``device_id``: itself when Aravis lists it, else the id of the one device whose serial
    number is ``device_id`` (rig files name cameras by serial); unchanged when neither matches."""
    if device_id is None:
        return None
    devices = aravis_devices()
    if any(e.id == device_id for e in devices):
        return device_id
    by_serial = [e.id for e in devices if e.serial == device_id]
    return by_serial[0] if len(by_serial) == 1 else device_id


FRAME_ID_SPAN = 65535  # GVSP block ids run 1..65535 and wrap to 1 (0 is invalid)
RESTARTED_IDS = 64  # a first frame id up to this: the camera counts from AcquisitionStart (else it is frame 1)


def _bounds(pair: Any, unit: str) -> Bounds:
    lo, hi = (pair.min, pair.max) if hasattr(pair, "min") else pair
    return Bounds(float(lo), float(hi), unit)


class AravisCamera(Camera):
    """A GenICam camera opened by Aravis device id (``None``: the first one found)."""

    backend = "aravis"

    def __init__(self, name: str, device_id: str | None = None, packet_size: int | None = None) -> None:
        super().__init__(name)
        A = _load()
        if A is None:
            raise CameraError(f"{name}: {_why}")
        self._A = A
        A.update_device_list()
        aravis_id = resolve_device(device_id)
        try:
            self.cam = A.Camera.new(aravis_id)
        except Exception as exc:  # GLib.Error
            seen = ", ".join(f"{e.id} (serial {e.serial})" for e in aravis_devices()) or "none"
            raise CameraError(f"{name}: cannot open camera {device_id or '(first)'}: {exc} (seen: {seen})") from None
        self.device_id = aravis_id or self.cam.get_device_id()
        if packet_size is not None and self.cam.is_gv_device():
            try:
                self.cam.gv_set_packet_size(int(packet_size))
            except Exception as exc:
                raise CameraError(f"{name}: GigE Vision packet size {packet_size} B refused: {exc}") from None
        self._stream: Any = None
        self._last_id: int | None = None
        self._count = 0  # frames since start() by frame id (unwrapped), good or not
        self.seen = 0  # newest such count seen in any state (see module docstring)
        self.incomplete_ids: deque[int] = deque(maxlen=4096)  # counts of the latest incomplete frames
        self._info: CameraInfo | None = None
        self._snapshot: CameraSettings | None = None

    @property
    def simulated(self) -> bool:
        """True for the virtual-flume GigE cameras of ``tankside sim gige`` (a real protocol, a simulated scene)."""
        from .gige_sim import MODEL, VENDOR

        info = self.describe()
        return info.vendor == VENDOR and info.model == MODEL

    def describe(self) -> CameraInfo:
        if self._info is None:
            c = self.cam
            w, h = c.get_sensor_size()
            binnings: tuple[int, ...] = (1,)
            if c.is_binning_available():
                lo, hi = c.get_x_binning_bounds()
                binnings = tuple(b for b in (1, 2, 4, 8) if lo <= b <= hi)
            self._info = CameraInfo(
                name=self.name,
                backend="aravis",
                model=c.get_model_name() or "",
                serial=c.get_device_serial_number() or "",
                vendor=c.get_vendor_name() or "",
                sensor_size=(int(w), int(h)),
                pixel_formats=tuple(c.dup_available_pixel_formats_as_strings()),
                bounds={
                    "exposure_us": _bounds(c.get_exposure_time_bounds(), "µs"),
                    "gain_db": _bounds(c.get_gain_bounds(), "dB"),
                    "frame_rate_hz": _bounds(c.get_frame_rate_bounds(), "Hz"),
                },
                trigger_sources=tuple(c.dup_available_trigger_sources()),
                binnings=binnings,
            )
        return self._info

    def settings(self) -> CameraSettings:
        try:
            return self._read_settings()
        except CameraError:
            raise
        except Exception as exc:  # GLib.Error: the camera does not answer (unplugged, powered off)
            raise CameraError(f"{self.name}: cannot read the camera's settings: {exc}") from None

    def _read_settings(self) -> CameraSettings:
        c = self.cam
        if c is None:
            raise CameraError(f"{self.name}: camera is closed")
        x, y, w, h = c.get_region()
        bx, _ = c.get_binning()
        try:
            mode = "on" if c.get_string("TriggerMode") == "On" else "off"
        except Exception:
            mode = "off"
        try:
            src = c.get_trigger_source() or "Software"
        except Exception:
            src = "Software"
        self._snapshot = CameraSettings(
            exposure_us=float(c.get_exposure_time()),
            gain_db=float(c.get_gain()),
            frame_rate_hz=float(c.get_frame_rate()),
            roi=(int(x), int(y), int(w), int(h)),
            binning=int(bx),
            pixel_format=c.get_pixel_format_as_string(),
            trigger_mode=mode,
            trigger_source=src,
            focus_mm=None,
        )
        return self._snapshot

    def _apply(self, current: CameraSettings, wanted: CameraSettings) -> None:
        c = self.cam
        restart = self._acquiring and (
            wanted.roi != current.roi
            or wanted.binning != current.binning
            or wanted.pixel_format != current.pixel_format
        )
        if restart:
            self._stop()
        try:
            if wanted.binning != current.binning:
                c.set_binning(wanted.binning, wanted.binning)
            if wanted.pixel_format != current.pixel_format:
                c.set_pixel_format_from_string(wanted.pixel_format)
            if wanted.roi != current.roi:
                x, y, w, h = wanted.roi
                if w == 0 and h == 0:
                    sw, sh = self.describe().sensor_size
                    x, y, w, h = 0, 0, sw // wanted.binning, sh // wanted.binning
                c.set_region(x, y, w, h)
            if wanted.trigger_mode != current.trigger_mode or wanted.trigger_source != current.trigger_source:
                if wanted.trigger_mode == "on":
                    c.set_trigger(wanted.trigger_source)
                else:
                    c.clear_triggers()
            if wanted.exposure_us != current.exposure_us:
                c.set_exposure_time(wanted.exposure_us)
            if wanted.gain_db != current.gain_db:
                c.set_gain(wanted.gain_db)
            if wanted.frame_rate_hz != current.frame_rate_hz:
                c.set_frame_rate(wanted.frame_rate_hz)
        except Exception as exc:  # GLib.Error from the device
            raise CameraError(f"{self.name}: the camera refused the settings: {exc}") from None
        finally:
            if restart:
                self._start()

    # --- acquisition -----------------------------------------------------------------------
    def _start(self) -> None:
        A = self._A
        self._stream = None  # an old stream released first: its end resets the stream channel the new one uses
        stream = self.cam.create_stream(None, None)
        if stream is None:
            raise CameraError(f"{self.name}: could not create a stream")
        payload = self.cam.get_payload()
        if self.cam.is_gv_device():  # a host busy for a moment must not overflow the socket: frames lost whole
            try:
                stream.set_property("socket-buffer", A.GvStreamSocketBuffer.FIXED)
                stream.set_property("socket-buffer-size", SOCKET_BUFFER_BYTES)
            except (TypeError, AttributeError):
                pass
        n = max(N_BUFFERS, min(MAX_BUFFERS, BUFFER_BUDGET_BYTES // max(payload, 1)))
        for _ in range(n):
            stream.push_buffer(A.Buffer.new_allocate(payload))
        self._stream = stream
        self._last_id = None
        self._count = self.seen = 0
        self.incomplete_ids.clear()
        self._snapshot = self.settings()
        self.cam.start_acquisition()

    def _stop(self) -> None:
        try:
            self.cam.stop_acquisition()
        except Exception:
            pass
        self._stream = None

    def trigger_software(self) -> None:
        """Fire one software trigger (trigger mode on, source Software)."""
        self.cam.software_trigger()

    def grab(self, timeout_s: float = 1.0) -> GrabbedFrame | None:
        A = self._A
        stream = self._stream
        if stream is None:
            raise CameraError(f"{self.name}: not acquiring; call start() first")
        end = time.monotonic() + timeout_s
        while True:
            left_us = int(max(end - time.monotonic(), 0.0) * 1e6)
            buf = stream.timeout_pop_buffer(max(left_us, 1000))
            if buf is None:
                return None
            try:
                fid = int(buf.get_frame_id())
                if self._last_id is None:  # a camera counting from AcquisitionStart: frames before it never came
                    step = fid if 1 <= fid <= RESTARTED_IDS else 1
                else:  # signed distance on the 16-bit wheel: > 0 newer, <= 0 a late or repeated frame
                    step = (fid - self._last_id + FRAME_ID_SPAN // 2) % FRAME_ID_SPAN - FRAME_ID_SPAN // 2
                if step <= 0:
                    count = self._count + step
                    if step == 0 or count < 1:
                        continue
                    self._stats.dropped -= 1  # counted dropped when its successors came; here it is after all
                else:
                    self._stats.dropped += step - 1
                    self._count += step
                    self._last_id = fid
                    count = self._count
                self.seen = self._count
                if buf.get_status() != A.BufferStatus.SUCCESS:
                    self._stats.incomplete += 1
                    self.incomplete_ids.append(count)
                    if time.monotonic() >= end:
                        return None
                    continue
                w, h = buf.get_image_width(), buf.get_image_height()
                data = buf.get_image_data()
                snap = self._snapshot or self.settings()
                pf = snap.pixel_format
                dtype = np.uint16 if ("16" in pf or "12" in pf or "10" in pf) else np.uint8
                img = np.frombuffer(data, dtype=dtype, count=w * h).reshape(h, w).copy()
                self._stats.delivered += 1
                trig = count if snap.trigger_mode == "on" else None
                return GrabbedFrame(self.name, img, count, buf.get_timestamp() / 1e9, trig, snap, time.time())
            finally:
                stream.push_buffer(buf)

    def stream_statistics(self) -> dict[str, int]:
        """Aravis' own stream counters since :meth:`start` (n_completed_buffers, n_failures, n_underruns: no free
        buffer, n_missing_frames, n_resent_packets, …, by Aravis' names)."""
        st = self._stream
        if st is None:
            return {}
        out: dict[str, int] = {}
        for i in range(st.get_n_infos()):
            name = st.get_info_name(i)
            try:
                out[name] = int(st.get_info_uint64(i))
            except Exception:  # a double-valued entry
                continue
        return out

    def close(self) -> None:
        super().close()
        self.cam = None
