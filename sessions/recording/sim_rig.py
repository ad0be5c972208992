"""Adapters for recording on the simulated rig until the camera drivers land (issue 6).

* :class:`FlumeFrameSource` — a triggered stereo pair that renders the virtual flume directly through
  :class:`tankside.pipeline.flume.render.FlumeRenderer`; frame ``i`` is the flume at ``t = i / fps`` (the
  trigger count is the frame id).  ``cycle=N`` renders N distinct frames once and replays them (storage
  benchmarks).  ``prerender`` caches the run instead so that frame generation never limits the recorder
  (rendering one 2 × 2048×1536 pair takes ≈ 0.18 s here, 18 frame periods at 100 fps): a few still-water
  frames for the pre-roll, then one period of the fully developed regular wave (``fps / freq_hz`` frames,
  at most ``cache_mb`` of them), replayed by phase.  The cached wave has no front — it is on everywhere
  from the end of the pre-roll.  ``prerender=None`` (the default of a recording) caches above 640×480 px.
* :class:`ProcessFrameSource` — runs any source in a child process and fetches frames over a pipe; when the
  child dies mid-run, :meth:`frame` raises :class:`CameraLost` (the "camera that disappears" fault).
* ``SimRigSpec(body="decay" | "regular")`` — the cameras watch sticker markers on a float pitching about a
  hinge (:class:`tankside.pipeline.flume.body.PitchingBody`, chapter 4's WEC tests) instead of the dot grid:
  released from 8° after the pre-roll (free decay) or forced at the wave frequency.
* :class:`SimProbes` — wave probes sampling the same virtual surface (mm) with sensor noise.

Replace with ``tankside.drivers.cameras`` once its sim cameras exist; nothing here is a camera driver.
"""

from __future__ import annotations

import multiprocessing as mp
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.flume.body import PitchingBody
from tankside.pipeline.flume.render import FlumeRenderer, Optics
from tankside.pipeline.flume.scene import CameraSpec, FlumeScene, Projector
from tankside.pipeline.flume.surfaces import RegularWave, Surface
from tankside.pipeline.stereo.camera import StereoRig
from tankside.sessions.errors import RecordingError


class CameraLost(RecordingError):
    """A camera stopped delivering frames (unplugged, process gone, link down)."""


@dataclass(frozen=True)
class SimRigSpec:
    """Geometry of the simulated rig: image size px, projected grid, wave (starts after the pre-roll)."""

    width: int = 320
    height: int = 240
    rows: int = 9
    cols: int = 14
    amplitude_mm: float = 1.5
    freq_hz: float = 2.0
    wave_start_s: float = 0.5  # still water before this (the pre-roll)
    seed: int = 0
    body: str = ""  # "": the water surface's dot grid | "decay" / "regular": markers on a pitching float

    BODY_RAO_DEG_PER_MM = 2.0  # pitch amplitude of the "regular" float per mm of wave amplitude

    def floating_body(self) -> PitchingBody | None:
        """The float the cameras see instead of the dot grid (``body``), released or forced after the pre-roll."""
        if not self.body:
            return None
        if self.body == "decay":
            return PitchingBody(motion="decay", release_s=self.wave_start_s)
        if self.body == "regular":
            return PitchingBody(motion="regular", freq_hz=self.freq_hz, start_s=self.wave_start_s,
                                amplitude_deg=self.BODY_RAO_DEG_PER_MM * self.amplitude_mm)
        raise RecordingError(f"simulated body {self.body!r} must be '', 'decay' or 'regular'")

    def scene(self) -> FlumeScene:
        full = self.rows >= 27
        f = 5000.0 * self.width / 2048 if full else 5500.0 * self.width / 1024
        z = 2000.0 if full else 1950.0
        base = CameraSpec(position_mm=(-150.0, -400.0, z), focal_px=f, image_size=(self.width, self.height))
        cams = [base, replace(base, position_mm=(-150.0, 400.0, z))]
        return FlumeScene(projector=Projector(rows=self.rows, cols=self.cols), cameras=cams)

    def surface(self) -> Surface:
        return RegularWave(amplitude_mm=self.amplitude_mm, freq_hz=self.freq_hz, start_x_mm=-400.0,
                           start_t_s=self.wave_start_s)

    def renderer(self) -> FlumeRenderer:
        if self.body:  # sticker markers: spot σ ≈ 2.5 px on either rig
            optics = Optics(spot_mm=1.0) if self.rows >= 27 else Optics(spot_mm=2.5, blur_px=0.8)
        else:
            optics = Optics() if self.rows >= 27 else Optics(spot_mm=0.9, blur_px=0.8)
        return FlumeRenderer(scene=self.scene(), surface=self.surface(), optics=optics, seed=self.seed)


