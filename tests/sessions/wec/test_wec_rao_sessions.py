"""sessions/wec/rao.py directly: RAO rows of known regular responses (model and Froude full scale), the table's
order, the refusals in words, and the test a recorded run directory holds (tracks.nc + journal probes + run.json).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from tankside.pipeline.wec.markers import STATUS, MarkerTracks
from tankside.pipeline.wec.rigid_body import rotation_from_angles
from tankside.sessions.archive import run_files as rf
from tankside.sessions.archive.journal import Journal, atomic_write_json
from tankside.sessions.errors import ProductError
from tankside.sessions.wec.rao import RaoTest, rao_row, rao_table, run_test
from tankside.sessions.wec.traces import Trace
from tankside.sessions.wec.tracks_nc import write_tracks

FPS = 50.0
T = np.arange(0, 12.0, 1 / FPS)
DECK = np.array([[-45.0, -30.0, 18.0], [50.0, -25.0, 22.0], [40.0, 35.0, 15.0], [-35.0, 30.0, 25.0]])


def sine(amp: float, freq_hz: float, phase: float = 0.0) -> np.ndarray:
    return amp * np.sin(2 * np.pi * freq_hz * T + phase)


def regular_test(
    motion_amp: float,
    unit: str,
    wave_mm: float,
    wave_hz: float,
    plan_hz: float | None,
    config: str = "",
    name: str = "t1",
) -> RaoTest:
    """Motion and probe sines at ``wave_hz`` (the motion 0.7 rad ahead); ``plan_hz`` None = from the probe."""
    return RaoTest(
        name=name,
        motion=Trace(T, sine(motion_amp, wave_hz, 0.7), unit, "pitch" if unit == "deg" else "heave"),
        probe=Trace(T, sine(wave_mm, wave_hz), "mm", "P1"),
        freq_hz=plan_hz,
        config=config,
    )


def test_pitch_rao_of_a_known_response_at_model_and_full_scale() -> None:
    row = rao_row(regular_test(2.0, "deg", 5.0, 1.0, 1.0, config="c1"), scale=16.0)
    assert row["frequency_from"] == "plan" and row["config"] == "c1" and row["quantity"] == "pitch"
    assert row["motion_amplitude"] == pytest.approx(2.0, rel=1e-6)
    assert row["wave_amplitude_mm"] == pytest.approx(5.0, rel=1e-6)
    assert row["rao"] == pytest.approx(400.0, rel=1e-6) and row["rao_unit"] == "deg/m"  # 2° per 0.005 m
    full = row["full_scale"]
    assert full["freq_hz"] == pytest.approx(0.25) and full["period_s"] == pytest.approx(4.0)  # √16 = 4
    assert full["wave_amplitude_m"] == pytest.approx(0.08)  # 5 mm × 16
    assert full["rao"] == pytest.approx(25.0, rel=1e-6)  # an angle per length: ÷ λ


def test_displacement_rao_is_the_same_at_full_scale_and_the_frequency_can_come_from_the_probe() -> None:
    row = rao_row(regular_test(3.0, "mm", 6.0, 1.3, None))  # no plan frequency: the probe's dominant one
    assert row["frequency_from"] == "probe"
    assert row["freq_hz"] == pytest.approx(1.3, abs=2e-3)
    assert row["rao"] == pytest.approx(500.0, rel=1e-3) and row["rao_unit"] == "mm/m"
    assert row["full_scale"]["rao"] == row["rao"]  # length per length: unchanged


def test_a_window_fits_only_its_part_of_the_trace() -> None:
    t = regular_test(2.0, "deg", 5.0, 1.0, 1.0)
    t.motion.values[T < 6.0] *= 3.0  # a transient before 6 s
    assert rao_row(t)["rao"] > 450.0
    assert rao_row(t, window=(6.0, 12.0))["rao"] == pytest.approx(400.0, rel=1e-6)


def test_the_table_orders_configurations_then_frequencies() -> None:
    tests = [
        regular_test(1.0, "deg", 5.0, 1.5, 1.5, config="b", name="b15"),
        regular_test(1.0, "deg", 5.0, 0.8, 0.8, config="b", name="b08"),
        regular_test(1.0, "deg", 5.0, 1.2, 1.2, config="a", name="a12"),
    ]
    assert [r["test"] for r in rao_table(tests)] == ["a12", "b08", "b15"]
    with pytest.raises(ProductError, match="no tests given"):
        rao_table([])


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda t: setattr(t.probe, "unit", "deg"), r"t1: the wave probe trace is in deg; it must be in mm"),
        (lambda t: setattr(t.motion, "unit", "rad"), r"t1: motion in rad; give an angle in deg"),
        (lambda t: setattr(t, "freq_hz", -1.0), r"t1: wave frequency -1.0 Hz must be > 0 Hz"),
        (lambda t: setattr(t.probe, "values", np.random.default_rng(0).normal(0, 1, T.size)), r"not a regular wave"),
    ],
)
def test_refusals_name_the_test_and_the_value(change: Callable[[RaoTest], object], message: str) -> None:
    t = regular_test(2.0, "deg", 5.0, 1.0, 1.0)
    change(t)
    with pytest.raises(ProductError, match=message):
        rao_row(t)


def test_a_bad_scale_factor_is_refused() -> None:
    with pytest.raises(ProductError, match=r"scale factor 0.0 must be finite and > 0"):
        rao_row(regular_test(2.0, "deg", 5.0, 1.0, 1.0), scale=0.0)


def _run_dir(root: Path, rig: dict[str, object], pitch_deg: float = 2.0, probes: int = 600) -> Path:
    """A run directory laid out as a tracked recording: run.json, journal.jsonl with probe batches, tracks.nc."""
    d = root / "run"
    d.mkdir()
    atomic_write_json(d / rf.RUN_JSON, {"settings": {"fps": FPS, "mode": "raw"}, "rig": rig})
    theta = np.deg2rad(sine(pitch_deg, 1.0))
    xyz = np.array([DECK @ rotation_from_angles(0, float(a), 0).T for a in theta])
    n = DECK.shape[0]
    tracks = MarkerTracks(
        t_s=T.copy(),
        xyz=xyz,
        residual_px=np.zeros((T.size, n)),
        uv=np.full((T.size, 2, n, 2), np.nan),
        status=np.full((T.size, n), STATUS.index("measured"), dtype=np.int8),
        names=[f"M{i}" for i in range(n)],
    )
    write_tracks(d / rf.TRACKS, tracks)
    j = Journal(d / rf.JOURNAL)
    wave = sine(5.0, 1.0)
    for k in range(0, min(probes, T.size), 100):  # batches of 100 samples, two probes (front, back)
        sl = slice(k, min(k + 100, probes, T.size))
        j.write("probe", names=["front", "back"], t=T[sl].tolist(), mm=[[a, 0.5 * a] for a in wave[sl]])
    j.close()
    return d


def test_a_recorded_run_supplies_its_test(tmp_path: Path) -> None:
    d = _run_dir(tmp_path, {"wave_freq_hz": 1.0})
    t = run_test(d, name="run 7", config="no PTO")
    assert t.name == "run 7" and t.config == "no PTO" and t.freq_hz == 1.0
    assert t.probe.name == "front" and t.probe.unit == "mm" and t.probe.t_s.size == 600
    assert t.motion.unit == "deg" and "pitch" in t.motion.name
    row = rao_row(t)
    assert row["rao"] == pytest.approx(400.0, rel=1e-3)  # 2° pitch per 5 mm of wave
    back = rao_row(run_test(d, probe="back"))
    assert back["wave_amplitude_mm"] == pytest.approx(2.5, rel=1e-6) and back["rao"] == pytest.approx(800.0, rel=1e-3)


def test_without_a_plan_frequency_the_probe_gives_it(tmp_path: Path) -> None:
    t = run_test(_run_dir(tmp_path, {}))
    assert t.freq_hz is None
    assert rao_row(t)["freq_hz"] == pytest.approx(1.0, abs=2e-3)


def test_runs_that_hold_no_test_are_refused_in_words(tmp_path: Path) -> None:
    d = _run_dir(tmp_path, {"body": {"motion": "decay"}})
    with pytest.raises(ProductError, match=r"free-decay run .* \(tankside wec decay\)"):
        run_test(d)
    with pytest.raises(ProductError, match=r"no probe 'side' \(has \['front', 'back'\]\)"):
        run_test(d, probe="side")
    (d / rf.TRACKS).unlink()
    with pytest.raises(ProductError, match=r"no tracks.nc yet; track the markers first"):
        run_test(d)
    (tmp_path / "few").mkdir()
    few = _run_dir(tmp_path / "few", {}, probes=5)
    with pytest.raises(ProductError, match=r"the run holds 5 probe samples"):
        run_test(few)
