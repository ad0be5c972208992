"""`compare_traces` lag search over the whole overlap of two clocks, angle unwrapping, and how sure the lag is."""

from __future__ import annotations

import numpy as np
import pytest
from tankside.pipeline.errors import WecError
from tankside.pipeline.waves.spectra import jonswap_spectrum, random_phase_series
from tankside.pipeline.wec.motion_compare import compare_traces, find_lag


def _sea(duration_s: float, fs: float, seed: int = 4) -> tuple[np.ndarray, np.ndarray]:
    f = np.linspace(0.2, 3.0, 400)
    return random_phase_series(f, jonswap_spectrum(f, 40.0, 1.4), duration_s, fs, seed)


def test_reference_clock_starting_35_s_later() -> None:
    """QTM started 35 s after the stereo clock: the same motion is at t_q = t_s − 35 (overlap 25 s of 60)."""
    t, x = _sea(100.0, 200.0)  # the true motion, 200 Hz
    ts = np.arange(0, 60, 0.02)  # stereo clock 0..60 s at 50 Hz
    s = np.interp(ts, t, x) + np.random.default_rng(0).normal(0, 0.05, ts.size)
    tq = np.arange(0, 60, 0.01)  # QTM clock 0..60 s at 100 Hz = stereo 35..95 s
    q = np.interp(tq + 35.0, t, x)
    est = find_lag(tq, q, ts, s)
    assert est.lag_s == pytest.approx(35.0, abs=0.003) and est.confidence == "sure"
    assert est.correlation > 0.99 and est.overlap_s == pytest.approx(25.0, abs=0.1)
    assert est.runner_up_correlation is not None and est.runner_up_correlation < 0.6
    c = compare_traces(tq, q, ts, s)
    assert c.lag_s == pytest.approx(35.0, abs=0.003) and c.rmse == pytest.approx(0.05, rel=0.15)


def test_yaw_across_180_deg_is_unwrapped() -> None:
    """A body yawing 170° ± 25°: QTM writes −180..180, so its trace jumps by 360° at every crossing; the stereo
    body's yaw counts from its first pose and does not wrap."""
    ts = np.arange(0, 30, 0.02)
    tq = np.arange(0, 30, 0.01)
    truth = lambda t: 170 + 25 * np.sin(2 * np.pi * 0.2 * t) + 5 * np.sin(2 * np.pi * 0.53 * t)  # noqa: E731
    wrap = lambda a: (a + 180) % 360 - 180  # noqa: E731
    q = wrap(truth(tq))
    s = truth(ts) - truth(0.0) + np.random.default_rng(1).normal(0, 0.05, ts.size)
    plain = compare_traces(tq, q, ts, s, remove_offset=True)  # as before: a wrong lag or tens of degrees RMSE
    assert not (abs(plain.lag_s) < 0.003 and plain.rmse < 1.0)
    c = compare_traces(tq, q, ts, s, remove_offset=True, period=360.0)
    assert c.unwrapped and abs(c.lag_s) < 0.003 and c.rmse == pytest.approx(0.05, rel=0.15)
    assert c.offset == pytest.approx(-truth(0.0), abs=0.02)
    turned = compare_traces(tq, q, ts, wrap(s + truth(0.0)) + 720, period=360.0)  # S wrapped, two turns off
    assert abs(turned.lag_s) < 0.003 and turned.rmse < 0.1 and turned.period_shift == 720


def test_periodic_trace_lag_is_reported_ambiguous() -> None:
    tq = np.arange(0, 30, 0.01)
    ts = np.arange(0, 30, 0.02)
    q = 5 * np.sin(2 * np.pi * 0.5 * tq)
    s = 5 * np.sin(2 * np.pi * 0.5 * (ts - 0.3))
    est = find_lag(tq, q, ts, s)
    assert est.confidence == "ambiguous" and est.lag_s == pytest.approx(0.3, abs=0.002)
    assert any(abs(c - 2.3) < 0.02 for c in est.candidates_s)  # one period (2 s) on


def test_traces_of_different_motions_are_refused() -> None:
    t, x = _sea(60.0, 100.0, seed=1)
    _, y = _sea(60.0, 100.0, seed=2)
    with pytest.raises(WecError, match=r"do not show one motion: their best correlation is 0\.\d+ .* below 0\.5"):
        compare_traces(t, x, t, y)
