"""The recording sequence of one run, on the real rig or its simulated twin.

``Recorder(...).run()``: apply the session's camera presets → arm the cameras in trigger mode for the planned
frames → start the trigger at tick ``t0`` and the wavemaker at ``t0 + preroll_s`` on the same monotonic clock
(still water first) → acquire frame ``i`` at ``t0 + i / fps`` into a ring of ``buffer_mb`` MB (a frame that
finds the ring full is *dropped* and journaled as such) → ``writers`` threads store each frame in Zarr
(:mod:`.rawstore`) and journal it → probes sampled at ``probe_hz`` → live reconstruction of the newest frame
(:class:`tankside.pipeline.stereo.reconstruction.Reconstructor`; dots mode reconstructs *every* frame and stores its
indexed centroids) → stop after ``duration_s``.  A fault — disk full (``OSError``), a camera lost, the serial link
or board failing — stops the wavemaker first, then acquisition; what was recorded is kept and the run is marked
``aborted`` with the reason.  Progress (frames, drops, live surface) goes to ``on_progress`` every 0.25 s.
A source that delivers frames slower than the trigger (acquisition more than the ring's duration behind its
ticks, ``max_lag_s``) is named in the reason of a complete run: a hardware-triggered camera would lose those.
Times in the journal are seconds since ``t0``.  A probe source with ``start``/``read``/``stop`` (:mod:`.board_probes`:
the board's stream, on before frame 0 and off at the end or abort) takes the place of the host-timed sampling.

A **hardware-triggered** source (one with ``start_trigger``: GenICam cameras on the board's trigger line,
``server/record_cameras.py``) is sized from ``preview()`` instead of frame 0, and ``start_trigger(t0)`` starts
the board's pulse train on the tick ``t0`` (the wavemaker still starts at ``t0 + preroll_s``, one clock);
``frame(i)`` then returns the pair of trigger ``i + 1`` or ``None`` when a camera lost it (incomplete or never
delivered: ``last_missing`` names the camera and how).  A lost pair is journaled as a ``drop`` with the cameras'
reasons and counted in ``frames_dropped``; the per-camera counters (``stats()``: delivered, incomplete,
dropped, pairs lost) go into the journal's ``stop`` entry and run.json (``camera_stats``), and the event
``trigger_board_time`` gives trigger 1's board time (frame ``i`` is at it + ``i`` / rate, the board's timer).
"""

from __future__ import annotations

import json
import logging
import queue
import shutil
import threading
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from tankside.pipeline.calibration.formats import write_json
from tankside.pipeline.errors import PipelineError
from tankside.pipeline.stereo.camera import StereoRig
from tankside.pipeline.stereo.reconstruction import ReconstructionConfig, Reconstructor
from tankside.sessions.archive import reserve
from tankside.sessions.archive import run_files as rf
from tankside.sessions.archive.index import Archive, RunRow, owner_tag, utcnow
from tankside.sessions.archive.journal import Journal, atomic_write_json
from tankside.sessions.archive.rawstore import RawLayout, RawWriter, measure_codecs
from tankside.sessions.errors import RecordingError
from tankside.sessions.recording.settings import LIMITS_FILE, RecordSettings, measured_limit

log = logging.getLogger(__name__)

LIVE_READY_S = 30.0  # dots mode: the longest the trigger waits for the live reconstruction's first frame


