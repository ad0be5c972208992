"""Simulated flume cameras: the sensor reacts to exposure, gain, focus; bounds; trigger; LED sync check.

Binning 4 (512×384) keeps the renders cheap; the LED sync check uses binning 2.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Iterator

import numpy as np
import pytest
from tankside.drivers.base import DeviceState
from tankside.drivers.cameras.flume_source import FlumeSource
from tankside.drivers.cameras.pairing import FramePairer
from tankside.drivers.cameras.sim import SimCamera, sim_pair
from tankside.drivers.cameras.trigger import SoftwareTrigger
from tankside.drivers.errors import DeviceStopped, SettingOutOfBounds
from tankside.pipeline.camsetup.focus import focus_metric
from tankside.pipeline.camsetup.ledclock import decode, inter_camera_offset
from tankside.pipeline.flume.surfaces import RegularWave

B = 4
GRID_ROI = (100, 60, 300, 200)  # the dot grid at binning 4


@pytest.fixture(scope="module")
def source() -> FlumeSource:
    return FlumeSource(phases=8)


@pytest.fixture()
def cams(source: FlumeSource) -> Iterator[list[SimCamera]]:
    cs = sim_pair(source=source, trigger=SoftwareTrigger(rate_hz=None))
    for c in cs:
        c.configure(binning=B)
    yield cs
    for c in cs:
        c.close()


def signal(cam: SimCamera, t: float = 0.0, **changes: float) -> np.ndarray:
    s = cam.configure(**changes)
    return cam.expose(t, s).astype(np.float64)


def test_describe_and_readback(cams: list[SimCamera]) -> None:
    info = cams[0].describe()
    assert info.sensor_size == (2048, 1536) and "Mono12" in info.pixel_formats
    s = cams[0].settings()
    assert s.roi == (0, 0, 512, 384) and s.binning == B


def test_brightness_scales_with_exposure_times_gain(cams: list[SimCamera]) -> None:
    c = cams[0]
    base = signal(c, exposure_us=3000, gain_db=6).mean() - 2.0
    longer = signal(c, exposure_us=6000, gain_db=6).mean() - 2.0
    more_gain = signal(c, exposure_us=3000, gain_db=6 + 20 * np.log10(2)).mean() - 2.0
    assert longer / base == pytest.approx(2.0, rel=0.02)
    assert more_gain / base == pytest.approx(2.0, rel=0.02)


def test_saturation_clips_at_full_scale(cams: list[SimCamera]) -> None:
    c = cams[0]
    x, y, w, h = GRID_ROI  # the dots (the LED clock is meant to saturate at long exposures)
    assert (signal(c, exposure_us=6000, gain_db=10)[y : y + h, x : x + w] >= 255).mean() < 0.001
    bright = signal(c, exposure_us=20000, gain_db=24)
    assert bright.max() == 255 and (bright >= 255).mean() > 0.5
    assert signal(c, pixel_format="Mono12", exposure_us=20000).max() == 4095


def test_noise_grows_with_gain_at_equal_brightness(cams: list[SimCamera]) -> None:
    c = cams[0]

    def noise(exposure_us: float, gain_db: float) -> tuple[float, float]:
        a, b = signal(c, 0.0, exposure_us=exposure_us, gain_db=gain_db), signal(c, 0.0)
        return float(np.std(a - b) / np.sqrt(2)), float(a.mean())

    n_low, m_low = noise(8000, 0)
    n_high, m_high = noise(8000 / 10 ** (18 / 20), 18)
    assert m_high == pytest.approx(m_low, rel=0.02)
    assert n_high > 2.5 * n_low


def test_focus_metric_falls_monotonically_with_defocus(cams: list[SimCamera]) -> None:
    c = cams[0]
    best = c.source.best_focus_mm[0]
    values = []
    for rel in (0.0, 0.01, 0.03, 0.06, 0.12):
        img = signal(c, focus_mm=best * (1 + rel))
        values.append(focus_metric(img, roi=GRID_ROI))
    assert all(a > b for a, b in itertools.pairwise(values)), values
    near = focus_metric(signal(c, focus_mm=best * 0.94), roi=GRID_ROI)
    assert near == pytest.approx(values[3], rel=0.15)  # symmetric about best focus


def test_exposure_integrates_the_moving_surface() -> None:
    """Motion blur: a long exposure is the mean of the scene over the exposure, not one instant."""
    src = FlumeSource(surface=RegularWave(amplitude_mm=20.0, freq_hz=2.0), phases=8)
    long = src.integrate(0, B, 0.1, 0.12)
    instants = [src.at(0, B, 0.1 + 0.12 * (j + 0.5) / 40) for j in range(40)]
    start = src.at(0, B, 0.1)
    assert np.abs(long - np.mean(instants, axis=0)).max() < 0.12 * np.abs(long - start).max()
    assert np.abs(long - start).max() > 10.0  # the dots moved during the exposure
    assert focus_metric(long, roi=GRID_ROI) < focus_metric(start, roi=GRID_ROI)


def test_out_of_bounds_settings_are_refused_and_nothing_changes(cams: list[SimCamera]) -> None:
    c = cams[0]
    before = c.configure(exposure_us=5000, gain_db=3)
    with pytest.raises(SettingOutOfBounds, match=r"exposure_us 2e\+06 µs exceeds the maximum 1e\+06 µs"):
        c.configure(exposure_us=2e6)
    with pytest.raises(SettingOutOfBounds, match="gain_db 30 dB exceeds the maximum 24 dB"):
        c.configure(exposure_us=1000, gain_db=30)
    with pytest.raises(SettingOutOfBounds, match="exceeds the maximum 9500 µs at 100 Hz"):
        c.configure(frame_rate_hz=100, exposure_us=20000)
    with pytest.raises(SettingOutOfBounds, match="ROI"):
        c.configure(roi=(400, 0, 200, 100))
    assert c.settings() == before


def test_trigger_mode_pairs_by_trigger_count(cams: list[SimCamera]) -> None:
    trig = cams[0].trigger
    assert isinstance(trig, SoftwareTrigger)
    for c in cams:
        c.configure(trigger_mode="on", exposure_us=1000)
        c.start()
    pairer = FramePairer(("cam0", "cam1"))
    pairs = []
    try:
        for _ in range(5):
            trig.fire()
            for c in reversed(cams):  # arrival order does not matter
                f = c.grab(2.0)
                assert f is not None
                p = pairer.add(f)
                if p:
                    pairs.append(p)
    finally:
        for c in cams:
            c.stop_acquisition()
    counts = [(a.trigger_count, b.trigger_count) for a, b in pairs]
    assert counts == [(k, k) for k in range(1, 6)]
    assert all(abs(a.timestamp_s - b.timestamp_s) < 1e-9 for a, b in pairs)
    assert cams[0].statistics().delivered == 5 and cams[0].statistics().dropped == 0


def test_unread_frames_overflow_and_are_counted_dropped(cams: list[SimCamera]) -> None:
    c = cams[0]
    c.configure(trigger_mode="on", exposure_us=500)
    c.start()
    try:
        for _ in range(7):
            c.trigger.fire()  # type: ignore[attr-defined]
            time.sleep(0.06)
        time.sleep(0.3)
        got = [c.grab(0.2) for _ in range(7)]
    finally:
        c.stop_acquisition()
    counts = [f.trigger_count for f in got if f is not None]
    st = c.statistics()
    assert counts == [4, 5, 6, 7]  # the host buffer holds 4 frames: the oldest were overwritten
    assert st.delivered == 7 and st.dropped == 3


def test_free_run_rate_and_statistics(cams: list[SimCamera]) -> None:
    c = cams[0]
    c.configure(frame_rate_hz=20, exposure_us=2000)
    c.start()
    try:
        frames = [c.grab(1.0) for _ in range(8)]
    finally:
        c.stop_acquisition()
    ts = [f.timestamp_s for f in frames if f is not None]
    assert len(ts) == 8
    assert np.median(np.diff(ts)) == pytest.approx(0.05, abs=0.002)
    assert [f.frame_id for f in frames if f] == list(range(frames[0].frame_id, frames[0].frame_id + 8))


def test_led_clock_sync_check_sees_the_trigger_delay(source: FlumeSource) -> None:
    trig = SoftwareTrigger(rate_hz=None)
    a = SimCamera("cam0", 0, source, trig)
    b = SimCamera("cam1", 1, source, trig, trigger_delay_s=0.003)
    for cam in (a, b):
        cam.configure(binning=2, exposure_us=200, gain_db=10)
    offsets = []
    for k in range(4):
        t = trig.epoch_s + 10.0 + 0.137 * k + 0.0001
        ra = decode(a.expose(t, a.settings()), source.led_centres(0, 2), radius_px=1.5)
        rb = decode(b.expose(t + b.trigger_delay_s, b.settings()), source.led_centres(1, 2), radius_px=1.5)
        assert ra.time_s == pytest.approx((10.0 + 0.137 * k) % 64, abs=0.0011)
        offsets.append(inter_camera_offset(ra, rb))
    assert np.allclose(offsets, 0.003, atol=0.0011)


def test_emergency_stop_halts_and_blocks_until_rearm(cams: list[SimCamera]) -> None:
    c = cams[0]
    c.start()
    assert c.grab(2.0) is not None
    c.stop()
    assert c.state == DeviceState.STOPPED and not c.acquiring
    with pytest.raises(DeviceStopped):
        c.configure(exposure_us=1000)
    c.rearm()
    assert c.configure(exposure_us=1000).exposure_us == 1000
