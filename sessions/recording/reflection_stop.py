"""Stop a recording at the reflection-free time (``tankside record --duration reflection``).

The wave front leaves the wavemaker when the motor starts, ``preroll_s`` after the trigger's first frame; it
reflects at the end wall and comes back.  :func:`tankside.pipeline.waves.reflection.reflection_times` (thesis
§2.3.3) gives the time ``t_ref`` at which the reflection first reaches the downstream edge of the region of
interest; the run stops there, so every frame is free of reflection.  Inputs come from the session:

* ``rig_config["flume_length_mm"]`` — wavemaker to reflecting wall, mm (X from the wavemaker);
* ``rig_config["roi_x_mm"]`` — ``[x0, x1]`` mm, the measured region along the flume;
* ``water_depth_mm`` — still-water depth, mm.

The celerity is the linear group celerity of the plan's frequency (``parameters.freq_hz`` of a regular wave);
a plan without one (irregular, focused …) uses the shallow-water celerity √(g h), the fastest linear wave at
that depth, so the stop is never late.  Duration, s = ``preroll_s + (2 L − x1) / c`` on the trigger's clock.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from typing import Any

from tankside.pipeline.errors import PipelineError
from tankside.pipeline.waves.reflection import reflection_times
from tankside.sessions.errors import RecordingError


@dataclass(frozen=True)
class ReflectionStop:
    duration_s: float  # from the first trigger pulse to the reflection reaching the ROI
    t_ref_s: float  # the same time (motor start at preroll_s)
    window_s: tuple[float, float]  # reflection-free window for the whole ROI (incident wave settled → t_ref)
    celerity_mm_s: float
    celerity: str  # group | shallow
    freq_hz: float | None
    flume_length_mm: float
    roi_x_mm: tuple[float, float]
    depth_mm: float

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def session_flume(rig_config: dict[str, Any], depth_mm: float | None) -> tuple[float, tuple[float, float], float]:
    """(flume length mm, (x0, x1) mm, depth mm) of a session; a clear error names what is missing."""
    missing = []
    length = rig_config.get("flume_length_mm")
    roi = rig_config.get("roi_x_mm")
    if length is None:
        missing.append("flume length (--flume-length MM)")
    if roi is None or len(roi) != 2:
        missing.append("region of interest along the flume (--roi X0:X1 mm)")
    if depth_mm is None:
        missing.append("water depth (--depth MM)")
    if missing or length is None or roi is None or depth_mm is None:
        raise RecordingError("stopping at the reflection-free time needs the session's " + ", ".join(missing))
    return float(length), (float(roi[0]), float(roi[1])), float(depth_mm)


def plan_frequency(header: dict[str, Any]) -> float | None:
    """The regular wave frequency (Hz) of a PLAN.csv header, or None."""
    params = header.get("parameters", "{}")
    try:
        params = json.loads(params) if isinstance(params, str) else dict(params)
    except ValueError:
        return None
    f = params.get("freq_hz")
    return float(f) if f else None


def reflection_stop(
    rig_config: dict[str, Any],
    depth_mm: float | None,
    plan_header: dict[str, Any] | None,
    preroll_s: float,
    settle_periods: float = 1.0,
) -> ReflectionStop:
    """The stop time of a run on this session's flume (see module docstring)."""
    if plan_header is None:
        raise RecordingError(
            "stopping at the reflection-free time needs a wavemaker plan (--plan): the motor "
            "start is when the wave front leaves the wavemaker"
        )
    length, (x0, x1), depth = session_flume(rig_config, depth_mm)
    freq = plan_frequency(plan_header)
    try:
        rt = reflection_times(
            length,
            x0,
            x1,
            depth,
            freq or 1.0,
            t_start_s=preroll_s,
            settle_periods=settle_periods if freq else 0.0,
            celerity="group" if freq else "shallow",
        )
    except PipelineError as exc:
        raise RecordingError(f"reflection-free time: {exc}") from None
    w0, w1 = rt.window_s
    if w1 <= w0:
        raise RecordingError(
            f"no reflection-free time on this flume: the reflection reaches the region {x0:g}..{x1:g} mm at "
            f"{w1:.3g} s, before the incident wave has settled over it at {w0:.3g} s (flume length {length:g} mm, "
            f"depth {depth:g} mm, {freq or 'shallow-water'} Hz)"
        )
    return ReflectionStop(
        duration_s=rt.t_ref_s,
        t_ref_s=rt.t_ref_s,
        window_s=(w0, w1),
        celerity_mm_s=rt.celerity_mm_s,
        celerity="group" if freq else "shallow",
        freq_hz=freq,
        flume_length_mm=length,
        roi_x_mm=(x0, x1),
        depth_mm=depth,
    )
