"""Recording benchmark: how fast this station can store a stereo run, and its memory.

Pre-renders the simulated cameras' run once (rendering is not what is measured: ≈ 0.18 s a 2 × 2048×1536
pair): still-water frames for the pre-roll, then one period of the developed wave (:class:`.sim_rig.
FlumeFrameSource` ``prerender``).  Then (1) the unpaced capacity of the mode's bottleneck for ``burst_s``
seconds — raw: pairs pushed through the store's writer threads; dots: pairs through the live path (tracking
reconstruction + dots store) — and (2) a paced run at ``fps`` for ``duration_s`` seconds exactly as a real run
does (pre-roll, ring of camera buffers, Zarr writers, journal, live reconstruction), counting dropped frames,
CPU per frame and the process' peak RSS.  The machine's load average is reported before and after: on a
shared machine the paced result depends on it.  ``write_limit`` stores the measured sustainable rate in
``<data>/recording_limits.json``, which the recorder enforces before starting.
"""

from __future__ import annotations

import json
import os
import resource
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from tankside.pipeline.stereo.reconstruction import ReconstructionConfig
from tankside.sessions.archive.index import Archive
from tankside.sessions.archive.journal import atomic_write_json
from tankside.sessions.archive.rawstore import DEFAULT_CODEC, RawLayout, RawWriter, measure_codecs, stored_bytes
from tankside.sessions.recording.sequence import Recorder
from tankside.sessions.recording.settings import LIMITS_FILE, RecordSettings, limit_key
from tankside.sessions.recording.sim_rig import FlumeFrameSource, SimRigSpec


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _dots_burst(
    src: FlumeFrameSource, recon: ReconstructionConfig, root: Path, burst_s: float, start: int, spec: SimRigSpec
) -> float:
    """Unpaced pairs/s of the dots-mode live path: tracking reconstruction + dots chunk + journal line."""
    from tankside.pipeline.stereo.reconstruction import Reconstructor
    from tankside.sessions.archive.journal import Journal

    n = int(burst_s * 400)
    store = RawWriter(
        root / "dots.zarr", RawLayout(2, spec.height, spec.width, "uint8", start + n, 10, (recon.rows, recon.cols))
    )
    journal = Journal(root / "dots.jsonl")
    with Reconstructor(src.rig, recon) as rec:
        rec.process(src.frame(0))  # grid acquisition on still water, as in a run
        t0 = time.perf_counter()
        done = 0
        while done < n and time.perf_counter() - t0 < burst_s:
            i = start + done
            store.write_dots(i, rec.process(src.frame(i)).uv)
            journal.write("dots", id=i)
            done += 1
        rate = done / (time.perf_counter() - t0)
    journal.close()
    return rate