class Recorder:
    """Record one planned run of ``archive`` (see module docstring)."""

    def __init__(
        self,
        archive: Archive,
        run_id: int,
        source: Any,
        rig: StereoRig,
        recon: ReconstructionConfig,
        settings: RecordSettings,
        wavemaker: Any = None,
        plan: Any = None,
        probes: Any = None,
        on_progress: Callable[[dict[str, Any]], None] | None = None,
        on_surface: Callable[[np.ndarray], None] | None = None,
        finalize: Callable[[Path, ReconstructionConfig], dict[str, str]] | None = None,
        live: bool = True,
        interlock: Callable[[], str] | None = None,
        on_acquired: Callable[[], None] | None = None,
        on_ended: Callable[[RunRow], None] | None = None,
    ) -> None:
        settings.check()
        self.archive, self.run_id, self.source, self.rig, self.recon = archive, run_id, source, rig, recon
        self.s, self.wavemaker, self.plan, self.probes = settings, wavemaker, plan, probes
        self.on_progress, self.on_surface, self.finalize = on_progress, on_surface, finalize
        self.live = live  # False: no live surface reconstruction (frames without a dot grid, e.g. markers)
        self.interlock = interlock or (lambda: "")  # the rig's e-stop: a non-empty reason ends the run
        # called once acquisition and the motion are over, before the run's end is written and its products made
        # (the station frees its board then: Home after a fault need not wait for the reconstruction)
        self.on_acquired = on_acquired
        # called with the run's row once its end (state, reason, frames) is written, before its products are made
        self.on_ended = on_ended
        self._motion: threading.Thread | None = None
        self.run_row = archive.get_run(run_id)
        self.dir = archive.run_dir(self.run_row)
        self.recorded = self.dropped = self.reconstructed = 0
        self.fault: str | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._t0 = 0.0
        self.estimate: dict[str, Any] = {}
        self.journal_extra: dict[str, Any] = {}  # stored in run.json (e.g. the simulator's pids)
        self.buffers = 0  # ring size in frames, set from buffer_mb once the frame size is known
        self.max_lag_s = 0.0  # how far acquisition fell behind the trigger ticks (a slow source), s
        self.pairs_lost = 0  # pairs a hardware-triggered camera lost (counted in ``dropped`` too)
        self.camera_stats: dict[str, Any] = {}  # per camera at the end (hardware-triggered sources)
        self._live_thread: threading.Thread | None = None

    # --- checks before anything moves ----------------------------------------------------------------
    def precheck(self, preview: list[np.ndarray]) -> dict[str, Any]:
        """Refuse a run this station cannot hold or sustain; returns the estimate (bytes, ratio, free)."""
        s = self.s
        h, w = preview[0].shape
        limit = measured_limit(self.archive.data_dir, w, h, s.mode)
        if limit is not None and s.fps > limit:
            raise RecordingError(
                f"frame rate {s.fps:g} Hz exceeds the measured sustainable rate {limit:g} Hz for "
                f"{s.mode} recording of 2 × {w}×{h} on this station ({LIMITS_FILE})"
            )
        table = measure_codecs(preview[0], repeats=1)
        ratio = next(float(r["ratio"]) for r in table if r["codec"] == s.codec)
        kept = s.frames if s.mode == "raw" else -(-s.frames // s.decimate)
        need = int(kept * sum(p.nbytes for p in preview) / ratio * 1.1) + 8 * 2**20
        free = shutil.disk_usage(self.dir).free
        self.estimate = {"bytes_needed": need, "bytes_free": free, "compression_ratio": ratio}
        if need > free:
            raise RecordingError(
                f"raw recording needs about {need / 1e6:.0f} MB ({kept} frames at ratio {ratio:.2f}) "
                f"but only {free / 1e6:.0f} MB is free on {self.dir}"
            )
        return self.estimate

    # --- the sequence ------------------------------------------------------------------------------------
    def run(self) -> RunRow:
        s, src = self.s, self.source
        self.dir.mkdir(parents=True, exist_ok=True)
        src.arm(s.fps, s.frames)
        triggered = callable(getattr(src, "start_trigger", None))
        first = src.preview() if triggered else src.frame(0)
        self.precheck(first)
        h, w = first[0].shape
        layout = RawLayout(
            len(first),
            h,
            w,
            str(first[0].dtype),
            s.frames,
            1 if s.mode == "raw" else s.decimate,
            (self.recon.rows, self.recon.cols) if s.mode == "dots" else None,
        )
        store = RawWriter(self.dir / rf.RAW, layout, s.codec, {"fps": s.fps, "cameras": src.names})
        write_json(self.rig, self.dir / rf.CALIBRATION)
        self.journal = Journal(self.dir / rf.JOURNAL)
        reserve.keep(self.dir / rf.RESERVE)  # room for the run's own end if the disk fills (released in _finish)
        meta = {
            "settings": asdict(s),
            "camera_settings": src.settings(),
            "estimate": self.estimate,
            "ring_frames": max(8, int(s.buffer_mb * 2**20 // sum(p.nbytes for p in first))),
            "grid": [self.recon.rows, self.recon.cols],
            "rig": self.journal_extra,
            "source": getattr(src, "cache_info", {}),
        }
        atomic_write_json(self.dir / rf.RUN_JSON, meta)
        if self.wavemaker is not None and self.plan is not None and hasattr(self.wavemaker, "ready"):
            try:  # armed and checked now, so the motion starts on the pre-roll's tick
                self.wavemaker.ready(self.plan)
            except Exception as exc:  # nothing has moved or been recorded
                raise RecordingError(self.interlock() or f"wavemaker not ready: {exc}") from None
        self.archive.update_run(
            self.run_id,
            state="recording",
            started=utcnow(),
            owner=owner_tag(),
            camera_settings=src.settings(),
            frames_planned=s.frames,
            mode=s.mode,
            fps=s.fps,
            duration_s=s.duration_s,
        )
        self.buffers = max(8, int(s.buffer_mb * 2**20 // sum(p.nbytes for p in first)))
        ring: queue.Queue[tuple[int, list[np.ndarray]] | None] = queue.Queue(self.buffers)
        live: queue.Queue[tuple[int, list[np.ndarray]] | None] = queue.Queue(1 if s.mode == "raw" else self.buffers)
        threads = [
            threading.Thread(target=self._writer, args=(ring, live, store), daemon=True)
            for _ in range(max(1, s.writers))
        ]
        ready = threading.Event()
        threads.append(threading.Thread(target=self._live, args=(live, store, first, ready), daemon=True))
        self._live_thread = threads[-1]
        self._live_thread.start()
        # dots mode reconstructs every frame: its first (kernels loaded, the grid found in a whole frame: 0.6 s
        # of CPU at 2048×1536) is done on the pre-roll's first frame before the tick, not 1.4 s of frames into
        # the run, where the ring (85 frames at that size) overflowed
        ready.wait(LIVE_READY_S)
        self._t0 = time.monotonic() + (0.5 if triggered else 0.2)  # cameras start acquiring before the tick
        self._jw("start", t0_monotonic=self._t0, fps=s.fps, frames=s.frames, preroll_s=s.preroll_s)
        aux = [threading.Thread(target=self._probes, daemon=True)]
        if self.wavemaker is not None and self.plan is not None:
            self._motion = threading.Thread(target=self._wavemaker, daemon=True)
            aux.append(self._motion)
        for t in threads[:-1] + aux:
            t.start()
        last = 0.0
        try:
            if triggered:
                try:
                    src.start_trigger(self._t0)
                except RecordingError as exc:
                    self._fail(f"trigger could not start: {exc}")
                self._jw(
                    "event",
                    name="trigger_start",
                    t=round(time.monotonic() - self._t0, 6),
                    detail={"rate_hz": getattr(src, "train_hz", s.fps)},
                )
            for i in range(s.frames):
                if self._stop.is_set():
                    break
                why = self.interlock()
                if why:
                    self._fail(why)
                    break
                delay = self._t0 + i / s.fps - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                if i == 0 and not triggered:
                    self._jw("event", name="trigger_start", t=0.0)
                try:
                    images = first if i == 0 and not triggered else src.frame(i)
                except RecordingError as exc:
                    self._fail(self.interlock() or f"camera lost at frame {i}: {exc}")  # an e-stop halts cameras too
                    break
                self.max_lag_s = max(self.max_lag_s, time.monotonic() - self._t0 - i / s.fps)
                if images is None:  # a camera lost this trigger's frame: nothing to store, counted and named
                    with self._lock:
                        self.dropped += 1
                        self.pairs_lost += 1
                    self._jw("drop", id=i, n=1, cameras=dict(getattr(src, "last_missing", {}) or {}))
                else:
                    if triggered and i == 0:  # the board time of trigger 1: frame i is at it + i / rate
                        self._jw(
                            "event",
                            name="trigger_board_time",
                            t=0.0,
                            detail={
                                "board_s": getattr(src, "last_board_s", None),
                                "rate_hz": getattr(src, "train_hz", s.fps),
                            },
                        )
                    try:
                        ring.put_nowait((i, images))
                    except queue.Full:
                        with self._lock:
                            self.dropped += 1
                        self._jw("drop", id=i, n=1)
                if time.monotonic() - last > 0.25:
                    last = time.monotonic()
                    self._progress()
        finally:
            self._halt_wavemaker()
            for _ in range(len(threads) - 1):
                ring.put(None)
            for t in threads[:-1]:
                t.join()
            self._to_live(live, None, threads[-1])
            threads[-1].join()
            self._stop.set()
            for t in aux:
                t.join(timeout=5)
        return self._finish()

    def request_stop(self, reason: str = "stopped by the operator") -> None:
        self._fail(reason)

    def _fail(self, reason: str) -> None:
        with self._lock:
            if self.fault is None:
                self.fault = reason
        self._halt_wavemaker()
        self._stop.set()

    def _jw(self, kind: str, **data: Any) -> bool:
        """Journal one record; ``False`` (and the run fails) when the disk refuses it."""
        try:
            self.journal.write(kind, **data)
            return True
        except OSError as exc:
            self._fail(f"disk full or not writable after {self.recorded} frames (journal): {exc}")
            return False

    def _halt_wavemaker(self) -> None:
        wm = self.wavemaker
        if wm is not None and getattr(self, "_wm_running", False):
            self._wm_running = False  # first: the run's own end (DeviceStopped) is then no failure
            wm.halt() if hasattr(wm, "halt") else wm.stop()

    def _writer(self, ring: queue.Queue[Any], live: queue.Queue[Any], store: RawWriter) -> None:
        while (item := ring.get()) is not None:
            i, images = item
            if self.fault is not None and self.fault.startswith("disk"):
                continue
            try:
                store.write_frame(i, images)
            except OSError as exc:
                self._fail(f"disk full or not writable after {self.recorded} frames: {exc}")
                continue
            if not self._jw("frame", id=i, t=i / self.s.fps):
                continue  # stored but not journaled: not a recorded frame (reprocessing goes by the journal)
            with self._lock:
                self.recorded += 1
            if self.s.mode == "dots":
                self._to_live(live, (i, images), self._live_thread)
            elif self.s.live:
                try:
                    live.get_nowait()
                except queue.Empty:
                    pass
                try:
                    live.put_nowait((i, images))
                except queue.Full:
                    pass

    @staticmethod
    def _to_live(live: queue.Queue[Any], item: Any, consumer: threading.Thread | None) -> None:
        """Hand ``item`` to the live thread; never blocks on a live thread that has ended."""
        while True:
            try:
                live.put(item, timeout=0.5)
                return
            except queue.Full:
                if consumer is None or not consumer.is_alive():
                    return

    def _live(self, live: queue.Queue[Any], store: RawWriter, warm: list[np.ndarray], ready: threading.Event) -> None:
        try:
            try:
                rec = Reconstructor(self.rig, self.recon)
            except Exception as exc:  # no live view; in dots mode no record either
                self._jw("event", name="live_reconstruction_failed", t=0.0, detail=f"{type(exc).__name__}: {exc}")
                if self.s.mode == "dots":
                    self._fail(f"reconstruction could not start: {type(exc).__name__}: {exc}")
                return
            if self.s.mode == "dots" and self.live:
                try:  # its grid model is then found; frame 0 is tracked from it (or found again if lost)
                    rec.process(warm)
                except Exception as exc:  # frame 0 tries again, and says why if it fails too
                    log.info("run %s: reconstruction warm-up on the first frame failed: %s", self.run_id, exc)
        finally:
            ready.set()
        z_last = None
        try:
            next_at = 0.0
            while (item := live.get()) is not None:
                i, images = item
                if not self.live:
                    continue
                if self.s.mode == "raw":
                    if time.monotonic() < next_at:
                        continue
                    next_at = time.monotonic() + 1.0 / self.s.live_hz
                try:
                    res = rec.process(images)
                    if self.s.mode == "dots":
                        store.write_dots(i, res.uv)
                        self._jw("dots", id=i)
                    self.reconstructed += 1
                    z_last = res.xyz
                    if self.on_surface is not None:
                        self.on_surface(res.xyz)
                except PipelineError as exc:
                    self._jw("event", name="live_reconstruction_failed", t=i / self.s.fps, detail=str(exc))
                except Exception as exc:  # a bug or a broken view must not hang or kill the recording
                    self._jw(
                        "event",
                        name="live_reconstruction_failed",
                        t=i / self.s.fps,
                        detail=f"{type(exc).__name__}: {exc}",
                    )
                    if self.s.mode == "dots":  # the dots are the record in this mode: the run cannot go on
                        self._fail(f"reconstruction of frame {i} failed: {type(exc).__name__}: {exc}")
        finally:
            rec.close()
            if z_last is not None:
                try:  # the 3D view's surface after the run: a nicety, never worth a failure (disk full)
                    np.save(self.dir / rf.LIVE_LAST, z_last)
                except OSError:
                    (self.dir / rf.LIVE_LAST).unlink(missing_ok=True)

    def _probes(self) -> None:
        if self.probes is None:
            return
        if callable(getattr(self.probes, "read", None)):  # a probe source: the board's stream (board_probes.py)
            self._probe_source()
            return
        dt = 1.0 / self.s.probe_hz
        n = 0
        while not self._stop.is_set():
            ts, vals = [], []
            batch_end = time.monotonic() + 0.1
            while time.monotonic() < batch_end and not self._stop.is_set() and n * dt < self.s.duration_s:
                t = n * dt
                delay = self._t0 + t - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                ts.append(round(t, 6))
                vals.append([round(float(v), 4) for v in self.probes.sample(t)])
                n += 1
            if ts:
                self._jw("probe", t=ts, mm=vals, names=self.probes.names)
            elif n * dt >= self.s.duration_s:
                return

    def _probe_source(self) -> None:
        """A probe source with ``start``/``read``/``stop`` (:mod:`.board_probes`): on before frame 0, its records
        journaled as they come, off at the run's end or abort (the samples so far kept); the source it used (board
        or host model, calibration, clock) goes to the journal (``probe_source``) and run.json (``probes``)."""
        src = self.probes
        info = src.start(self._t0, self.s.duration_s, self.s.probe_hz)
        self._jw("event", name="probe_source", t=round(time.monotonic() - self._t0, 6), detail=info)
        try:
            meta = json.loads((self.dir / rf.RUN_JSON).read_text())
            atomic_write_json(self.dir / rf.RUN_JSON, {**meta, "probes": info})
        except (OSError, ValueError):
            pass
        try:
            while not self._stop.is_set() and not src.done:
                for rec in src.read(0.2):
                    self._jw(rec.pop("k"), **rec)
        except Exception as exc:  # a broken stream must not cost the run: the samples so far are kept
            self._jw("event", name="probe_failed", t=round(time.monotonic() - self._t0, 6), detail=str(exc))
        finally:
            try:
                for rec in src.stop():
                    self._jw(rec.pop("k"), **rec)
            finally:
                self._jw("event", name="probe_end", t=round(time.monotonic() - self._t0, 6), detail=src.summary())

    def _wavemaker(self) -> None:
        """Arm and preload now (during the pre-roll); the board STARTs on the pre-roll's last tick."""
        if self._stop.is_set():
            return
        self._wm_running = True

        def started(_start_us: int, at: float) -> None:  # the board's START (answered at ``at``, one clock)
            self._jw("event", name="motor_start", t=at - self._t0)

        try:
            rep = self.wavemaker.run(self.plan, on_start=started, start_at=self._t0 + self.s.preroll_s)
            stream = getattr(self.wavemaker, "last_stream", None)  # flow control: least motion left queued
            self._jw(
                "event",
                name="motor_done",
                t=time.monotonic() - self._t0,
                detail={
                    "executed_steps": rep.executed_steps,
                    "planned": self.plan.total_steps,
                    "min_queue_s": None if stream is None else stream.min_queue_s,
                    **getattr(self.wavemaker, "last_link_stats", {}),
                },
            )
        except Exception as exc:
            self._jw(
                "event",
                name="motor_failed",
                t=time.monotonic() - self._t0,
                detail={"error": str(exc), **getattr(self.wavemaker, "last_link_stats", {})},
            )
            if self._wm_running:
                self._fail(self.interlock() or f"wavemaker or serial link failed: {exc}")
        finally:
            self._wm_running = False

    def _progress(self) -> None:
        if self.on_progress is not None:
            self.on_progress(
                {
                    "type": "record.progress",
                    "run": self.run_id,
                    "frames_recorded": self.recorded,
                    "frames_dropped": self.dropped,
                    "frames_planned": self.s.frames,
                    "reconstructed": self.reconstructed,
                    "elapsed_s": time.monotonic() - self._t0,
                }
            )

    def _finish(self) -> RunRow:
        if self.on_acquired is not None and not (self._motion is not None and self._motion.is_alive()):
            try:
                self.on_acquired()
            except Exception as exc:  # the devices' end must never cost the run
                log.warning("run %s: releasing the devices failed: %s", self.run_id, exc)
        state = "complete" if self.fault is None else "aborted"
        reason = self.fault or ""
        stats = getattr(self.source, "stats", None)
        if callable(stats):
            try:
                self.camera_stats = dict(stats())
            except Exception as exc:  # statistics must never cost the run
                self.camera_stats = {"error": f"{type(exc).__name__}: {exc}"}
        ring_drops = self.dropped - self.pairs_lost
        if state == "complete" and ring_drops:
            reason = (
                f"{ring_drops} of {self.s.frames} frames dropped (ring of {self.buffers} frames, "
                f"{self.s.buffer_mb:g} MB, full)"
            )
        if state == "complete" and self.pairs_lost:
            per = "; ".join(
                f"{n}: " + ", ".join(f"{k} {v}" for k, v in (c.get("pairs_lost") or {}).items() if v)
                for n, c in self.camera_stats.items()
                if isinstance(c, dict) and any((c.get("pairs_lost") or {}).values())
            )
            lost = f"{self.pairs_lost} of {self.s.frames} pairs lost by the cameras ({per or 'see the journal'})"
            reason = f"{reason}; {lost}" if reason else lost
        if state == "complete" and self.max_lag_s > max(0.5, self.buffers / self.s.fps):
            late = (
                f"the camera source fell {self.max_lag_s:.1f} s behind the {self.s.fps:g} Hz trigger (it "
                f"delivers frames slower than the trigger rate; a hardware-triggered camera would lose them)"
            )
            reason = f"{reason}; {late}" if reason else late
        reserve.release(self.dir / rf.RESERVE)  # first: the stop line and the index update need room
        try:
            self.journal.write(
                "stop",
                state=state,
                reason=reason,
                recorded=self.recorded,
                dropped=self.dropped,
                max_lag_s=round(self.max_lag_s, 4),
                pairs_lost=self.pairs_lost,
                cameras=self.camera_stats,
            )
            self.journal.close()
        except OSError:
            pass
        self._progress()
        if self.camera_stats:
            try:
                meta = json.loads((self.dir / rf.RUN_JSON).read_text())
                atomic_write_json(
                    self.dir / rf.RUN_JSON, {**meta, "camera_stats": self.camera_stats, "pairs_lost": self.pairs_lost}
                )
            except (OSError, ValueError):
                pass
        products = {"raw": rf.RAW, "journal": rf.JOURNAL, "calibration": rf.CALIBRATION}
        row = self.archive.update_run(
            self.run_id,
            state=state,
            reason=reason,
            ended=utcnow(),
            frames_recorded=self.recorded,
            frames_dropped=self.dropped,
            products=products,
        )
        if self.on_ended is not None:
            self.on_ended(row)
        if self.finalize is not None and self.recorded:  # the run's products, by the caller's reconstruction
            try:
                products.update(self.finalize(self.dir, self.recon))
            except (OSError, RuntimeError, PipelineError, RecordingError) as exc:  # RuntimeError: netCDF, disk full
                row = self.archive.update_run(
                    self.run_id,
                    reason=(reason + "; " if reason else "") + f"reconstruction after the run failed: {exc}",
                )
            else:
                row = self.archive.update_run(self.run_id, products=products)
        return row
