"""The recording's camera source on the rig's camera drivers (the station and ``tankside record``).

Record through the camera drivers (``tankside.drivers.cameras``): two cameras on one trigger, paired frames.

:class:`DriverPairSource` gives the :class:`~.recording.Recorder` the same ``arm`` / ``frame(i)`` / ``settings``
interface as :class:`~.sim_rig.FlumeFrameSource`, on top of any two driver cameras sharing a
:class:`~tankside.drivers.cameras.trigger.SoftwareTrigger`: ``arm`` applies each camera's preset (exposure,
gain, pixel format, focus: :mod:`.presets`), puts
both cameras in trigger mode and starts them; ``frame(i)`` fires trigger pulse ``i + 1`` on the recorder's tick
and pairs the two cameras' frames by trigger count (:class:`~tankside.drivers.cameras.pairing.FramePairer`).
A camera that delivers nothing for ``timeout_s`` raises :class:`~.sim_rig.CameraLost`.
:func:`sim_driver_source` builds it on the driver's simulated cameras over the same virtual flume.

:class:`TriggeredCameraSource` records through the rig's GenICam cameras (``driver = "aravis"``), hardware-triggered
by the board: ``arm`` writes the presets and trigger mode (``[[cameras]] trigger_source``), ``preview`` grabs one
free-running frame per camera (sizes, compression), ``start_trigger(t0)`` starts acquisition and then the board's
pulse train on the recorder's tick (``frames`` pulses; a wavemaker readied for the run keeps its queue), and
``frame(i)`` returns the pair of trigger ``i + 1`` (:class:`~tankside.drivers.cameras.triggered.TriggeredPair`), or
``None`` with ``last_missing`` naming the camera that lost it (incomplete: lost packets; dropped: never came).
A camera silent for ``NEXT_FRAME_S`` raises :class:`~.sim_rig.CameraLost`.
:meth:`~TriggeredCameraSource.trigger_one_board_s` gives trigger 1's board time from the first good pair (its frames'
time stamp: the edge's board time on the trigger cable), for the run's probes to share the frames' clock
(:mod:`tankside.sessions.recording.board_probes`).
:func:`genicam_source` builds it
for :class:`~tankside.sessions.recording.runner.RunDevices`: on the station's own cameras (lent by its previews)
or, for the CLI, on cameras it opens.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable
from typing import Any

from numpy.typing import NDArray
from tankside.pipeline.stereo.camera import StereoRig
from tankside.sessions.archive.presets import camera_preset
from tankside.sessions.recording.sim_rig import CameraLost, SimRigSpec

from ..drivers import protocol as p
from ..drivers.cameras.pairing import FramePairer
from ..drivers.cameras.trigger import start_board_train
from ..drivers.cameras.triggered import CameraStopped, TriggeredPair
from ..drivers.errors import DriverError
from ..sessions.errors import RecordingError


class DriverPairSource:
    def __init__(self, cameras: list[Any], trigger: Any, rig: StereoRig, timeout_s: float = 1.0) -> None:
        self.cameras, self.trigger, self.rig, self.timeout_s = cameras, trigger, rig, timeout_s
        self.names = [c.name for c in cameras]
        self.pairer = FramePairer(self.names)
        self.preset: dict[str, Any] = {}
        self._fired = 0
        self._ready: dict[int, list[NDArray[Any]]] = {}

    def apply_preset(self, preset: dict[str, Any]) -> None:
        """Keep the session's presets; :meth:`arm` writes them to the cameras before the run (the run's own
        frame rate replaces the preset's: in trigger mode the trigger sets the pace)."""
        self.preset = {
            c.name: {k: v for k, v in camera_preset(preset, c.name).items() if k != "frame_rate_hz"}
            for c in self.cameras
        }

    def settings(self) -> dict[str, Any]:
        return {
            c.name: {
                **c.settings().as_dict(),
                "trigger": "hardware" if c.settings().trigger_mode == "on" else "free-run",
                "simulated": c.simulated,
            }
            for c in self.cameras
        }

    def arm(self, fps: float, frames: int) -> None:
        """Apply the preset (checked against each camera's bounds first: a refused value commands nothing)."""
        for c in self.cameras:
            try:
                c.configure(trigger_mode="on", frame_rate_hz=fps, **self.preset.get(c.name, {}))
            except DriverError as exc:
                raise RecordingError(f"camera preset refused: {exc}") from None
        for c in self.cameras:
            c.start()

    def frame(self, i: int) -> list[NDArray[Any]]:
        while self._fired < i + 1:
            self.trigger.fire()
            self._fired += 1
        while i not in self._ready:
            for c in self.cameras:
                if i in self._ready:
                    break
                f = c.grab(timeout_s=self.timeout_s)
                if f is None:
                    raise CameraLost(
                        f"camera {c.name} delivered no frame for trigger {i + 1} within "
                        f"{self.timeout_s} s ({c.health().get('state')})"
                    )
                pair = self.pairer.add(f)
                if pair is not None:
                    self._ready[int(pair[0].trigger_count or 0) - 1] = [p.image for p in pair]
        for k in [k for k in self._ready if k < i]:
            del self._ready[k]
        return self._ready.pop(i)

    def close(self) -> None:
        for c in self.cameras:
            c.stop_acquisition()
            c.close()
        self.trigger.close()


