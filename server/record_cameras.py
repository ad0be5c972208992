"""The recording's camera source on the rig's camera drivers (the station and ``tankside record --cameras drivers``).

Record through the camera drivers (``tankside.drivers.cameras``): two cameras on one trigger, paired frames.

:class:`DriverPairSource` gives the :class:`~.recording.Recorder` the same ``arm`` / ``frame(i)`` / ``settings``
interface as :class:`~.sim_rig.FlumeFrameSource`, on top of any two driver cameras sharing a
:class:`~tankside.drivers.cameras.trigger.SoftwareTrigger`: ``arm`` applies each camera's preset (exposure,
gain, pixel format, focus: :mod:`.presets`), puts
both cameras in trigger mode and starts them; ``frame(i)`` fires trigger pulse ``i + 1`` on the recorder's tick
and pairs the two cameras' frames by trigger count (:class:`~tankside.drivers.cameras.pairing.FramePairer`).
A camera that delivers nothing for ``timeout_s`` raises :class:`~.sim_rig.CameraLost`.
:func:`sim_driver_source` builds it on the driver's simulated cameras over the same virtual flume.
"""

from __future__ import annotations

from typing import Any

from numpy.typing import NDArray
from tankside.pipeline.stereo.camera import StereoRig
from tankside.sessions.archive.presets import camera_preset
from tankside.sessions.recording.sim_rig import CameraLost, SimRigSpec

from ..drivers.cameras.pairing import FramePairer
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
        self.preset = {c.name: {k: v for k, v in camera_preset(preset, c.name).items() if k != "frame_rate_hz"}
                       for c in self.cameras}

    def settings(self) -> dict[str, Any]:
        return {c.name: {**c.settings().as_dict(), "trigger": "hardware" if c.settings().trigger_mode == "on"
                         else "free-run", "simulated": c.simulated} for c in self.cameras}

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
                    raise CameraLost(f"camera {c.name} delivered no frame for trigger {i + 1} within "
                                     f"{self.timeout_s} s ({c.health().get('state')})")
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
