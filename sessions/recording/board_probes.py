"""The wave probes of a recording as the board samples them (issue 13 item 4): a probe source for the recorder.

A probe source is what :class:`~.sequence.Recorder` takes as ``probes`` when it has ``start``/``read``/``stop``:

* ``start(t0, duration_s, rate_hz) -> dict`` — begin before frame 0 (``t0``: the run's ``time.monotonic()``
  tick of frame 0); returns what the run stores about its probes (journal event ``probe_source``, run.json
  ``probes``): ``source`` (``board`` or ``host``), why not the board, the calibration used, the rate;
* ``read(timeout_s) -> list[dict]`` — the journal records of the samples that came (``{"k": "probe", "t": [...],
  "mm": [[...]], "names": [...]}``, t in run seconds, 0 ≤ t < duration), waiting up to ``timeout_s``; ``done``
  once every sample of the run has come;
* ``stop() -> list[dict]`` — the board stops streaming; the last records; ``summary()`` the counts.

:class:`BoardProbes` streams them from the board (:class:`tankside.drivers.probe_stream.ProbeStreamer`, handed in
by the station: ``sessions`` builds no device).  Times (``time_base`` in what ``start`` returns):

* a **board-triggered** run (GenICam cameras on the board's trigger line, :meth:`BoardProbes.follow_trigger`):
  ``t = (board µs − trigger 1's board µs) / 10⁶`` — the frames' own clock, frame ``i`` being trigger ``i + 1`` at
  trigger 1's board time + ``i`` / rate; both are board times in whole µs, so a sample and the frame at the same
  board time agree to the board clock's 1 µs tick (``clock: trigger``).  Trigger 1's board time is the first
  good pair's time stamp (the edge's board time), awaited up to ``TRIGGER_WAIT_S`` after the run's tick;
* otherwise (the cameras paced by the host; no pair in time; a time stamp that is not on the board's clock):
  each sample's board µs → station ``time.monotonic()`` by the board's clock anchor (the STATUS round trip with
  the least delay, taken before the run: good to ± half of it, stored) → run seconds since ``t0``, the tick the
  frames are paced by (``clock: status``).  In a board-triggered run this clock is off the frames' by the
  trigger's start latency (the TRIGGER command's path, 1–4 ms measured), which ``status_offset_ms`` reports.

Consecutive samples are exactly one board period apart (``board_us`` and ``period_us`` are journaled with every
record, so any reader can re-time them).  Channel c is probe ``probe{c}``
at ``positions_mm[c]`` (the simulated rig's three probes; a board with one input streams channel 0 alone).
Counts become mm with the station's current probe calibration of that channel (:func:`channel_calibrations`;
``pipeline/probes``); a channel without one is stored in ``probe_counts`` records with ``counts`` (raw ADC counts)
instead, and the source says so (``units``): no mm is invented.

On the simulated rig the simulator's probe reads the run's simulated surface at the probe's position
(``water``): the host hands the simulator that water before the run (``ProbeStreamer.sim_water``, a
simulation-only side channel, never sent to a board), so the samples are what a probe in that water would read.

When the board cannot stream (no link, a firmware without probe streaming, a refusal) the host-side model
(``fallback``: :class:`~.sim_rig.SimProbes` on the same water) is sampled on the host clock instead, as before,
and ``source`` is ``host`` with the reason.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tankside.pipeline.errors import PipelineError
from tankside.pipeline.flume.surfaces import Surface
from tankside.pipeline.probes import calibration as pc
from tankside.sessions.recording.sim_rig import PROBE_POSITIONS_MM

WATER_DT_S = 2e-3  # the simulated water's table step (linear interpolation between: < 0.001 mm off at 5 Hz)
WATER_MARGIN_S = 2.0  # the table covers the run and this much on either side
ANCHOR_POLLS = 5  # STATUS round trips for the board clock's anchor (the quickest counts)
TRIGGER_WAIT_S = 1.5  # after the run's tick, the longest wait for trigger 1's board time (its first good pair)
BOARD_TICK_US = 1  # board time is counted in whole µs (PROTOCOL.md): the trigger clock's resolution
TRIGGER_LATE_S = 1.0  # a stamp the STATUS anchor puts this much after the wait (or before the tick): not board time


def current_calibration(data_dir: Path, probe: str | None = None) -> tuple[pc.ProbeCalibration, Path] | None:
    """The station's current calibration of ``probe`` (``data_dir/probes/<probe>.json``, the Probes page's store);
    with ``probe`` None, the newest current calibration of any probe.  None if there is none."""
    best: tuple[pc.ProbeCalibration, Path] | None = None
    for f in sorted((Path(data_dir) / "probes").glob("*.json")):
        if probe is not None and f.stem != probe:
            continue
        try:
            cal, _history = pc.load(data_dir, f.stem)
        except (PipelineError, ValueError, KeyError, TypeError, OSError):
            continue
        if best is None or cal.created_unix > best[0].created_unix:
            best = (cal, f)
    return best


def channel_calibrations(data_dir: Path, channels: int) -> dict[int, tuple[pc.ProbeCalibration, Path]]:
    """The calibration of each board probe channel: channel c's is the one of probe ``probe{c}``; channel 0 (the
    input the Probes page's routine reads) falls back to the newest calibration of a probe not named so."""
    out: dict[int, tuple[pc.ProbeCalibration, Path]] = {}
    for c in range(channels):
        found = current_calibration(data_dir, f"probe{c}")
        if found is not None:
            out[c] = found
    if 0 not in out:
        others = [
            found
            for f in sorted((Path(data_dir) / "probes").glob("*.json"))
            if not (f.stem.startswith("probe") and f.stem[5:].isdigit())
            and (found := current_calibration(data_dir, f.stem)) is not None
        ]
        if others:
            out[0] = max(others, key=lambda cf: cf[0].created_unix)
    return out