def sim_driver_source(spec: SimRigSpec, seed: int = 0) -> DriverPairSource:
    """The driver's simulated camera pair on ``spec``'s flume: a periodic regular wave (the driver's cameras render
    one period by phase: no pre-roll front, no ramps), the plan's frequency and amplitude (``spec.wave``), flat for
    a run without a plan."""
    from ..drivers.cameras.flume_source import FlumeSource
    from ..drivers.cameras.sim import sim_pair
    from ..drivers.cameras.trigger import SoftwareTrigger
    from ..pipeline.flume.surfaces import RegularWave

    wave = spec.wave
    if isinstance(wave, RegularWave):  # the planned wave, developed
        surface = RegularWave(amplitude_mm=wave.amplitude_mm, freq_hz=wave.freq_hz, depth_mm=wave.depth_mm)
    elif wave is not None:  # still water (no plan)
        surface = RegularWave(amplitude_mm=0.0, freq_hz=spec.freq_hz)
    else:
        surface = RegularWave(amplitude_mm=spec.amplitude_mm, freq_hz=spec.freq_hz)
    source = FlumeSource(scene=spec.scene(), surface=surface, seed=seed)
    trig = SoftwareTrigger(rate_hz=None)
    return DriverPairSource(sim_pair(source=source, trigger=trig, seed=seed), trig, spec.scene().rig())


