"""The simulated cameras' pre-rendered run: still water during the pre-roll, then the developed wave replayed
by phase (frame generation must never limit a recorder benchmark); a source slower than the trigger is reported."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.flume.surfaces import RegularWave
from tankside.pipeline.stereo.reconstruction import ReconstructionConfig, Reconstructor
from tankside.sessions.archive.index import Archive
from tankside.sessions.recording.sequence import Recorder, RecordSettings
from tankside.sessions.recording.sim_rig import FlumeFrameSource, SimRigSpec

SPEC = SimRigSpec(width=320, height=240, amplitude_mm=1.5, freq_hz=2.0, wave_start_s=0.5)


def _heights(rec: Reconstructor, src: FlumeFrameSource, i: int) -> NDArray[np.float64]:
    return rec.process(src.frame(i)).xyz


def test_prerendered_run_shows_the_preroll_then_the_wave_in_phase() -> None:
    src = FlumeFrameSource(SPEC, 100.0, prerender=True)
    src.arm(100.0, 300)
    info = src.cache_info
    assert info["kind"] == "prerendered" and info["still_frames"] == 2
    assert info["wave_frames"] == info["period_frames"] == 50  # 100 fps / 2 Hz
    assert src.frame(10) is src.frame(12) and src.frame(70) is src.frame(120)  # replayed, not re-rendered
    developed = RegularWave(amplitude_mm=1.5, freq_hz=2.0)  # the sim's wave without its front
    with Reconstructor(src.rig, ReconstructionConfig(rows=SPEC.rows, cols=SPEC.cols)) as rec:
        for i in range(0, 50, 7):  # pre-roll: still water
            xyz = _heights(rec, src, i)
            assert np.nanmax(np.abs(xyz[..., 2])) < 0.2, i
        for i in (50, 63, 75, 88, 170):  # after it: the wave, at the phase of its time
            xyz = _heights(rec, src, i)
            ok = np.isfinite(xyz[..., 2])
            eta = developed(xyz[..., 0][ok], xyz[..., 1][ok], i / 100.0)
            assert ok.mean() > 0.95 and np.abs(eta).max() > 1.0
            assert np.sqrt(np.mean((xyz[..., 2][ok] - eta) ** 2)) < 0.15, i


def test_cache_is_bounded_and_auto_only_for_large_frames() -> None:
    pair_mb = 2 * 320 * 240 / 2**20
    src = FlumeFrameSource(SPEC, 100.0, prerender=True, cache_mb=12 * pair_mb)
    src.arm(100.0, 300)
    assert src.cache_info["wave_frames"] == 10 and src.cache_info["cache_mb"] <= 12 * pair_mb + 0.1
    assert src.frame(50) is src.frame(52) is src.frame(100)  # ten phases a period (5 frames each): nearest
    assert src.frame(55) is not src.frame(50)
    assert FlumeFrameSource(SPEC, prerender=None).prerender is False
    big = SimRigSpec(width=1024, height=768, rows=27, cols=50)
    assert FlumeFrameSource(big, prerender=None).prerender is True  # nothing rendered until arm()


class _SlowSource(FlumeFrameSource):
    def frame(self, i: int) -> list[NDArray[np.uint8]]:
        time.sleep(0.02)  # 50 fps at most: slower than the 100 Hz trigger
        return super().frame(i)


def test_a_source_slower_than_the_trigger_is_reported(tmp_path: Path) -> None:
    a = Archive(tmp_path)
    run = a.add_run(a.get_or_create_session("S").id)
    src = _SlowSource(SPEC, 100.0, cycle=4)
    rec = Recorder(
        a,
        run.id,
        src,
        src.rig,
        ReconstructionConfig(rows=SPEC.rows, cols=SPEC.cols),
        RecordSettings(duration_s=1.0, fps=100.0, preroll_s=0.0, buffer_mb=1.0, live=False),
        finalize=None,
    )
    row = rec.run()
    assert row.state == "complete" and row.frames_recorded == 100
    assert rec.max_lag_s > 0.5 and "fell" in row.reason and "behind the 100 Hz trigger" in row.reason, row.reason
    a.close()
