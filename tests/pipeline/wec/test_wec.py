"""WEC analyses: free decay (Table 4.2 style), RAO (eq. 4.10), power (eq. 4.11–4.13), Froude scaling,
sea states (Table 4.1), reference comparison (eq. 4.5–4.7)."""

from __future__ import annotations

import numpy as np
import pytest
from tankside.pipeline.errors import WecError
from tankside.pipeline.waves.spectra import spectral_moment
from tankside.pipeline.wec.analysis import (
    critical_damping,
    dominant_frequency,
    free_decay,
    froude_scale,
    instantaneous_power,
    mean_power,
    pitch_rao,
    pto_damping,
    sea_state,
    sea_state_spectrum,
)
from tankside.pipeline.wec.motion_compare import align_space, compare_traces
from tankside.pipeline.wec.rigid_body import rotation_from_angles


def decay_trace(zeta: float, fn: float, noise: float = 0.0, offset: float = 3.0, seed: int = 0, fs: float = 100.0):
    t = np.arange(0, 30, 1 / fs)
    wn = 2 * np.pi * fn
    x = offset + 10.0 * np.exp(-zeta * wn * t) * np.cos(wn * np.sqrt(1 - zeta**2) * t + 0.4)
    return t, x + np.random.default_rng(seed).normal(0, noise, t.size)


@pytest.mark.parametrize(("zeta", "fn"), [(0.136, 0.72), (0.089, 0.70), (0.03, 1.1), (0.2, 0.5)])
@pytest.mark.parametrize("noise", [0.0, 0.02])
def test_free_decay_recovers_damping_and_frequency(zeta: float, fn: float, noise: float) -> None:
    t, x = decay_trace(zeta, fn, noise)
    r = free_decay(t, x)
    assert abs(r.damping_ratio / zeta - 1) < 0.01
    assert abs(r.natural_frequency_hz / fn - 1) < 0.01
    assert abs(r.damped_frequency_hz / (fn * np.sqrt(1 - zeta**2)) - 1) < 0.01
    assert r.peaks_used >= 3


def test_decay_critical_and_pto_damping_table_4_2() -> None:
    c_c = critical_damping(1.4533, 62.4)  # the thesis' fender: I = 1.4533 kg m², k = 62.4 N m/rad
    assert c_c == pytest.approx(2 * np.sqrt(1.4533 * 62.4))
    res = {
        name: free_decay(*decay_trace(z, 0.71), inertia=1.4533, stiffness=62.4)
        for name, z in (("6 holes", 0.136), ("no PTO", 0.089))
    }
    assert res["6 holes"].critical_damping == pytest.approx(c_c)
    assert res["6 holes"].damping == pytest.approx(0.136 * c_c, rel=0.01)
    pto = pto_damping(res, "no PTO")
    assert pto["6 holes"]["pto_damping_ratio"] == pytest.approx(0.047, abs=0.002)
    assert pto["6 holes"]["pto_damping"] == pytest.approx(0.047 * c_c, rel=0.05)
    assert pto["no PTO"]["pto_damping_ratio"] == 0.0
    with pytest.raises(WecError, match="reference test"):
        pto_damping(res, "5 holes")


def test_decay_refuses_what_it_cannot_measure() -> None:
    t = np.arange(0, 10, 0.01)
    with pytest.raises(WecError, match="extrema"):
        free_decay(t, np.exp(-t))  # no oscillation
    with pytest.raises(WecError, match="constant"):
        free_decay(t, np.ones_like(t))
    with pytest.raises(WecError, match="both inertia"):
        free_decay(*decay_trace(0.1, 0.7), inertia=1.0)
    with pytest.raises(WecError, match="> 0"):
        critical_damping(-1.0, 62.4)
    with pytest.raises(WecError, match="not a free decay"):
        free_decay(t, np.exp(0.2 * t) * np.cos(2 * np.pi * t))
    with pytest.raises(WecError, match="swings do not shrink"):
        free_decay(t, np.exp(0.2 * t) * np.cos(2 * np.pi * t), start_s=0.0)


def test_pitch_rao_eq_4_10() -> None:
    t = np.arange(0, 64, 0.01)
    pitch = np.deg2rad(5.0) * np.cos(2 * np.pi * 0.7 * t - 1.0)
    eta = 17.5 * np.cos(2 * np.pi * 0.7 * t)  # mm
    r = pitch_rao(t, pitch, t, eta, 0.7, window=(10.0, 50.0))
    assert r["pitch_amplitude_deg"] == pytest.approx(5.0, rel=1e-6)
    assert r["rao_deg_per_m"] == pytest.approx(5.0 / 0.0175, rel=1e-6)