class TriggeredCameraSource:
    """The recording's source on the rig's GenICam cameras, hardware-triggered by the board (see module docstring).

    ``cameras``: two opened driver cameras (:class:`~tankside.drivers.cameras.aravis.AravisCamera`), in calibration
    order; ``link``: the board's link (the station's one); ``trigger_sources``: the trigger line of each camera
    (``[[cameras]] trigger_source``); ``rig``: the calibration.  ``owned``: close the cameras at the end (the CLI
    opened them; the station's stay open for its previews)."""

    FIRST_FRAME_S = 3.0  # the first pair: the cameras' first frame after AcquisitionStart, the train's start
    NEXT_FRAME_S = 2.0  # a camera silent this long after that has stopped delivering
    PREVIEW_S = 5.0  # a good free-running frame before the run (a lossy link may lose many)

    def __init__(
        self,
        cameras: list[Any],
        link: Any,
        rig: StereoRig,
        trigger_sources: dict[str, str],
        pulse_width_us: int = 1000,
        owned: bool = True,
        on_close: Any = None,
    ) -> None:
        if len(cameras) != 2:
            raise RecordingError(f"a stereo recording needs two cameras, got {len(cameras)}")
        self.cameras, self.link, self.rig = cameras, link, rig
        self.trigger_sources, self.pulse_width_us, self.owned, self.on_close = (
            trigger_sources,
            pulse_width_us,
            owned,
            on_close,
        )
        self.names = [c.name for c in cameras]
        self.preset: dict[str, dict[str, Any]] = {}
        self.fps = 0.0
        self.frames = 0
        self.pair: TriggeredPair | None = None
        self.train_hz = 0.0
        self.last_missing: dict[str, str] = {}
        self.last_board_s: float | None = None  # board time of the last pair's trigger (its frames' timestamp)
        self.first_board_s: float | None = None  # trigger 1's board time (from the first good pair)
        self.first_from = 0  # the trigger whose pair gave it
        self.first_why = ""  # why it will not come (the trigger refused, a camera lost, closed)
        self.cache_info: dict[str, Any] = {"kind": "hardware-trigger"}
        self._train = False
        self._first = threading.Event()  # set once ``first_board_s`` is known or will not be

    def apply_preset(self, preset: dict[str, Any]) -> None:
        """Keep the session's presets (exposure, gain, pixel format) for :meth:`arm`; a focus ring the lens cannot
        drive and the preset's frame rate (the trigger sets the pace) are left out."""
        out: dict[str, dict[str, Any]] = {}
        for c in self.cameras:
            bounds = c.describe().bounds
            out[c.name] = {
                k: v
                for k, v in camera_preset(preset, c.name).items()
                if k != "frame_rate_hz" and (k != "focus_mm" or "focus_mm" in bounds)
            }
        self.preset = out

    def settings(self) -> dict[str, Any]:
        return {
            c.name: {
                **c.settings().as_dict(),
                "trigger": "hardware",
                "model": c.describe().model,
                "serial": c.describe().serial,
                "simulated": c.simulated,
            }
            for c in self.cameras
        }

    def arm(self, fps: float, frames: int) -> None:
        """Presets and trigger mode on both cameras (checked against each camera's bounds first: a refused value
        commands nothing); the exposure must fit the trigger period."""
        self.fps, self.frames = float(fps), int(frames)
        for c in self.cameras:
            want = {
                **self.preset.get(c.name, {}),
                "trigger_mode": "on",
                "trigger_source": self.trigger_sources.get(c.name, "Line0"),
            }
            exposure = float(want.get("exposure_us", c.settings().exposure_us))
            if exposure >= 1e6 / fps:
                raise RecordingError(
                    f"camera {c.name}: exposure {exposure:g} µs does not fit the trigger period "
                    f"{1e6 / fps:g} µs at {fps:g} Hz"
                )
            try:
                c.stop_acquisition()
                c.configure(**want)
            except DriverError as exc:
                raise RecordingError(f"camera {c.name}: settings refused: {exc}") from None
        self.pair = TriggeredPair(self.cameras)

    def preview(self) -> list[NDArray[Any]]:
        """One free-running frame per camera (size, dtype, compression estimate) before the run, trigger mode
        restored after."""
        out = []
        for c in self.cameras:
            armed = c.settings()
            try:
                c.configure(trigger_mode="off")
                c.start()
                f = c.grab(self.PREVIEW_S)
            except DriverError as exc:
                raise CameraLost(f"camera {c.name}: no preview frame: {exc}") from None
            finally:
                c.stop_acquisition()
                c.configure(trigger_mode=armed.trigger_mode, trigger_source=armed.trigger_source)
            if f is None:
                raise CameraLost(
                    f"camera {c.name} delivered no good frame within {self.PREVIEW_S:g} s ({c.statistics().as_dict()})"
                )
            out.append(f.image)
        return out

    def start_trigger(self, at: float) -> None:
        """Start acquisition now (trigger mode: nothing comes yet), then the board's pulse train on ``at``
        (``time.monotonic()``): ``frames`` pulses at the run's rate; a wavemaker readied for the run keeps its
        queue (no STOP)."""
        assert self.pair is not None, "arm() first"
        self.pair.start()
        delay = at - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        try:
            self.train_hz = start_board_train(
                self.link, self.fps, width_us=self.pulse_width_us, max_pulses=self.frames, stop_first=False
            )
        except DriverError as exc:
            self._give_up_first(f"the board's trigger was refused: {exc}")
            raise RecordingError(f"board trigger at {self.fps:g} Hz refused: {exc}") from None
        self._train = True

    def frame(self, i: int) -> list[NDArray[Any]] | None:
        """The pair of trigger ``i + 1``, or ``None`` when a camera lost it (:attr:`last_missing` says which and
        how); :class:`CameraLost` when a camera stopped delivering."""
        assert self.pair is not None, "arm() first"
        try:
            o = self.pair.get(i + 1, self.FIRST_FRAME_S if i == 0 else self.NEXT_FRAME_S, last=i == self.frames - 1)
        except CameraStopped as exc:
            self._give_up_first(f"a camera stopped before trigger {i + 1}'s pair: {exc}")
            raise CameraLost(str(exc)) from None
        if o.frames is None:
            self.last_missing = o.missing
            return None
        self.last_board_s = o.frames[0].timestamp_s
        if self.first_board_s is None and self.train_hz > 0:  # frame i's trigger is i periods after trigger 1
            self.first_board_s = self.last_board_s - i / self.train_hz
            self.first_from = i + 1
            self._first.set()
        return [f.image for f in o.frames]

    def trigger_one_board_s(self, timeout_s: float) -> tuple[float | None, str]:
        """Trigger 1's board time (s), from the first good pair's time stamp (the trigger edge's board time; frame
        ``i`` is at it + ``i`` / :attr:`train_hz`), waiting up to ``timeout_s`` for that pair; ``(None, why)`` when
        it has not come (or will not: the trigger refused, a camera lost, the source closed).  On real GenICam
        cameras the stamp is the camera's own clock unless they are synchronised to the board: the caller checks
        it against the board's clock."""
        if not self._first.wait(max(0.0, timeout_s)):
            return None, f"no good pair within {timeout_s:.2f} s"
        return self.first_board_s, self.first_why

    def _give_up_first(self, why: str) -> None:
        if not self._first.is_set():
            self.first_why = why
            self._first.set()

    def stats(self) -> dict[str, Any]:
        """Per camera: delivered, incomplete, dropped (the driver), pairs lost by reason, the newest trigger seen."""
        return self.pair.stats() if self.pair is not None else {}

    def close(self) -> None:
        self._give_up_first("the cameras were closed before a good pair came")
        if self._train:  # a train cut short (an aborted run) still pulses: STOP (the recorder has halted the
            with contextlib.suppress(DriverError):  # wavemaker already); a finished one stopped itself
                if int(self.link.status().trigger_pulses) < self.frames:
                    self.link.request(p.Cmd.STOP)
            self._train = False
        if self.pair is not None:
            self.pair.stop()
        for c in self.cameras:  # a camera that vanished must not turn the run's end into an error
            with contextlib.suppress(Exception):
                c.stop_acquisition()
                c.configure(trigger_mode="off")
            if self.owned:
                with contextlib.suppress(Exception):
                    c.close()
        if self.on_close is not None:
            self.on_close()


