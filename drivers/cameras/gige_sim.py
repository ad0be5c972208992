"""Virtual-flume GigE Vision cameras on loopback: Aravis' own fake camera serving the virtual flume's frames.

:class:`GigeSimulator` runs ``drivers/gige_sim/build/tankside-gige-sim`` (C, against ``libaravis-0.8``): one
``ArvGvFakeCamera`` per serial, so discovery, GVCP, GVSP and lost packets are Aravis' real code, and a host
opens these cameras with :class:`~.aravis.AravisCamera` exactly as a camera on a network.  Each camera has
its own loopback address (``127.42.0.10``, ``.11``, …): fake cameras sharing ``127.0.0.1`` collide on the
GVCP port.  Why C: the fill-pattern callback runs on the fake camera's own streaming thread at every frame;
called into Python (PyGObject) it needs the interpreter on that thread and stalled acquisition here.

Frames come from a **frame bank**, :func:`write_bank`: the virtual flume (:mod:`tankside.pipeline.flume`)
rendered once, noise-free at 16 bits, for each camera view — ``still`` frames of still water and ``phases``
instants of one period of the developed regular wave — in one file (``/dev/shm`` by default) that the C
program maps read-only.  Shared memory rather than a pipe of frames: the callback must fill a frame within
the fake camera's wake-up period (2.1 ms) whatever the Python side is doing, so it never waits on Python;
a pipe would put the renderer (≈ 0.1 s a 2048×1536 pair) in the frame path.  For a frame at scene time
``t`` the callback takes still water before ``wave_start_s``, then the nearest phase, crops the ROI, bins,
and applies the sensor model of :mod:`.sim` (signal × exposure / 6000 µs × 10^((gain − 10 dB)/20) + 2 DN
black, shot and read noise, clipping).  Gain is the fake camera's integer ``Gain`` (0..10), taken as dB.

Trigger: the simulated board's trigger line reaches the cameras over the **trigger cable**, UDP datagrams
to ``trigger_in`` (``rig_sim --trigger-out``, :class:`~tankside.drivers.sim_board.SimOptions`).  A camera in
trigger mode (``TriggerSource = Software``: Aravis' fake camera fires on nothing else) takes each rising edge
as one trigger; its frame carries the trigger count since ``AcquisitionStart`` as GVSP frame id and the
edge's board time as timestamp, and shows the flume at the edge's board time since trigger 1.  Free-running
(trigger mode off) it streams at ``AcquisitionFrameRate``, scene time counted from ``AcquisitionStart``.

Bank file layout (little-endian): a 128-byte header — ``b"TSGIGE1\\0"``, u32 header bytes, views, width,
height, still, phases, then f64 freq_hz, wave_start_s, ref_exposure_us, ref_gain_db — followed by
``views × (still + phases)`` frames of ``height × width`` uint16 (irradiance × 65535/255 in 8-bit DN at the
reference exposure and gain), view-major.

The C program forms every (bank frame, noise variant) once for a camera's current settings in a frame cache
(two noise draws alternating by wave period; at most 768 MB a camera), so serving a frame is one copy;
``stats()`` shows ``cache_ready`` / ``cache_size`` and :meth:`GigeSimulator.wait_cache` waits for it.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import struct
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import IO, Any

import numpy as np

from ..errors import CameraError
from ..sim_board import die_with_parent

GIGE_DIR = Path(__file__).resolve().parents[1] / "gige_sim"
EXE = GIGE_DIR / "build" / "tankside-gige-sim"
EXE_ENV = "TANKSIDE_GIGE_SIM"
BANK_MAGIC = b"TSGIGE1\0"
HEADER_BYTES = 128
REF_EXPOSURE_US = 6000.0
REF_GAIN_DB = 10.0
VENDOR, MODEL = "Tankside", "VirtualFlume-GV"


def device_id(serial: str) -> str:
    """The Aravis device id of the simulated camera ``serial`` (vendor-model-serial)."""
    return f"{VENDOR}-{MODEL}-{serial}"


def ensure_built() -> Path:
    """Build ``tankside-gige-sim`` with ``make -C drivers/gige_sim`` when missing or older than its source
    (``TANKSIDE_GIGE_SIM`` names another build instead); :class:`CameraError` says what is missing."""
    other = os.environ.get(EXE_ENV)
    if other:
        if not os.access(other, os.X_OK):
            raise CameraError(f"{EXE_ENV}={other!r} is not an executable GigE camera simulator")
        return Path(other)
    src = GIGE_DIR / "gige_sim.c"
    if EXE.exists() and EXE.stat().st_mtime >= max(src.stat().st_mtime, (GIGE_DIR / "Makefile").stat().st_mtime):
        return EXE
    if shutil.which("make") is None or shutil.which("cc") is None or shutil.which("pkg-config") is None:
        raise CameraError(
            "GigE camera simulator not built and cc/make/pkg-config are missing "
            "(docker/system-deps.sh installs them with libaravis-dev)"
        )
    proc = subprocess.run(["make", "-C", str(GIGE_DIR)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise CameraError(
            f"GigE camera simulator failed to build (needs libaravis-dev, libusb-1.0-0-dev):\n"
            f"{(proc.stderr or proc.stdout)[-2000:]}"
        )
    return EXE


@dataclass(frozen=True)
class BankInfo:
    path: Path
    views: int
    width: int
    height: int
    still: int
    phases: int
    freq_hz: float
    wave_start_s: float
    render_s: float

    @property
    def bytes(self) -> int:
        return HEADER_BYTES + self.views * (self.still + self.phases) * self.width * self.height * 2

    def as_dict(self) -> dict[str, Any]:
        return {
            "path": str(self.path),
            "views": self.views,
            "width": self.width,
            "height": self.height,
            "still": self.still,
            "phases": self.phases,
            "freq_hz": self.freq_hz,
            "wave_start_s": self.wave_start_s,
            "render_s": round(self.render_s, 2),
            "mb": round(self.bytes / 2**20, 1),
        }


def write_bank(
    path: Path,
    renderer: Any,
    freq_hz: float,
    wave_start_s: float,
    phases: int = 32,
    still: int = 1,
    stop: threading.Event | None = None,
) -> BankInfo:
    """Render ``renderer``'s scene (a :class:`~tankside.pipeline.flume.render.FlumeRenderer` whose surface is a
    :class:`~tankside.pipeline.flume.surfaces.RegularWave`) into the bank file ``path`` (written under a temporary
    name, then renamed): ``still`` frames of still water, ``phases`` instants of one period of the developed wave
    (no front), noise-free 16-bit images of every camera of the scene."""
    from tankside.pipeline.flume.render import FlumeRenderer
    from tankside.pipeline.flume.surfaces import Still

    if not freq_hz > 0:
        raise CameraError(f"wave frequency {freq_hz:g} Hz must be positive")
    if not 1 <= phases <= 4096 or not 0 <= still <= 64:
        raise CameraError(f"phases {phases} must be 1..4096 and still frames {still} 0..64")
    t0 = time.perf_counter()
    optics = replace(renderer.optics, noise_dn=0.0, bit_depth=16)
    calm = FlumeRenderer(scene=renderer.scene, surface=Still(), optics=optics, seed=renderer.seed)
    wave = FlumeRenderer(
        scene=renderer.scene,
        surface=replace(renderer.surface, start_x_mm=None, start_t_s=0.0),
        optics=optics,
        seed=renderer.seed,
    )
    views = len(renderer.scene.cameras)
    w, h = renderer.scene.cameras[0].image_size
    if any(tuple(c.image_size) != (w, h) for c in renderer.scene.cameras):
        raise CameraError("every camera of a bank must have the same image size")
    n = still + phases
    header = struct.pack(
        "<8s6I4d",
        BANK_MAGIC,
        HEADER_BYTES,
        views,
        w,
        h,
        still,
        phases,
        float(freq_hz),
        float(wave_start_s),
        REF_EXPOSURE_US,
        REF_GAIN_DB,
    ).ljust(HEADER_BYTES, b"\0")
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(header)
        f.truncate(HEADER_BYTES + views * n * w * h * 2)
    try:
        mm = np.memmap(tmp, dtype=np.uint16, mode="r+", offset=HEADER_BYTES, shape=(views, n, h, w))
        for j in range(n):
            if stop is not None and stop.is_set():
                raise CameraError("frame bank rendering stopped")
            frame = calm.render(0.0) if j < still else wave.render((j - still) / (phases * freq_hz))
            for v, img in enumerate(frame.images):
                mm[v, j] = np.asarray(img, dtype=np.uint16)
        mm.flush()
        del mm
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    return BankInfo(path, views, w, h, still, phases, float(freq_hz), float(wave_start_s), time.perf_counter() - t0)


def default_bank_path() -> Path:
    base = Path("/dev/shm") if Path("/dev/shm").is_dir() else Path(tempfile.gettempdir())
    return base / f"tankside-gige-{os.getpid()}.bank"


@dataclass(frozen=True)
class GigeSimConfig:
    """Options of the C program: camera serials (1..15 characters, at most 8 cameras), free-run frame rate,
    lost-packet ratio (each GVSP packet dropped with this probability), trigger input port (0: any free one),
    the first loopback address tried, the lost-packet generator's seed."""

    serials: tuple[str, ...]
    fps: float = 25.0
    lost_ratio: float = 0.0
    trigger_port: int = 0
    address_base: str = "127.42.0.10"
    seed: int = 1

    def check(self) -> None:
        if not 1 <= len(self.serials) <= 8 or len(set(self.serials)) != len(self.serials):
            raise CameraError(f"serials {list(self.serials)}: give 1 to 8 distinct serials")
        for s in self.serials:
            if not (1 <= len(s) <= 15 and s.isascii() and s.replace("-", "").replace("_", "").isalnum()):
                raise CameraError(f"serial {s!r} must be 1..15 letters, digits, '-' or '_'")
        if not 0 < self.fps <= 1000:
            raise CameraError(f"frame rate {self.fps:g} Hz is outside 0..1000 Hz")
        if not 0.0 <= self.lost_ratio <= 1.0:
            raise CameraError(f"lost-packet ratio {self.lost_ratio:g} is outside 0..1")

    def argv(self, bank: Path) -> list[str]:
        args = [
            "--bank",
            str(bank),
            "--fps",
            repr(float(self.fps)),
            "--lost-ratio",
            repr(float(self.lost_ratio)),
            "--trigger-port",
            str(int(self.trigger_port)),
            "--address-base",
            self.address_base,
            "--seed",
            str(int(self.seed)),
        ]
        for s in self.serials:
            args += ["--serial", s]
        return args