def run_record_bench(
    width: int = 2048,
    height: int = 1536,
    fps: float = 100.0,
    duration_s: float = 10.0,
    mode: str = "raw",
    burst_s: float = 5.0,
    cycle: int = 0,
    writers: int = 2,
    data_dir: str | Path | None = None,
    write_limit: bool = False,
    preroll_s: float = 0.5,
    recon_threads: int | None = None,
) -> dict[str, Any]:
    rows, cols = (27, 50) if width >= 1024 else (9, 14)
    spec = SimRigSpec(width=width, height=height, rows=rows, cols=cols, wave_start_s=preroll_s)
    recon = ReconstructionConfig(rows=rows, cols=cols)
    if recon_threads is not None:
        recon = ReconstructionConfig(rows=rows, cols=cols, threads=recon_threads)
    tmp = tempfile.TemporaryDirectory(prefix="tankside-bench-", dir=data_dir)
    root = Path(tmp.name)
    load_before = os.getloadavg()
    try:
        src = FlumeFrameSource(spec, fps, cycle, prerender=not cycle)
        src.arm(fps, 0)  # renders once; the recorder's arm() reuses the cache
        codecs = measure_codecs(src.frame(0)[0], repeats=2)
        dots_burst = None
        if mode == "dots":
            dots_burst = _dots_burst(src, recon, root, burst_s, round(preroll_s * fps), spec)
        # (1) throughput of the store alone
        n_burst = int(burst_s * 400)
        store = RawWriter(root / "burst.zarr", RawLayout(2, height, width, "uint8", n_burst), DEFAULT_CODEC)
        t0 = time.perf_counter()
        done = 0
        with ThreadPoolExecutor(writers) as ex:
            futs = []
            for i in range(n_burst):
                futs.append(ex.submit(store.write_frame, i, src.frame(i)))
                if len(futs) >= 4 * writers:
                    futs.pop(0).result()
                    done += 1
                if time.perf_counter() - t0 > burst_s:
                    break
            for f in futs:
                f.result()
                done += 1
        burst_pairs_s = done / (time.perf_counter() - t0)
        burst_bytes = stored_bytes(root / "burst.zarr")
        # (2) a paced run through the real recorder
        a = Archive(root)
        sess = a.get_or_create_session("bench")
        run = a.add_run(sess.id)
        settings = RecordSettings(
            duration_s=duration_s, fps=fps, preroll_s=min(preroll_s, duration_s / 2), mode=mode, writers=writers
        )
        rec = Recorder(a, run.id, src, src.rig, recon, settings, finalize=None)
        t1 = time.perf_counter()
        c1 = time.process_time()
        row = rec.run()
        wall = time.perf_counter() - t1
        cpu = time.process_time() - c1
        out: dict[str, Any] = {
            "size": f"2 × {width}×{height}",
            "mode": mode,
            "fps": fps,
            "duration_s": duration_s,
            "writers": writers,
            "codec": DEFAULT_CODEC,
            "codecs": codecs,
            "burst_pairs_per_s": burst_pairs_s,
            "burst_raw_mb_s": burst_pairs_s * 2 * width * height / 1e6,
            "burst_ratio": done * 2 * width * height / max(burst_bytes, 1),
            "source": src.cache_info,
            "recon_threads": recon.threads,
            "dots_burst_pairs_per_s": dots_burst,
            "paced_state": row.state,
            "frames_recorded": row.frames_recorded,
            "frames_dropped": row.frames_dropped,
            "paced_wall_s": wall,
            "live_reconstructed": rec.reconstructed,
            "max_lag_s": rec.max_lag_s,
            "paced_cpu_ms_per_frame": 1e3 * cpu / max(row.frames_recorded, 1),
            "load_avg_before": [round(v, 2) for v in load_before],
            "load_avg_after": [round(v, 2) for v in os.getloadavg()],
            "cpus": os.cpu_count(),
            "stored_mb": stored_bytes(a.run_dir(row)) / 1e6,
            "peak_rss_mb": _rss_mb(),
        }
        a.close()
    finally:
        tmp.cleanup()
    # frames the recorder accepted per second of trigger (not per second of wall time: that includes the set-up
    # and the drain after the last tick, ≈ 2-3 s at 2 × 2048×1536, and under-reported the rate by ~25 %)
    achieved = out["frames_recorded"] / duration_s
    if mode == "dots":  # every frame is reconstructed: the live path's capacity, capped by a clean paced run
        capacity = 0.9 * float(dots_burst or 0.0)
        sustainable = max(fps, capacity) if out["frames_dropped"] == 0 else min(capacity, achieved)
    elif out["frames_dropped"] == 0:
        sustainable = max(fps, 0.9 * out["burst_pairs_per_s"])
    else:
        sustainable = min(0.9 * out["burst_pairs_per_s"], achieved)
    out["sustainable_fps"] = sustainable
    if write_limit and data_dir is not None:
        p = Path(data_dir) / LIMITS_FILE
        limits = json.loads(p.read_text()) if p.exists() else {}
        limits[limit_key(width, height, mode)] = {
            "sustainable_fps": round(float(sustainable or 0.0), 1),
            "measured": out,
        }
        atomic_write_json(p, limits)
    return out