def genicam_cameras(cfg: Any) -> list[Any]:
    """Open the rig file's first two cameras (``driver = "aravis"``) for a recording (:class:`CameraLost` naming the
    one that cannot be opened; both closed then)."""
    from ..drivers.cameras.aravis import AravisCamera

    cams: list[Any] = []
    try:
        for c in cfg.cameras[:2]:
            cams.append(AravisCamera(c.name, c.device_id, packet_size=c.packet_size))
    except DriverError as exc:
        for cam in cams:
            cam.close()
        raise CameraLost(str(exc)) from None
    return cams


def genicam_rig(cfg: Any) -> StereoRig:
    """The rig file's stereo calibration (``calibration = FILE``): required to reconstruct real cameras."""
    from tankside.pipeline.calibration.formats import read_calibration

    if not cfg.calibration:
        raise RecordingError(
            "recording through GenICam cameras needs the stereo calibration: set calibration = "
            "FILE in the rig TOML (`tankside sim gige` writes one for its cameras)"
        )
    try:
        return read_calibration(cfg.calibration)
    except Exception as exc:  # a bad file, named
        raise RecordingError(f"calibration {cfg.calibration}: {exc}") from None


def genicam_source(cfg: Any, board: Any, live: Any = None) -> Callable[[SimRigSpec], TriggeredCameraSource]:
    """The camera source factory for :class:`~tankside.sessions.recording.runner.RunDevices`: the rig's GenICam
    cameras on ``board``'s trigger line.  ``live`` (the station's :class:`~.live.cameras.LiveCameras`) lends its
    cameras (previews pause, resume at the end); without it the cameras are opened here and closed after."""

    def make(_spec: SimRigSpec) -> TriggeredCameraSource:
        rig = genicam_rig(cfg)
        sources = {c.name: c.trigger_source for c in cfg.cameras[:2]}
        try:
            board.open()
        except DriverError as exc:
            raise RecordingError(f"the board carries the camera trigger: {exc}") from None
        if live is not None:
            try:
                cams = live.lend()[:2]
            except DriverError as exc:
                live.give_back()
                raise CameraLost(str(exc)) from None
            if len(cams) < 2:
                live.give_back()
                raise CameraLost(f"the station has {len(cams)} camera(s) open: {live.errors or 'see Setup'}")
            return TriggeredCameraSource(cams, board.link, rig, sources, owned=False, on_close=live.give_back)
        return TriggeredCameraSource(genicam_cameras(cfg), board.link, rig, sources, owned=True)

    return make
