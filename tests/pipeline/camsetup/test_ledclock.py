"""LED binary clock: rendered clocks decode to the time they show; smeared or dark clocks are refused."""

from __future__ import annotations

import numpy as np
import pytest
from tankside.pipeline.camsetup.ledclock import LedClockError, centres_in_roi, decode, inter_camera_offset
from tankside.pipeline.flume.ledclock import LedClock, led_mask, lit_fractions


def render(t_s: float, exposure_s: float = 0.0, noise: float = 2.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    clock = LedClock(peak_dn=180.0)
    img = np.full((60, 400), 20.0, np.float32)
    centres = centres_in_roi((8, 20, 384, 20), clock.n_leds)
    clock.draw(img, centres, lit_fractions(t_s, exposure_s), sigma_px=2.5)
    img += np.random.default_rng(seed).normal(0, noise, img.shape).astype(np.float32)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8), centres


def test_led_mask_matches_the_firmware_layout() -> None:
    assert led_mask(12.345) == 345 | (12 << 10)
    assert led_mask(64.001) == 1  # seconds wrap at 2**6


@pytest.mark.parametrize("t", [0.001, 1.5, 7.999, 33.372, 63.5])
def test_decode_rendered_clock(t: float) -> None:
    img, centres = render(t, seed=int(t * 1000))
    r = decode(img, centres)
    assert r.seconds == int(t) % 64 and r.milliseconds == round((t % 1) * 1000)
    assert r.time_s == pytest.approx(t % 64, abs=1e-9)
    assert r.margin_dn > 30


def test_short_exposure_inside_one_millisecond_decodes_exactly() -> None:
    img, centres = render(5.2104, exposure_s=0.0004)
    assert decode(img, centres).milliseconds == 210


def test_offset_between_two_cameras_wraps_over_the_seconds_field() -> None:
    a = decode(*render(63.998))
    b = decode(*render(0.003))
    assert inter_camera_offset(a, b) == pytest.approx(0.005, abs=1e-9)
    assert inter_camera_offset(b, a) == pytest.approx(-0.005, abs=1e-9)


def test_dark_clock_and_bad_centres_are_refused() -> None:
    img = np.full((60, 400), 20, np.uint8)
    centres = centres_in_roi((8, 20, 384, 20), 16)
    with pytest.raises(LedClockError, match="contrast"):
        decode(img, centres)
    with pytest.raises(LedClockError, match="outside"):
        decode(img, centres + 1000)
    with pytest.raises(LedClockError, match="expected 16"):
        decode(img, centres[:5])


def test_lit_fractions_integrate_over_the_exposure() -> None:
    f = lit_fractions(2.0005, 0.001)  # half in ms 0, half in ms 1
    assert f[0] == pytest.approx(0.5) and f[1:10].sum() == 0 and f[11] == pytest.approx(1.0)
