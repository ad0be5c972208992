"""Hardware-trigger pacing by the firmware simulator: sim cameras on Line0 take one frame per board pulse.

The real firmware runs on a pty (``SerialLink("sim")``); one link carries the trigger commands and the
:class:`BoardTrigger` polling (no second link to the port).  Binning 4 (512×384) keeps renders cheap.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest
from tankside.drivers.cameras.base import GrabbedFrame
from tankside.drivers.cameras.flume_source import FlumeSource
from tankside.drivers.cameras.pairing import FramePairer
from tankside.drivers.cameras.sim import SimCamera, sim_pair
from tankside.drivers.cameras.trigger import BoardTrigger, start_board_train, stop_board_train
from tankside.drivers.errors import CameraError, DriverError
from tankside.drivers.serial_link import SerialLink

N = 12
FPS = 10.0


@pytest.fixture()
def link(simulator: None) -> Iterator[SerialLink]:
    lk = SerialLink("sim", watchdog_ms=0)
    lk.open()
    yield lk
    lk.close()


@pytest.fixture(scope="module")
def source() -> FlumeSource:
    return FlumeSource(phases=4)


def _collect(cams: list[SimCamera], want: int, timeout_s: float) -> dict[str, list[GrabbedFrame]]:
    got: dict[str, list[GrabbedFrame]] = {c.name: [] for c in cams}
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and any(len(v) < want for v in got.values()):
        for c in cams:
            f = c.grab(0.02)
            if f is not None:
                got[c.name].append(f)
    return got


def test_n_board_pulses_give_n_paired_frames(link: SerialLink, source: FlumeSource) -> None:
    trig = BoardTrigger(link, rate_hz=FPS)
    cams = sim_pair(source=source, trigger=trig)
    try:
        for c in cams:
            s = c.configure(binning=4, trigger_mode="on", trigger_source="Line0", exposure_us=2000)
            assert s.trigger_mode == "on" and s.trigger_source == "Line0"
            c.start()
        assert trig.wait_polled(2)
        actual = start_board_train(link, FPS, width_us=1000, max_pulses=N)
        assert actual == pytest.approx(FPS, rel=1e-3)
        got = _collect(cams, N, timeout_s=N / FPS + 5.0)
        assert link.status().trigger_pulses == N  # the board stopped after N pulses
        time.sleep(3 / FPS)
        for c in cams:  # nothing more arrives: one frame per pulse, never free-running
            assert c.grab(0.05) is None
        pairer = FramePairer([c.name for c in cams])
        pairs = []
        for name, frames in got.items():
            assert [f.trigger_count for f in frames] == list(range(1, N + 1)), name
            assert len({f.frame_id for f in frames}) == N
        for a, b in zip(got["cam0"], got["cam1"], strict=True):
            assert pairer.add(b) is None
            pair = pairer.add(a)
            assert pair is not None
            pairs.append(pair)
        assert [p[0].trigger_count for p in pairs] == list(range(1, N + 1))
        assert all(p[0].trigger_count == p[1].trigger_count for p in pairs)
        assert pairer.stats.paired == N and pairer.stats.unpaired == 0
        for c in cams:
            st = c.statistics()
            assert st.delivered == N and st.dropped == 0, (c.name, st)
        # frame times follow the board's pace (10 Hz), not the poll rate
        dt = [b.timestamp_s - a.timestamp_s for a, b in zip(got["cam0"], got["cam0"][1:], strict=False)]
        assert sum(dt) / len(dt) == pytest.approx(1 / FPS, rel=0.1)
        # the LED clock shows board time: the anchor maps a station instant to board seconds
        st_now = link.status()
        assert trig.board_time_s(time.monotonic()) == pytest.approx(st_now.now_us / 1e6, abs=0.05)
        assert trig.errors == 0
    finally:
        for c in cams:
            c.close()
        trig.close()
    assert not trig.running


def test_new_train_restarts_counting_and_camera_swaps_trigger(link: SerialLink, source: FlumeSource) -> None:
    trig = BoardTrigger(link, rate_hz=FPS)
    cam = SimCamera("cam0", 0, source)
    try:
        cam.configure(binning=4, trigger_mode="on", trigger_source="Line0", exposure_us=2000)
        cam.use_trigger(trig)
        cam.start()
        with pytest.raises(CameraError, match="stop acquisition"):
            cam.use_trigger(trig)
        assert trig.wait_polled(2)
        start_board_train(link, FPS, max_pulses=3)
        first = _collect([cam], 3, 3 / FPS + 4.0)["cam0"]
        start_board_train(link, FPS, max_pulses=2)  # the board counts a new train from 1
        second = _collect([cam], 2, 2 / FPS + 4.0)["cam0"]
        assert [f.trigger_count for f in first] == [1, 2, 3]
        assert [f.trigger_count for f in second] == [1, 2]
        start_board_train(link, FPS)  # until stopped
        time.sleep(0.35)
        stop_board_train(link)
        n = link.status().trigger_pulses
        time.sleep(0.3)
        assert link.status().trigger_pulses == n  # stopped
    finally:
        cam.close()
        trig.close()


def test_pulse_width_not_below_the_period_is_refused(link: SerialLink) -> None:
    with pytest.raises(DriverError, match="period 10000 µs"):
        start_board_train(link, 100.0, width_us=20000)
    assert link.status().trigger_pulses == 0