class FlumeFrameSource:
    """Two simulated triggered cameras on the virtual flume (see module docstring)."""

    STILL_FRAMES = 2  # distinct still-water renders replayed during the pre-roll (sensor noise differs)
    AUTO_PRERENDER_PX = 640 * 480  # prerender=None caches frames larger than this

    def __init__(self, spec: SimRigSpec, fps: float = 100.0, cycle: int = 0, prerender: bool | None = False,
                 cache_mb: float = 512.0) -> None:
        self.spec, self.fps, self.cycle = spec, fps, cycle
        self.prerender = spec.width * spec.height > self.AUTO_PRERENDER_PX if prerender is None else prerender
        self.cache_mb = cache_mb
        self.renderer = spec.renderer()
        self.body = spec.floating_body()
        if self.body is not None:
            self.prerender = False  # a few spots render in milliseconds
        self.names = ["cam0", "cam1"]
        self.width, self.height, self.dtype = spec.width, spec.height, "uint8"
        self._cache: list[list[NDArray[Any]]] = []
        self._still: list[list[NDArray[Any]]] = []
        self._wave: list[list[NDArray[Any]]] = []
        self.cache_info: dict[str, Any] = {}
        self.preset: dict[str, Any] = {}

    @property
    def rig(self) -> StereoRig:
        return self.renderer.scene.rig()

    def apply_preset(self, preset: dict[str, Any]) -> None:
        self.preset = dict(preset)

    def settings(self) -> dict[str, Any]:
        """Camera settings as read back (what the run stores)."""
        return {n: {"width_px": self.width, "height_px": self.height, "pixel_format": "Mono8",
                    "trigger": "hardware", "exposure_us": self.preset.get("exposure_us", 2000.0),
                    "gain_db": self.preset.get("gain_db", 0.0), "simulated": True} for n in self.names}

    def arm(self, fps: float, frames: int) -> None:
        self.fps = fps
        if self.cycle:
            self._cache = [self.renderer.render(i / fps).images for i in range(self.cycle)]
            self.cache_info = {"kind": "cycle", "frames": self.cycle}
        elif self.prerender and not self._wave:
            self._prerender(fps)

    def _prerender(self, fps: float) -> None:
        """Still-water frames and one period of the developed wave (see module docstring)."""
        t0 = time.perf_counter()
        spec = self.spec
        self._still = [self.renderer.render(0.0).images for _ in range(self.STILL_FRAMES)] \
            if spec.wave_start_s > 0 else []
        pair_bytes = 2 * spec.width * spec.height
        period = max(1, round(fps / spec.freq_hz))
        n = max(1, min(period, int(self.cache_mb * 2**20 // pair_bytes) - len(self._still)))
        developed = replace(spec.surface(), start_x_mm=None)
        dev = FlumeRenderer(scene=self.renderer.scene, surface=developed, optics=self.renderer.optics,
                            seed=spec.seed + 1)
        self._wave = [dev.render(spec.wave_start_s + j / (n * spec.freq_hz)).images for j in range(n)]
        self.cache_info = {"kind": "prerendered", "still_frames": len(self._still), "wave_frames": n,
                           "period_frames": period, "render_s": round(time.perf_counter() - t0, 3),
                           "cache_mb": round((len(self._still) + n) * pair_bytes / 2**20, 1)}

    def frame(self, i: int) -> list[NDArray[Any]]:
        if self.body is not None:
            return self.renderer.render_points(self.body.markers(i / self.fps)[None], t=i / self.fps).images
        if self._cache:
            return self._cache[i % len(self._cache)]
        if self._wave:
            t = i / self.fps
            if t < self.spec.wave_start_s:
                return self._still[i % len(self._still)]
            n = len(self._wave)
            return self._wave[round((t - self.spec.wave_start_s) * self.spec.freq_hz * n) % n]
        return self.renderer.render(i / self.fps).images

    def close(self) -> None:
        self._cache, self._still, self._wave = [], [], []


def _serve(conn: Any, spec: SimRigSpec, fps: float, cycle: int, prerender: bool | None) -> None:
    src = FlumeFrameSource(spec, fps, cycle, prerender)
    while True:
        msg = conn.recv()
        if msg is None:
            return
        op, arg = msg
        if op == "arm":
            src.arm(*arg)
            conn.send(True)
        elif op == "frame":
            conn.send([np.ascontiguousarray(a) for a in src.frame(arg)])


class ProcessFrameSource(FlumeFrameSource):
    """:class:`FlumeFrameSource` in a child process (``pid``); a dead child raises :class:`CameraLost`."""

    def __init__(self, spec: SimRigSpec, fps: float = 100.0, cycle: int = 0, prerender: bool | None = False) -> None:
        super().__init__(spec, fps, 0, False)
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, spec, fps, cycle, prerender), daemon=True)
        self._proc.start()
        child.close()

    @property
    def pid(self) -> int:
        return int(self._proc.pid or 0)

    def _call(self, op: str, arg: Any) -> Any:
        try:
            self._conn.send((op, arg))
            return self._conn.recv()
        except (EOFError, OSError, BrokenPipeError):
            raise CameraLost(f"camera process {self.pid} is gone (exit code {self._proc.exitcode}); "
                             "no more frames") from None

    def arm(self, fps: float, frames: int) -> None:
        self.fps = fps
        self._call("arm", (fps, frames))

    def frame(self, i: int) -> list[NDArray[Any]]:
        out: list[NDArray[Any]] = self._call("frame", i)
        return out

    def close(self) -> None:
        try:
            self._conn.send(None)
        except (OSError, BrokenPipeError):
            pass
        self._proc.join(timeout=2)
        if self._proc.is_alive():
            self._proc.kill()
        self._conn.close()


class SimProbes:
    """Wave probes at ``positions_mm`` [(x, y), …] reading the virtual surface η (mm) with noise σ."""

    def __init__(self, surface: Surface, positions_mm: list[tuple[float, float]] | None = None,
                 noise_mm: float = 0.05, seed: int = 1) -> None:
        self.surface = surface
        self.positions = np.asarray(positions_mm or [(-100.0, 0.0), (0.0, 0.0), (100.0, 0.0)], dtype=np.float64)
        self.noise_mm = noise_mm
        self.rng = np.random.default_rng(seed)

    @property
    def names(self) -> list[str]:
        return [f"probe{i}" for i in range(len(self.positions))]

    def sample(self, t: float) -> NDArray[np.float64]:
        eta = np.asarray(self.surface(self.positions[:, 0], self.positions[:, 1], t), dtype=np.float64)
        return eta + self.rng.normal(0.0, self.noise_mm, eta.shape)
