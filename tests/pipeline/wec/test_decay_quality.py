"""`free_decay` returns numbers only for a clean free decay: records that are not one (a person standing up and
sitting down) and decays sunk in noise are refused with the figures measured; start and prominence are found."""

from __future__ import annotations

import numpy as np
import pytest
from tankside.pipeline.wec.analysis import DecayRefused, free_decay, noise_rms


def _smoothstep(t: np.ndarray, t0: float, dur: float) -> np.ndarray:
    u = np.clip((t - t0) / dur, 0, 1)
    return 0.5 - 0.5 * np.cos(np.pi * u)


def _decay(
    zeta: float, fn: float, amp: float = 5.0, noise: float = 0.0, hold_s: float = 0.0, seed: int = 0, drift: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0, 40, 0.01)
    wn = 2 * np.pi * fn
    tr = np.clip(t - hold_s, 0, None)  # held displaced until hold_s, then released
    x = amp * np.exp(-zeta * wn * tr) * np.cos(wn * np.sqrt(1 - zeta**2) * tr) + drift * np.sin(2 * np.pi * 0.03 * t)
    return t, x + np.random.default_rng(seed).normal(0, noise, t.size)


def test_person_standing_up_and_sitting_down_is_refused() -> None:
    """Head height of a person (mm): sit, stand, sit, stand, sit, with sway and sensor noise."""
    t = np.arange(0, 25, 0.01)
    z = 820 + 450 * (
        _smoothstep(t, 4, 1.6) - _smoothstep(t, 10.5, 1.9) + _smoothstep(t, 15, 1.4) - _smoothstep(t, 19.2, 2.1)
    )
    z = z + 3 * np.sin(2 * np.pi * 0.9 * t) + np.random.default_rng(3).normal(0, 1.5, t.size)
    with pytest.raises(DecayRefused) as e:
        free_decay(t, z)
    msg = str(e.value)
    assert msg.startswith("not a free decay:")
    assert "the swings do not shrink (last range 99% of the first, limit 90%)" in msg
    assert "half-periods vary by 28% (limit 15%: one frequency)" in msg
    assert e.value.quality is not None and e.value.quality.noise_rms == pytest.approx(1.5, rel=0.1)
    with pytest.raises(DecayRefused, match=r"1 extrema with prominence ≥ 2\d\.\d+ found above the noise floor"):
        free_decay(t, 820 + 450 * (_smoothstep(t, 5, 1.6) - _smoothstep(t, 12, 1.9)) + 4 * np.sin(2 * np.pi * t))


def test_noisy_decay_uses_the_swings_above_the_noise_floor() -> None:
    """ζ 0.05, f_n 0.7 Hz, 5 mm, noise 5 % of the amplitude and a slow drift: the tail is noise, left out."""
    t, x = _decay(0.05, 0.7, noise=0.25, drift=0.5)
    r = free_decay(t, x)
    assert r.damping_ratio == pytest.approx(0.05, rel=0.08) and r.natural_frequency_hz == pytest.approx(0.7, rel=0.005)
    q = r.quality
    assert q is not None and q.dropped_extrema >= 1 and q.smallest_range_to_noise >= 10
    assert q.noise_rms == pytest.approx(0.25, rel=0.1) and q.zeta_uncertainty < 0.05 and q.prominence_auto
    assert 0 < r.as_dict()["quality"]["envelope_r2"] <= 1  # type: ignore[index]


@pytest.mark.parametrize("noise", [0.5, 1.0])
def test_decay_sunk_in_noise_is_refused(noise: float) -> None:
    t, x = _decay(0.05, 0.7, noise=noise)
    with pytest.raises(DecayRefused, match=r"not a free decay: .*(uncertain by ±\d+%|extrema)") as e:
        free_decay(t, x)
    assert f"noise RMS {noise_rms(x):.3g}" in str(e.value)


def test_release_after_a_hold_is_found() -> None:
    """Held displaced for 3 s, then released: the start is found at the release, no --start needed."""
    t, x = _decay(0.05, 0.7, hold_s=3.0, noise=0.02)
    r = free_decay(t, x)
    assert r.damping_ratio == pytest.approx(0.05, rel=0.01) and r.natural_frequency_hz == pytest.approx(0.7, rel=0.002)
    assert r.quality is not None and r.quality.start_auto and 2.9 < r.quality.start_s < 3.8
    assert r.peak_t_s[0] >= 3.0


def test_given_start_and_prominence_are_kept() -> None:
    t, x = _decay(0.08, 0.9, noise=0.01)
    r = free_decay(t, x, start_s=2.0, min_prominence=0.3)
    assert r.quality is not None and not r.quality.start_auto and not r.quality.prominence_auto
    assert r.quality.start_s == 2.0 and r.quality.prominence == 0.3 and r.peak_t_s[0] >= 2.0
    assert r.damping_ratio == pytest.approx(0.08, rel=0.01)
