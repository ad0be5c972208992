"""Wave-probe auto-calibration through the firmware (thesis §2.3.2, §4.2).

The board's stepper drives the probe rail: ``n_up`` moves of ``step_mm`` up, ``n_down`` down,
``n_up2`` up (13, 26, 13 × 4 mm by default), ``move_s`` per move, ``dwell_s`` dwell, and the probe ADC
is sampled at ``sample_hz`` during the dwell before the first move and after each move; the samples
stream back and are returned per point.  ``position_mm`` is the rail position from the start (up +).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from . import protocol as p
from .errors import BoardFault, CommandRefused, DriverError
from .probe_stream import check_probe_channel, probe_channels
from .serial_link import SerialLink

if TYPE_CHECKING:
    from .link_process import ProcessLink


@dataclass(frozen=True)
class CalibrationSettings:
    step_mm: float = 4.0
    n_up: int = 13
    n_down: int = 26
    n_up2: int = 13
    move_s: float = 2.0
    dwell_s: float = 4.0
    sample_hz: int = 50
    rail_steps_per_mm: int = 500  # 4 mm lead, 2000 micro-steps per revolution
    travel_margin_mm: float = 5.0

    @property
    def points(self) -> int:
        return self.n_up + self.n_down + self.n_up2 + 1

    @property
    def duration_s(self) -> float:
        return self.points * self.dwell_s + (self.points - 1) * self.move_s

    def passes(self) -> list[str]:
        """Pass label of every point: 'start', then 'up', 'down', 'up'."""
        return ["start"] + ["up"] * self.n_up + ["down"] * self.n_down + ["up"] * self.n_up2


@dataclass(frozen=True)
class CalPoint:
    index: int
    position_mm: float
    samples: np.ndarray  # ADC counts, (n_samples,)


class ProbeCalibrator:
    """The routine on ``link``'s board; ``channel``: the probe input it samples (CAL_START's channel; 0, the
    routine's own input, is sent as no channel, so any firmware takes it)."""

    def __init__(
        self, link: SerialLink | ProcessLink, settings: CalibrationSettings | None = None, channel: int = 0
    ) -> None:
        self.link, self.settings, self.channel = link, settings or CalibrationSettings(), int(channel)

    def configure(self) -> None:
        s, link = self.settings, self.link
        step_um = round(s.step_mm * 1000)
        excursion = max(s.n_up, abs(s.n_up - s.n_down), abs(s.n_up - s.n_down + s.n_up2)) * s.step_mm
        limit = math.ceil((excursion + s.travel_margin_mm) * s.rail_steps_per_mm)
        for key, value in (
            (p.ConfigKey.STEPS_PER_MM, s.rail_steps_per_mm),
            (p.ConfigKey.CAL_STEP_UM, step_um),
            (p.ConfigKey.CAL_N_UP, s.n_up),
            (p.ConfigKey.CAL_N_DOWN, s.n_down),
            (p.ConfigKey.CAL_N_UP2, s.n_up2),
            (p.ConfigKey.CAL_MOVE_MS, round(s.move_s * 1000)),
            (p.ConfigKey.CAL_DWELL_MS, round(s.dwell_s * 1000)),
            (p.ConfigKey.CAL_SAMPLE_HZ, s.sample_hz),
            (p.ConfigKey.TRAVEL_MIN_STEPS, -limit),
            (p.ConfigKey.TRAVEL_MAX_STEPS, limit),
        ):
            link.set_config(key, value)

    def run(self, on_point: Callable[[CalPoint], None] | None = None, timeout_s: float | None = None) -> list[CalPoint]:
        """Run the routine on the board and return its points (raises BoardFault if it stops)."""
        link, s = self.link, self.settings
        if self.channel:  # a channel the board lacks moves nothing (the error names the board's inputs)
            check_probe_channel(self.channel, probe_channels(link))
        link.request(p.Cmd.STOP)
        self.configure()
        link.request(p.Cmd.ARM)
        while not link.events.empty():
            link.events.get_nowait()
        scale = link.info.time_scale if link.info else 1.0
        wait = timeout_s if timeout_s is not None else s.duration_s / scale + 10.0
        samples: dict[int, list[int]] = {}
        positions: dict[int, float] = {}
        points: list[CalPoint] = []
        link.start_heartbeat()
        try:
            try:
                n = link.request(p.Cmd.CAL_START, bytes([self.channel]) if self.channel else b"")[0]
            except CommandRefused as exc:
                if exc.result != p.Result.BAD_LENGTH:
                    raise
                raise DriverError(
                    f"this board's firmware calibrates probe input 0 only (its CAL_START takes no channel): "
                    f"update it to calibrate channel {self.channel}"
                ) from None
            if n != s.points:
                raise DriverError(f"board plans {n} calibration points, host expects {s.points}")
            while True:
                ev = link.wait_event({p.Evt.CAL_SAMPLES, p.Evt.CAL_DONE, p.Evt.FAULT}, wait)
                if ev.type == p.Evt.FAULT:
                    raise BoardFault(
                        f"probe calibration stopped by the board: {p.Fault(ev.payload[0]).name}", ev.payload[0]
                    )
                if ev.type == p.Evt.CAL_DONE:
                    break
                idx, pos_um, _first, count = struct.unpack_from("<BiHB", ev.payload)
                vals = struct.unpack_from(f"<{count}i", ev.payload, 8)
                if idx not in samples:
                    # a new point: the previous one is complete
                    if samples:
                        last = max(samples)
                        points.append(CalPoint(last, positions[last], np.array(samples[last], float)))
                        if on_point:
                            on_point(points[-1])
                    samples[idx] = []
                    positions[idx] = pos_um / 1000.0
                samples[idx].extend(vals)
        finally:
            link.stop_heartbeat()
        last = max(samples)
        points.append(CalPoint(last, positions[last], np.array(samples[last], float)))
        if on_point:
            on_point(points[-1])
        if len(points) != s.points:
            raise DriverError(f"received {len(points)} calibration points, expected {s.points}")
        return points
