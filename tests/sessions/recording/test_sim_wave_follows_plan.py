"""The simulated water follows the plan the wavemaker plays (issue 15, item 3): still water before the front
reaches the cameras' view, the planned ramp, the planned amplitude, still water again once the tail has passed;
still water when a run has no plan.  Checked on the reconstructed surface, not only on the truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import xarray as xr
from tankside.pipeline.flume.surfaces import PlannedWave, Still
from tankside.pipeline.stereo.reconstruction import ReconstructionConfig, Reconstructor
from tankside.pipeline.wavemaker import step_schedule as ss
from tankside.pipeline.wavemaker import waveforms as wf
from tankside.pipeline.wavemaker.rig import WavemakerRig
from tankside.sessions.archive.index import Archive
from tankside.sessions.recording.runner import SimRunRequest, record_run
from tankside.sessions.recording.sequence import RecordSettings
from tankside.sessions.recording.sim_rig import WAVEMAKER_X_MM, FlumeFrameSource, SimRigSpec, plan_surface

PREROLL_S = 0.5
FPS = 20.0


def _plan(tmp: Path | None = None) -> ss.StepPlan:
    """Regular 1.7 Hz, plunger amplitude 1.5 mm, 3 full cycles between 2-cycle ramps (7 periods, 4.12 s)."""
    plan = ss.plan(wf.regular(1.7, 1.5, 3, 2), WavemakerRig.from_toml(None))
    if tmp is not None:
        plan.write_csv(tmp / "PLAN.csv")
    return plan


def test_a_regular_plan_becomes_a_ramped_wave_of_the_planned_length() -> None:
    wave = plan_surface(_plan().header, PREROLL_S, depth_mm=50.0)
    assert isinstance(wave, PlannedWave)
    assert wave.freq_hz == 1.7 and abs(wave.duration_s - 7 / 1.7) < 1e-9 and abs(wave.ramp_s - 2 / 1.7) < 1e-9
    assert abs(wave.amplitude_mm - 0.75) < 1e-9  # plunger 1.5 mm × H/S 0.5 (the default transfer table)
    assert wave.start_x_mm == WAVEMAKER_X_MM
    x = np.array([WAVEMAKER_X_MM, 0.0])
    delay = (0.0 - WAVEMAKER_X_MM) / wave.group_celerity_mm_s
    assert np.all(wave.envelope(x, PREROLL_S - 0.01) == 0)  # nothing before the motion
    e = [float(wave.envelope(x, PREROLL_S + delay + tau)[1]) for tau in (0.0, wave.ramp_s / 2, wave.ramp_s, 2.0)]
    assert e[0] < 1e-9 and abs(e[1] - 0.5) < 1e-6 and min(e[2], e[3]) > 1 - 1e-9  # raised-cosine ramp up, then full
    assert float(wave.envelope(x, PREROLL_S + delay + wave.duration_s + 0.01)[1]) == 0  # ended
    assert float(wave.envelope(np.array([WAVEMAKER_X_MM - 10.0]), 3.0)[0]) == 0  # behind the wavemaker: still
    assert isinstance(plan_surface(None, PREROLL_S), Still)


def _reconstructed(src: FlumeFrameSource, times: list[float]) -> dict[float, np.ndarray]:
    out = {}
    with Reconstructor(src.rig, ReconstructionConfig(rows=src.spec.rows, cols=src.spec.cols)) as rec:
        for t in times:
            out[t] = rec.process(src.frame(round(t * FPS))).xyz
    return out


def test_the_reconstructed_surface_is_still_then_ramps_then_still_again() -> None:
    wave = plan_surface(_plan().header, PREROLL_S, depth_mm=50.0)
    assert isinstance(wave, PlannedWave)
    times = [0.25, 0.75, 1.6, 2.2, 2.6, 3.0, 3.4, 6.6, 7.5]
    for prerender in (False, True):
        src = FlumeFrameSource(SimRigSpec(wave=wave), FPS, prerender=prerender)
        src.arm(FPS, 160)
        got = _reconstructed(src, times)
        rms = {}
        for t, xyz in got.items():
            ok = np.isfinite(xyz[..., 2])
            assert ok.mean() > 0.9, (prerender, t)
            truth = wave(xyz[..., 0][ok], xyz[..., 1][ok], t)
            assert np.abs(xyz[..., 2][ok] - truth).max() < 0.25, (prerender, t)  # the planned surface, measured
            rms[t] = float(np.sqrt(np.mean(xyz[..., 2][ok] ** 2)))
        assert rms[0.25] < 0.1 and rms[0.75] < 0.1, rms  # pre-roll, then the front still upstream of the view
        assert rms[6.6] < 0.1 and rms[7.5] < 0.1, rms  # long after the plan's end: still water again
        steady = max(rms[2.6], rms[3.0], rms[3.4])
        assert 0.35 < steady < 0.65, rms  # a 0.75 mm wave: RMS a/√2 ≈ 0.53 mm over the view
        assert rms[1.6] < 0.6 * steady, rms  # still ramping up
        if prerender:
            assert src.frame(round(0.25 * FPS)) is src.frame(round(0.35 * FPS))  # still water replayed
            assert src.frame(round(7.5 * FPS)) is src.frame(round(7.6 * FPS))


def test_a_run_without_a_plan_records_still_water(tmp_path: Path) -> None:
    a = Archive(tmp_path)
    row = record_run(
        a, SimRunRequest("S", None, RecordSettings(duration_s=0.6, fps=20.0, preroll_s=0.2), wavemaker=False)
    )
    d = a.run_dir(row)
    with xr.open_dataset(d / "surface.nc") as ds:
        z = ds["z"].values
    assert np.isfinite(z).mean() > 0.9 and np.nanmax(np.abs(z)) < 0.25  # was a 1.5 mm, 2 Hz wave
    probes = np.loadtxt(d / "probes.csv", delimiter=",", skiprows=1)
    assert np.abs(probes[:, 1:]).max() < 0.3  # probe noise only
    a.close()


def test_a_planned_run_journals_the_water_it_showed(tmp_path: Path) -> None:
    _plan(tmp_path)
    a = Archive(tmp_path / "data")
    row = record_run(
        a,
        SimRunRequest(
            "S", tmp_path / "PLAN.csv", RecordSettings(duration_s=0.3, fps=20.0, preroll_s=0.2), wavemaker=False
        ),
    )
    meta = json.loads((a.run_dir(row) / "run.json").read_text())
    a.close()
    sim = meta["rig"].get("sim_water") or {}
    assert sim.get("type") == "planned" and sim.get("freq_hz") == 1.7 and sim.get("start_t_s") == 0.2, meta["rig"]
