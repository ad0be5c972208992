"""Dispersion, reflection arrival times (thesis eq. 2.26–2.33), superposition and 3x3 repair."""

from __future__ import annotations

import numpy as np
import pytest
from tankside.pipeline.errors import AnalysisError
from tankside.pipeline.waves.dispersion import G_MM_S2, group_celerity, phase_celerity, shallow_celerity, wavenumber
from tankside.pipeline.waves.reflection import neighbourhood_repair, phase_aligned_superposition, reflection_times


def test_dispersion_limits_and_relation() -> None:
    f = np.array([0.3, 1.0, 2.0, 5.0])
    k = wavenumber(f, 50.0)
    assert np.allclose((2 * np.pi * f) ** 2, G_MM_S2 * k * np.tanh(k * 50.0), rtol=1e-12)
    # shallow limit: c -> sqrt(g h); deep limit: c -> g / omega, c_g -> c / 2
    assert phase_celerity(0.01, 50.0) == pytest.approx(float(shallow_celerity(50.0)), rel=1e-3)
    assert phase_celerity(5.0, 2000.0) == pytest.approx(G_MM_S2 / (2 * np.pi * 5.0), rel=1e-9)
    assert group_celerity(5.0, 2000.0) == pytest.approx(0.5 * float(phase_celerity(5.0, 2000.0)), rel=1e-9)
    assert float(shallow_celerity(50.0)) == pytest.approx(700.4, abs=0.5)  # eq. 2.26
    with pytest.raises(AnalysisError, match="depth -5"):
        wavenumber(1.0, -5.0)


def test_thesis_reflection_times_with_shallow_celerity() -> None:
    rt = reflection_times(1530.0, 0.0, 1200.0, 50.0, 2.0, celerity="shallow", record_s=5.0)
    assert rt.celerity_mm_s == pytest.approx(700.4, abs=0.5)
    assert rt.t_ref_s == pytest.approx(2.66, abs=0.01)  # eq. 2.31 (thesis rounds to 2.7 s)
    assert rt.t_full_s == pytest.approx(4.37, abs=0.01)  # eq. 2.32 (≈ 4.4 s)
    assert rt.reflected_fraction == pytest.approx(0.47, abs=0.01)  # eq. 2.33 (≈ 0.46)
    assert rt.window_s == pytest.approx((1200.0 / 700.4 + 0.5, rt.t_ref_s), abs=0.01)


def test_group_celerity_window_is_later_and_bad_roi_refused() -> None:
    g = reflection_times(1530.0, 0.0, 1200.0, 50.0, 2.0)
    s = reflection_times(1530.0, 0.0, 1200.0, 50.0, 2.0, celerity="shallow")
    assert g.celerity_mm_s < s.celerity_mm_s and g.t_ref_s > s.t_ref_s
    with pytest.raises(AnalysisError, match=r"ROI 0\.\.1600 mm must lie inside the flume 0\.\.1530 mm"):
        reflection_times(1530.0, 0.0, 1600.0, 50.0, 2.0)


def test_superposition_keeps_incident_amplitude_and_attenuates_a_late_packet() -> None:
    fs, f = 100.0, 2.0
    t = np.arange(500) / fs
    inc = np.cos(2 * np.pi * f * t)
    late = 0.5 * np.cos(2 * np.pi * f * t + 1.0) * (t > 3.0)
    out = phase_aligned_superposition((inc + late)[:, None, None], fs, f, copies=3)[:, 0, 0]
    assert np.all(np.isnan(out[-100:]))
    assert np.allclose(out[:150], inc[:150], atol=1e-12)  # before the packet: unchanged
    # a packet present in one of three copies is cut to a third
    n = 220  # n + 2D > 300 but n + D < 300: only the last copy sees the packet
    assert out[n] - inc[n] == pytest.approx(late[n + 100] / 3.0, abs=1e-12)
    with pytest.raises(AnalysisError, match=r"copies 4 outside 1\.\.3"):
        phase_aligned_superposition(inc[:, None, None], fs, f, copies=4)


def test_neighbourhood_repair_replaces_spikes_and_holes_and_flags_them() -> None:
    y, x = np.mgrid[0:9, 0:12]
    eta = np.broadcast_to(0.1 * x + 0.05 * y, (3, 9, 12)).copy()
    truth = eta.copy()
    eta[1, 4, 5] = 9.0  # glare spike
    eta[2, 6, 6] = np.nan  # missing dot
    out, rep = neighbourhood_repair(eta, threshold_mm=0.5)
    assert rep[1, 4, 5] and rep[2, 6, 6] and rep.sum() == 2
    assert out[1, 4, 5] == pytest.approx(truth[1, 4, 5], abs=1e-9)  # linear field: mean is exact
    assert out[2, 6, 6] == pytest.approx(truth[2, 6, 6], abs=1e-9)