class GigeSimulator:
    """The C program on ``bank`` (see module docstring).  ``ready``: its ready line (addresses, ``trigger_in``);
    ``device_ids``: Aravis ids of the cameras, once :meth:`wait_discoverable` saw them all."""

    def __init__(self, bank: Path, config: GigeSimConfig, timeout_s: float = 10.0) -> None:
        config.check()
        self.bank, self.config = bank, config
        exe = ensure_built()
        self.proc = subprocess.Popen(
            [str(exe), *config.argv(bank)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            preexec_fn=die_with_parent,
        )
        self._lines: list[dict[str, Any]] = []
        self._cond = threading.Condition()
        self._reader = threading.Thread(target=self._read, args=(self.proc.stdout,), daemon=True)
        self._reader.start()
        self.stderr_tail: list[str] = []
        threading.Thread(target=self._read_err, args=(self.proc.stderr,), daemon=True).start()
        ready = self._wait_line(lambda d: "ready" in d, timeout_s)
        if ready is None:
            self.close()
            raise CameraError(f"GigE camera simulator did not start: {' '.join(self.stderr_tail[-3:]) or 'no output'}")
        self.ready: dict[str, Any] = ready
        self.device_ids = [device_id(s) for s in config.serials]

    @property
    def pid(self) -> int:
        return int(self.proc.pid)

    @property
    def trigger_in(self) -> str:
        """``HOST:PORT`` of the trigger cable input (give it to ``SimOptions(trigger_out=...)``)."""
        return str(self.ready["trigger_in"])

    def _read(self, stream: IO[str] | None) -> None:
        if stream is None:
            return
        for line in stream:
            try:
                d = json.loads(line)
            except ValueError:
                continue
            with self._cond:
                self._lines.append(d)
                self._cond.notify_all()

    def _read_err(self, stream: IO[str] | None) -> None:
        if stream is None:
            return
        for line in stream:
            self.stderr_tail = [*self.stderr_tail[-19:], line.strip()]

    def _wait_line(
        self, pred: Callable[[dict[str, Any]], bool], timeout_s: float, after: int = 0
    ) -> dict[str, Any] | None:
        end = time.monotonic() + timeout_s
        with self._cond:
            while True:
                for d in self._lines[after:]:
                    if pred(d):
                        return d
                left = end - time.monotonic()
                if left <= 0 or self.proc.poll() is not None:
                    return None
                self._cond.wait(min(left, 0.1))

    def wait_discoverable(self, timeout_s: float = 10.0) -> list[str]:
        """Wait until Aravis discovery lists every camera; returns their device ids (:class:`CameraError` naming
        the missing ones after ``timeout_s``)."""
        from .aravis import aravis_devices

        end = time.monotonic() + timeout_s
        missing = list(self.config.serials)
        while True:
            seen = {e.serial for e in aravis_devices()}
            missing = [s for s in self.config.serials if s not in seen]
            if not missing:
                return self.device_ids
            if time.monotonic() > end or self.proc.poll() is not None:
                raise CameraError(
                    f"simulated GigE cameras {missing} not discoverable after {timeout_s:g} s "
                    f"(simulator {'exited' if self.proc.poll() is not None else 'running'})"
                )
            time.sleep(0.2)

    def stats(self, timeout_s: float = 2.0) -> list[dict[str, Any]]:
        """Per camera: frames sent, trigger pulses seen, triggers missed while busy (SIGUSR1 to the program)."""
        if self.proc.poll() is not None:
            return []
        with self._cond:
            n = len(self._lines)
        self.proc.send_signal(signal.SIGUSR1)
        d = self._wait_line(lambda x: "stats" in x, timeout_s, after=n)
        return list(d["stats"]) if d else []

    def wait_cache(self, timeout_s: float = 60.0) -> bool:
        """Wait until every camera's frame cache holds all frames of its current settings (the program forms
        them once the settings settle; until then frames are formed on the spot, ~10 ms at 2048×1536)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            st = self.stats()
            if st and all(c.get("cache_ready", 0) >= c.get("cache_size", 1) for c in st):
                return True
            time.sleep(0.2)
        return False

    def close(self) -> list[dict[str, Any]]:
        """Stop the program; returns its final statistics."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(2)
        self._reader.join(2)
        for stream in (self.proc.stdout, self.proc.stderr):
            if stream is not None:
                with contextlib.suppress(OSError, ValueError):
                    stream.close()
        final: list[dict[str, Any]] = next((d["final"] for d in reversed(self._lines) if "final" in d), [])
        return list(final)