def test_power_eq_4_13_and_froude_scaling() -> None:
    t = np.arange(0, 40, 0.005)
    A, w, c, k = 0.1, 2 * np.pi * 0.6, 0.876, 62.4
    th = A * np.sin(w * t)
    p = instantaneous_power(t, th, c, k)
    win = (5.0, 5.0 + 10 / 0.6)  # ten whole periods: the spring term averages out
    assert mean_power(t, p, win) == pytest.approx(c * A**2 * w**2 / 2, rel=1e-3)
    assert mean_power(t, instantaneous_power(t, th, c), win) == pytest.approx(c * A**2 * w**2 / 2, rel=1e-3)
    # Model damping 0.876 N m s/rad is 2.8e4 at full scale (thesis §4.4.3): λ^4.5.
    assert froude_scale(0.876, "rotational_damping", 10) == pytest.approx(2.77e4, rel=0.01)
    assert froude_scale(1.0, "power", 10) == pytest.approx(10**3.5)
    with pytest.raises(WecError, match="window"):
        mean_power(t, p, (30.0, 50.0))
    with pytest.raises(WecError, match="unknown quantity"):
        froude_scale(1.0, "speed", 10)


def test_sea_states_table_4_1() -> None:
    s = sea_state(0.15, 3.501, 10)
    assert s["hs_model_m"] == pytest.approx(0.015) and s["tp_model_s"] == pytest.approx(1.107, abs=1e-3)
    f = np.linspace(0.05, 5.0, 800)
    S = sea_state_spectrum(f, s["hs_model_m"], s["tp_model_s"])
    assert 4 * np.sqrt(spectral_moment(f, S, 0)) == pytest.approx(15.0, rel=1e-9)  # mm
    assert f[np.argmax(S)] == pytest.approx(1 / 1.107, abs=0.01)


def test_compare_eq_4_5_to_4_7_with_lag() -> None:
    tq = np.arange(0, 20, 0.01)  # Qualisys at 100 Hz
    q = 20 + 5 * np.sin(2 * np.pi * 0.3 * tq)
    ts = np.arange(0.5, 19, 0.02)  # stereo at 50 Hz, 0.137 s late, noisy
    noise = np.random.default_rng(1).normal(0, 0.04, ts.size)
    s = 20 + 5 * np.sin(2 * np.pi * 0.3 * (ts - 0.137)) + noise
    c = compare_traces(tq, q, ts, s)
    assert c.lag_s == pytest.approx(0.137, abs=0.002)
    qa = 20 + 5 * np.sin(2 * np.pi * 0.3 * (c.t_s - c.lag_s))
    pct = np.abs(qa - c.measured) / qa * 100
    assert c.mean_percent_difference == pytest.approx(pct.mean(), rel=0.02)
    assert c.sd_percent_difference == pytest.approx(pct.std(ddof=1), rel=0.05)
    assert c.rmse == pytest.approx(0.04, rel=0.1)
    fixed = compare_traces(tq, q, ts, s, lag_s=0.0)
    assert fixed.rmse > 5 * c.rmse  # the lag matters
    far = compare_traces(tq, q, ts + 100, s)  # clocks 100 s apart: found over the whole overlap of the two
    assert far.lag_s == pytest.approx(100.137, abs=0.002) and far.lag is not None
    assert far.lag.confidence == "ambiguous"  # a pure sine fits a period (3.33 s) either way: said, not hidden
    assert np.allclose(np.diff(far.lag.candidates_s), 1 / 0.3, atol=0.03)
    with pytest.raises(WecError, match="overlap"):
        compare_traces(tq, q, ts + 100, s, max_lag_s=10.0)


def test_align_space_recovers_the_transform() -> None:
    rng = np.random.default_rng(2)
    ref = rng.normal(0, 100, (50, 3, 3))
    R = rotation_from_angles(0.1, 0.2, -0.3)
    meas = ref @ R.T + [1.0, 2.0, 3.0]
    meas[5, 1] = np.nan
    R2, t2, rms = align_space(ref, meas)
    assert np.allclose(R2, R) and np.allclose(t2, [1, 2, 3]) and rms < 1e-9


@pytest.mark.parametrize("f", [0.3, 0.72, 1.3])
def test_dominant_frequency(f: float) -> None:
    t = np.arange(0, 12, 0.01)
    x = 3 * np.sin(2 * np.pi * f * t + 0.4) + np.random.default_rng(1).normal(0, 0.05, t.size) + 0.1 * t
    assert dominant_frequency(t, x) == pytest.approx(f, rel=2e-4)
    with pytest.raises(WecError, match="no harmonic above 60 Hz"):
        dominant_frequency(t, x, fmin_hz=60.0)  # above the 50 Hz Nyquist frequency