class BoardProbes:
    """The board's probe stream as a recording's probe source (see module docstring).

    ``streamer``: a :class:`~tankside.drivers.probe_stream.ProbeStreamer` (None: no board, host model only);
    ``positions_mm``: where probe channel 0, 1, … stands (x, y), the simulated rig's probes by default (a board
    with fewer inputs streams channel 0 alone); ``calibrations``: channel → (calibration, file) (a channel without
    one stores counts); ``water``: the simulated surface (the simulator's probes follow it; ignored on a real
    board); ``fallback``: the host model (``names``, ``sample(t)``) used when the board cannot stream."""

    def __init__(
        self,
        streamer: Any,
        calibrations: dict[int, tuple[pc.ProbeCalibration, Path]] | None = None,
        water: Surface | None = None,
        positions_mm: Sequence[tuple[float, float]] = PROBE_POSITIONS_MM,
        fallback: Any = None,
    ) -> None:
        self.streamer, self.calibrations, self.water = streamer, dict(calibrations or {}), water
        self.positions_mm = [(float(x), float(y)) for x, y in positions_mm]
        self.fallback = fallback
        self.source = "board"
        self.channels = list(range(len(self.positions_mm)))
        self.info: dict[str, Any] = {}
        self.done = False
        self.kept = self.early = self.late = 0  # sample sets stored; before frame 0; after the run's end
        self._t0 = 0.0
        self._duration = 0.0
        self._anchor: Any = None
        self._trigger: Any = None  # a board-triggered camera source (``trigger_one_board_s``), see follow_trigger
        self._trigger_us: int | None = None  # trigger 1's board µs: the samples' time base when known
        self.time_base: dict[str, Any] = {}
        self._host_n = 0
        self._host_dt = 0.01

    @property
    def names(self) -> list[str]:
        if self.source == "host" and self.fallback is not None:
            return list(self.fallback.names)
        return [f"probe{c}" for c in self.channels]

    def follow_trigger(self, cameras: Any) -> None:
        """Put the samples on the frames' clock of a board-triggered run: ``cameras`` (the run's camera source)
        answers ``trigger_one_board_s(timeout_s) -> (board s | None, why)``, trigger 1's board time."""
        self._trigger = cameras

    # --- the recorder's interface ----------------------------------------------------------------------------
    def start(self, t0: float, duration_s: float, rate_hz: float) -> dict[str, Any]:
        self._t0, self._duration = float(t0), float(duration_s)
        self._host_dt = 1.0 / float(rate_hz)
        why = (
            "no board in this run (a recording without a wavemaker plan does not use the board)"
            if self.streamer is None
            else ""
        )
        if self.streamer is not None:
            try:  # the water first (the first sample must see it), then the stream, then the clock's anchor
                began = time.monotonic()
                water = self._give_water()
                watered = time.monotonic()
                first_us = self._start_stream(max(1, round(rate_hz)))
                streaming = time.monotonic()
                self._anchor = self.streamer.clock(ANCHOR_POLLS)
                anchored = time.monotonic()
                self.time_base = self._time_base()
                steps = {
                    "began_s": round(began - self._t0, 4),
                    "water_ms": round((watered - began) * 1e3, 1),
                    "stream_on_ms": round((streaming - watered) * 1e3, 1),
                    "clock_ms": round((anchored - streaming) * 1e3, 1),
                    "trigger_wait_ms": round((time.monotonic() - anchored) * 1e3, 1),
                }
            except Exception as exc:  # a board without probe streaming, a refusal, a link gone: the host model
                why = f"the board could not stream its probes: {type(exc).__name__}: {exc}"
                self._clear_water()
            else:
                self.info = {
                    "source": "board",
                    **self.streamer.describe(),
                    "names": self.names,
                    "positions_mm": [list(self.positions_mm[c]) for c in self.channels],
                    "clock": self._anchor.as_dict(),
                    "time_base": self.time_base,
                    "clock_uncertainty_ms": self.time_base["uncertainty_ms"],
                    "first_sample_s": round(float(self._run_s(np.asarray([first_us]))[0]), 6),
                    "start_timing": steps,
                    "calibration": {
                        n: self._calibration_info(c) for n, c in zip(self.names, self.channels, strict=True)
                    },
                    "units": {
                        n: "mm" if c in self.calibrations else "counts"
                        for n, c in zip(self.names, self.channels, strict=True)
                    },
                    "sim_water": water,
                }
                return self.info
        self.source = "host"
        self.info = {
            "source": "host",
            "reason": why,
            "names": self.names,
            "rate_hz": float(rate_hz),
            "units": dict.fromkeys(self.names, "mm"),
            "model": "simulated on the host (the virtual flume's surface at the probes, with sensor noise)",
        }
        if self.fallback is None:
            self.done = True
            self.info["reason"] = why + "; no host model either: no probe samples"
        return self.info

    def _start_stream(self, rate_hz: int) -> int:
        """Every probe channel; channel 0 alone on a board with fewer inputs (it refuses the mask).  Returns the
        first sample's board µs."""
        try:
            return int(self.streamer.start(rate_hz=rate_hz, channels=self.channels)[0])
        except Exception:
            if len(self.channels) == 1:
                raise
            self.channels = [0]
            return int(self.streamer.start(rate_hz=rate_hz, channels=self.channels)[0])

    def read(self, timeout_s: float = 0.2) -> list[dict[str, Any]]:
        if self.done:
            return []
        if self.source == "host":
            return self._host(timeout_s)
        return [r for b in self.streamer.read(timeout_s) for r in self._records(b)]

    def stop(self) -> list[dict[str, Any]]:
        if self.source == "host":
            self.done = True
            return []
        try:
            return [r for b in self.streamer.stop() for r in self._records(b)]
        finally:
            self.done = True
            self._clear_water()

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {"source": self.source, "kept": self.kept}
        if self.source == "board":
            out.update(
                clock=self.time_base.get("clock"),
                streamed=int(self.streamer.samples),
                lost=int(self.streamer.lost_samples),
                before_frame0=self.early,
                after_end=self.late,
            )
        return out

    # --- the board's samples ----------------------------------------------------------------------------------
    def _time_base(self) -> dict[str, Any]:
        """Which clock the samples' run seconds come from (module docstring): trigger 1's board time when this run
        is board-triggered and its time stamp is on the board's clock, else the STATUS anchor."""
        status = {
            "clock": "status",
            "uncertainty_ms": round(self._anchor.rtt_s * 500, 3),
            "rule": "t = station time.monotonic() of the sample (board µs through the STATUS anchor) − the run's tick",
        }
        if self._trigger is None:
            return status
        try:
            board_s, why = self._trigger.trigger_one_board_s(self._t0 + TRIGGER_WAIT_S - time.monotonic())
        except Exception as exc:  # the camera source's own failure: the stream goes on, on the STATUS anchor
            board_s, why = None, f"{type(exc).__name__}: {exc}"
        if board_s is None:
            return {**status, "not_trigger": f"trigger 1's board time did not come: {why}"}
        us = round(float(board_s) * 1e6)
        offset_s = float(self._anchor.mono_at(us)) - self._t0  # where the STATUS anchor puts trigger 1: its latency
        if not -(self._anchor.rtt_s + 2e-3) <= offset_s <= TRIGGER_LATE_S + TRIGGER_WAIT_S:
            return {
                **status,
                "not_trigger": (
                    f"trigger 1's time stamp {board_s:.6f} s is not on the board's clock: the STATUS anchor puts it "
                    f"{offset_s:+.3f} s from the run's tick (cameras stamping frames with their own clock)"
                ),
            }
        self._trigger_us = us
        return {
            "clock": "trigger",
            "uncertainty_ms": BOARD_TICK_US / 1e3,
            "rule": "t = (board µs of the sample − trigger 1's board µs) / 1e6: frame i is at t = i / trigger rate",
            "trigger1_board_us": us,
            "trigger1_from_pair": int(getattr(self._trigger, "first_from", 1) or 1),
            "trigger_rate_hz": float(getattr(self._trigger, "train_hz", 0.0) or 0.0),
            "status_offset_ms": round(offset_s * 1e3, 3),
            "status_uncertainty_ms": status["uncertainty_ms"],
        }

    def _run_s(self, board_us: np.ndarray) -> np.ndarray:
        """Run seconds of board times (µs) on the run's time base."""
        if self._trigger_us is not None:
            return (np.asarray(board_us, dtype=np.int64) - self._trigger_us) / 1e6
        return np.asarray(self._anchor.mono_at(board_us) - self._t0, dtype=np.float64)

    def _records(self, block: Any) -> list[dict[str, Any]]:
        """A block's samples of the run (0 ≤ t < duration) as journal records: ``probe`` (mm) for the calibrated
        channels, ``probe_counts`` for the others."""
        t = self._run_s(block.board_us)
        keep = (t >= 0) & (t < self._duration)
        self.early += int(np.count_nonzero(t < 0))
        late = int(np.count_nonzero(t >= self._duration))
        self.late += late
        if late:
            self.done = True
        if not keep.any():
            return []
        t, counts, us = t[keep], np.asarray(block.counts)[keep], block.board_us[keep]
        self.kept += len(t)
        head = {"t": [round(float(v), 6) for v in t], "board_us": int(us[0]), "period_us": int(self.streamer.period_us)}
        mm_cols = [j for j, c in enumerate(self.channels) if c in self.calibrations]
        raw_cols = [j for j, c in enumerate(self.channels) if c not in self.calibrations]
        out: list[dict[str, Any]] = []
        if mm_cols:
            mm = np.column_stack([pc.apply(self.calibrations[self.channels[j]][0], counts[:, j]) for j in mm_cols])
            names = [self.names[j] for j in mm_cols]
            out.append({"k": "probe", **head, "names": names, "mm": np.round(mm, 4).tolist()})
        if raw_cols:
            names = [self.names[j] for j in raw_cols]
            out.append(
                {"k": "probe_counts", **head, "names": names, "counts": counts[:, raw_cols].astype(int).tolist()}
            )
        return out

    def _calibration_info(self, channel: int) -> dict[str, Any] | None:
        if channel not in self.calibrations:
            return None
        cal, path = self.calibrations[channel]
        return {
            "probe": cal.probe,
            "file": str(path),
            "gain_per_mm": cal.gain,
            "offset": cal.offset,
            "r2": cal.r2,
            "created_unix": cal.created_unix,
            "accepted_by": cal.meta.get("accepted_by"),
        }

    # --- simulation only: the water the simulator's probe reads -------------------------------------------------
    def water_level(self, t_run: np.ndarray, position_mm: tuple[float, float]) -> np.ndarray:
        """η (mm) of the simulated surface at ``position_mm`` (x, y) at run times ``t_run`` (s)."""
        assert self.water is not None
        x, y = position_mm
        t_run = np.asarray(t_run, dtype=np.float64)
        try:
            eta = np.asarray(self.water(np.full(t_run.shape, x), np.full(t_run.shape, y), t_run), dtype=np.float64)
            if eta.shape == t_run.shape:
                return eta
        except (TypeError, ValueError):
            pass
        return np.array([float(np.asarray(self.water(x, y, float(t)))) for t in t_run])

    def _give_water(self) -> dict[str, Any] | None:
        """Simulation only: the simulator's probe channel c reads the surface at ``positions_mm[c]``."""
        if self.water is None or not getattr(self.streamer, "simulated", False):
            return None
        t_run = np.arange(-WATER_MARGIN_S, self._duration + WATER_MARGIN_S, WATER_DT_S)
        levels = np.column_stack([self.water_level(t_run, xy) for xy in self.positions_mm])
        try:
            path = self.streamer.sim_water(self._t0 + float(t_run[0]), WATER_DT_S, levels)
        except Exception as exc:  # the simulator did not take it: its probes read their own model
            return {"given": False, "why": str(exc)}
        if path is None:
            return {"given": False, "why": "the simulator's cable has no water file (a pty)"}
        return {
            "given": True,
            "file": str(path),
            "surface": json.loads(json.dumps(self.water.describe(), default=str)),
            "dt_s": WATER_DT_S,
            "simulation_only": True,
        }

    def _clear_water(self) -> None:
        if self.water is not None and self.streamer is not None and getattr(self.streamer, "simulated", False):
            try:
                self.streamer.clear_sim_water()
            except OSError:
                pass

    # --- the host model (the board could not stream) ----------------------------------------------------------
    def _host(self, timeout_s: float) -> list[dict[str, Any]]:
        """The samples due by now on the host clock (t = n / rate), waiting up to ``timeout_s`` for the next."""
        dt, end_n = self._host_dt, int(np.ceil(self._duration / self._host_dt - 1e-9))
        due = self._t0 + self._host_n * dt - time.monotonic()
        if due > 0:
            time.sleep(min(due, timeout_s))
        now_n = min(end_n, int((time.monotonic() - self._t0) / dt) + 1)
        ts, vals = [], []
        while self._host_n < now_n:
            t = self._host_n * dt
            ts.append(round(t, 6))
            vals.append([round(float(v), 4) for v in self.fallback.sample(t)])
            self._host_n += 1
        if self._host_n >= end_n:
            self.done = True
        self.kept += len(ts)
        return [{"k": "probe", "t": ts, "mm": vals, "names": self.names}] if ts else []
