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
* :func:`plan_surface` — the water while the wavemaker plays a plan (its ramps, its duration, still before the
  front and after the tail; still water without a plan): what a recording's cameras and probes see.

Replace with ``tankside.drivers.cameras`` once its sim cameras exist; nothing here is a camera driver.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.flume.body import PitchingBody
from tankside.pipeline.flume.render import FlumeRenderer, Optics
from tankside.pipeline.flume.scene import CameraSpec, FlumeScene, Projector
from tankside.pipeline.flume.surfaces import PlannedWave, RegularWave, SolitaryWave, Still, Surface
from tankside.pipeline.stereo.camera import StereoRig
from tankside.pipeline.wavemaker.plunger_transfer import TransferTable
from tankside.pipeline.waves.dispersion import G_MM_S2
from tankside.sessions.errors import RecordingError

WAVEMAKER_X_MM = -400.0  # the wavemaker's face in the simulated rig's frame (the measured patch is centred on x = 0)
PROBE_POSITIONS_MM = ((-100.0, 0.0), (0.0, 0.0), (100.0, 0.0))  # the simulated wave probes (x, y)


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
    wave: Surface | None = None  # the water (plan_surface: a planned wave, still water); None: the regular wave

    BODY_RAO_DEG_PER_MM = 2.0  # pitch amplitude of the "regular" float per mm of wave amplitude

    def floating_body(self) -> PitchingBody | None:
        """The float the cameras see instead of the dot grid (``body``), released or forced after the pre-roll."""
        if not self.body:
            return None
        if self.body == "decay":
            return PitchingBody(motion="decay", release_s=self.wave_start_s)
        if self.body == "regular":
            return PitchingBody(
                motion="regular",
                freq_hz=self.freq_hz,
                start_s=self.wave_start_s,
                amplitude_deg=self.BODY_RAO_DEG_PER_MM * self.amplitude_mm,
            )
        raise RecordingError(f"simulated body {self.body!r} must be '', 'decay' or 'regular'")

    def scene(self) -> FlumeScene:
        full = self.rows >= 27
        f = 5000.0 * self.width / 2048 if full else 5500.0 * self.width / 1024
        z = 2000.0 if full else 1950.0
        base = CameraSpec(position_mm=(-150.0, -400.0, z), focal_px=f, image_size=(self.width, self.height))
        cams = [base, replace(base, position_mm=(-150.0, 400.0, z))]
        return FlumeScene(projector=Projector(rows=self.rows, cols=self.cols), cameras=cams)

    def surface(self) -> Surface:
        if self.wave is not None:
            return self.wave
        return RegularWave(
            amplitude_mm=self.amplitude_mm, freq_hz=self.freq_hz, start_x_mm=WAVEMAKER_X_MM, start_t_s=self.wave_start_s
        )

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

    def __init__(
        self,
        spec: SimRigSpec,
        fps: float = 100.0,
        cycle: int = 0,
        prerender: bool | None = False,
        cache_mb: float = 512.0,
    ) -> None:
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
        self._wave_t0 = spec.wave_start_s  # the time of the cached wave's first frame
        self._view_x = np.zeros(1)  # x mm across the cameras' view (a planned wave's front is judged there)
        self.cache_info: dict[str, Any] = {}
        self.preset: dict[str, Any] = {}

    @property
    def rig(self) -> StereoRig:
        return self.renderer.scene.rig()

    def apply_preset(self, preset: dict[str, Any]) -> None:
        self.preset = dict(preset)

    def settings(self) -> dict[str, Any]:
        """Camera settings as read back (what the run stores)."""
        return {
            n: {
                "width_px": self.width,
                "height_px": self.height,
                "pixel_format": "Mono8",
                "trigger": "hardware",
                "exposure_us": self.preset.get("exposure_us", 2000.0),
                "gain_db": self.preset.get("gain_db", 0.0),
                "simulated": True,
            }
            for n in self.names
        }

    def arm(self, fps: float, frames: int) -> None:
        self.fps = fps
        if self.cycle:
            self._cache = [self.renderer.render(i / fps).images for i in range(self.cycle)]
            self.cache_info = {"kind": "cycle", "frames": self.cycle}
        elif self.prerender and not (self._wave or self._still):
            self._prerender(fps)

    def _prerender(self, fps: float) -> None:
        """Still-water frames and one period of the developed wave (see module docstring).  A planned wave
        (:class:`PlannedWave`) replays them where it is still or fully developed over the whole view and
        renders its fronts and ramps frame by frame; still water caches still frames only."""
        t0 = time.perf_counter()
        spec, surface = self.spec, self.spec.surface()
        planned = isinstance(surface, PlannedWave)
        if isinstance(surface, Still) or planned:
            xyz = self.renderer.scene.intersect(Still(), 0.0)
            self._view_x = np.linspace(np.nanmin(xyz[..., 0]), np.nanmax(xyz[..., 0]), 9)
        still = spec.wave_start_s > 0 or planned or isinstance(surface, Still)
        self._still = [self.renderer.render(0.0).images for _ in range(self.STILL_FRAMES)] if still else []
        if type(surface) not in (RegularWave, PlannedWave):
            self._wave = []
            self.cache_info = {
                "kind": "prerendered",
                "still_frames": len(self._still),
                "wave_frames": 0,
                "render_s": round(time.perf_counter() - t0, 3),
            }
            return
        pair_bytes = 2 * spec.width * spec.height
        period = max(1, round(fps / surface.freq_hz))
        n = max(1, min(period, int(self.cache_mb * 2**20 // pair_bytes) - len(self._still)))
        self._wave_t0 = surface.start_t_s if planned else spec.wave_start_s
        developed = RegularWave(
            amplitude_mm=surface.amplitude_mm,
            freq_hz=surface.freq_hz,
            depth_mm=surface.depth_mm,
            direction_deg=surface.direction_deg,
            phase_rad=surface.phase_rad,
        )
        if planned:  # the same phase as the planned wave's k (x − x0) − ω (t − t0) + φ
            assert isinstance(surface, PlannedWave)
            x0 = surface.start_x_mm or 0.0
            developed.phase_rad += -surface.k * x0 + 2 * np.pi * surface.freq_hz * surface.start_t_s
        dev = FlumeRenderer(
            scene=self.renderer.scene, surface=developed, optics=self.renderer.optics, seed=spec.seed + 1
        )
        self._wave = [dev.render(self._wave_t0 + j / (n * surface.freq_hz)).images for j in range(n)]
        self.cache_info = {
            "kind": "prerendered",
            "still_frames": len(self._still),
            "wave_frames": n,
            "period_frames": period,
            "render_s": round(time.perf_counter() - t0, 3),
            "cache_mb": round((len(self._still) + n) * pair_bytes / 2**20, 1),
        }

    def _cached(self, t: float) -> str:
        """What the prerendered frames can show at time t: ``still``, ``wave`` (developed) or ``""`` (render)."""
        surface = self.spec.surface()
        if isinstance(surface, Still):
            return "still"
        if isinstance(surface, PlannedWave):
            e = surface.envelope(self._view_x, t)
            return "still" if e.max() <= 1e-9 else "wave" if e.min() >= 1 - 1e-9 and self._wave else ""
        if not self._wave:
            return ""
        return "still" if t < self.spec.wave_start_s else "wave"

    def frame(self, i: int) -> list[NDArray[Any]]:
        t = i / self.fps
        if self.body is not None:
            return self.renderer.render_points(self.body.markers(t)[None], t=t).images
        if self._cache:
            return self._cache[i % len(self._cache)]
        if self._still or self._wave:
            what = self._cached(t)
            if what == "still" and self._still:
                return self._still[i % len(self._still)]
            if what == "wave":
                n = len(self._wave)
                return self._wave[round((t - self._wave_t0) * self.spec.surface().freq_hz * n) % n]
        return self.renderer.render(t).images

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
            raise CameraLost(
                f"camera process {self.pid} is gone (exit code {self._proc.exitcode}); no more frames"
            ) from None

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

    def __init__(
        self,
        surface: Surface,
        positions_mm: list[tuple[float, float]] | None = None,
        noise_mm: float = 0.05,
        seed: int = 1,
    ) -> None:
        self.surface = surface
        self.positions = np.asarray(positions_mm or PROBE_POSITIONS_MM, dtype=np.float64)
        self.noise_mm = noise_mm
        self.rng = np.random.default_rng(seed)

    @property
    def names(self) -> list[str]:
        return [f"probe{i}" for i in range(len(self.positions))]

    def sample(self, t: float) -> NDArray[np.float64]:
        eta = np.asarray(self.surface(self.positions[:, 0], self.positions[:, 1], t), dtype=np.float64)
        return eta + self.rng.normal(0.0, self.noise_mm, eta.shape)


def plan_surface(
    header: dict[str, Any] | None, start_t_s: float, depth_mm: float = 50.0, wavemaker_x_mm: float = WAVEMAKER_X_MM
) -> Surface:
    """The water of the virtual flume while the wavemaker plays the plan with this PLAN.csv ``header``,
    its motion starting at ``start_t_s`` (the end of the pre-roll): still water when there is no plan.

    * regular / Stokes: :class:`PlannedWave` at the plan's frequency, amplitude = the wave height asked for / 2,
      else the plunger amplitude × H/S (the plan's own ratio, else the default transfer table — what the
      Wavemaker page predicts), ramps of ``ramp_cycles`` periods, ``cycles + 2 ramp_cycles`` periods long;
    * JONSWAP: a narrow-band stand-in, a :class:`PlannedWave` at 1 / Tp with the sea's energy
      (a = Hm0 / 2√2) and its tapers and duration;
    * solitary: the :class:`SolitaryWave` of the plan's height, crest at the wavemaker half-way through the
      motion;
    * a custom CSV series: still water (its wave is not modelled; the run journal says so).
    """
    if not header:
        return Still()
    raw = header.get("parameters", "{}")
    try:
        params = json.loads(raw) if isinstance(raw, str) else dict(raw)
    except ValueError:
        params = {}
    kind = str(header.get("waveform", ""))
    motion_s = int(header.get("duration_us", 0) or 0) / 1e6
    if kind in ("regular", "stokes5") and params.get("freq_hz"):
        f = float(params["freq_hz"])
        cycles, ramp_cycles = float(params.get("cycles", 0) or 0), float(params.get("ramp_cycles", 0) or 0)
        duration = (cycles + 2 * ramp_cycles) / f if cycles else motion_s
        if params.get("wave_height_mm"):
            a = float(params["wave_height_mm"]) / 2
        else:
            ratio = float(params.get("height_per_stroke") or TransferTable().ratio(f, depth_mm))
            a = float(params.get("amp_mm", 0.0)) * ratio
        return PlannedWave(
            amplitude_mm=a,
            freq_hz=f,
            depth_mm=depth_mm,
            start_x_mm=wavemaker_x_mm,
            start_t_s=start_t_s,
            ramp_s=min(ramp_cycles / f, duration / 2),
            duration_s=duration,
        )
    if kind == "jonswap" and params.get("tp_s") and params.get("hs_mm"):
        duration = float(params.get("duration_s") or motion_s)
        return PlannedWave(
            amplitude_mm=float(params["hs_mm"]) / (2 * np.sqrt(2)),
            freq_hz=1 / float(params["tp_s"]),
            depth_mm=depth_mm,
            start_x_mm=wavemaker_x_mm,
            start_t_s=start_t_s,
            ramp_s=min(float(params.get("ramp_s", 0.0)), duration / 2),
            duration_s=duration,
        )
    if kind == "solitary" and params.get("wave_height_mm"):
        h = float(params["wave_height_mm"])
        c = float(np.sqrt(G_MM_S2 * (depth_mm + h)))
        return SolitaryWave(height_mm=h, depth_mm=depth_mm, x0_mm=wavemaker_x_mm - c * (start_t_s + motion_s / 2))
    return Still()
