"""Probe streaming (issue 13 item 4) through the real PC firmware simulator: PROBE_STREAM / PROBE_SAMPLES."""

from __future__ import annotations

import time

import numpy as np
import pytest
from tankside.drivers import protocol as p
from tankside.drivers.errors import BoardTimeout, CommandRefused, DriverError
from tankside.drivers.link_process import ProcessLink
from tankside.drivers.probe_stream import ProbeStreamer, sim_water_path, write_sim_water
from tankside.drivers.serial_link import SerialLink
from tankside.drivers.sim_board import SimOptions

pytestmark = pytest.mark.usefixtures("simulator")

GAIN, OFFSET = 200.0, 32768.0  # SimOptions' probe: counts per mm, counts at level 0


def test_process_link_streams_a_regular_wave_on_board_time() -> None:
    sim = SimOptions(speed=5.0, probe_wave=(2.0, 1.5), probe_noise=0.0, probe_gain=GAIN, probe_offset=OFFSET)
    with ProcessLink("sim", sim=sim) as link:
        times, counts = link.probe_stream(2.0, rate_hz=200, channels=(0,))
    assert counts.shape == (400, 1)  # 2 s of board time at 200 Hz, one channel
    dt = np.diff(times)
    assert np.allclose(dt, 0.005, atol=1e-9, rtol=0)  # every sample one period after the last
    rate = (len(times) - 1) / (times[-1] - times[0])
    assert rate >= 100.0
    level_mm = (counts[:, 0] - OFFSET) / GAIN
    expect = 2.0 * np.sin(2 * np.pi * 1.5 * times)  # the simulator's wave at the probe, board time
    assert np.max(np.abs(level_mm - expect)) <= 0.5 / GAIN + 1e-9  # counts are whole (rounding)


def test_serial_link_stream_reports_the_rounded_rate_and_stops() -> None:
    with SerialLink("sim", sim=SimOptions(speed=10.0, probe_noise=0.0)) as link:
        s = link.probe_stream(0.5, rate_hz=300)
        assert s.period_us == 3333
        assert s.rate_hz == pytest.approx(1e6 / 3333)
        assert s.channels == (0,)
        assert len(s.board_time_s) == 151  # ceil(0.5 s / 3333 µs)
        assert np.all(s.counts == round(OFFSET))  # a still tank at the rail's home
        d = s.as_dict()
        assert d["n_samples"] == 151 and d["columns"] == ["board_time_s", "ch0"]
        # The stream is off again: a second one starts where the board's clock is now, not in the old schedule.
        again = link.probe_stream(0.1, rate_hz=100)
        assert again.board_time_s[0] > s.board_time_s[-1]
        with pytest.raises(CommandRefused) as refused:  # channel 3: the simulated board has three (0-2)
            link.probe_stream(0.1, rate_hz=100, channels=(0, 3))
        assert refused.value.result == p.Result.BAD_VALUE
        with pytest.raises(DriverError, match="rate_hz = 5000"):
            link.probe_stream(0.1, rate_hz=5000)


def test_a_long_stream_shares_the_link_and_reads_the_simulated_water() -> None:
    """A recording's stream beside the board's job: its frames are routed to it (a wavemaker run that drains and
    filters ``events`` cannot eat them), its heartbeats outlive the other user's (the board ends a stream after
    its watchdog time without a frame), and the simulator's three probes read the host's water file."""
    with ProcessLink("sim", sim=SimOptions(speed=1.0, probe_noise=0.0)) as link:
        path = write_sim_water(link, time.monotonic() - 1.0, 0.001, np.tile([1.0, 2.0, -3.0], (60_000, 1)))
        assert path is not None and path == sim_water_path(link) and path.exists()
        s = ProbeStreamer(link, 100, channels=(0, 1, 2))
        _first, period_us = s.start()
        blocks = s.read(5.0)
        link.start_heartbeat()  # another user of the link (a wavemaker run) ...
        while not link.events.empty():  # ... drains and filters events as a run does
            link.events.get_nowait()
        with pytest.raises(BoardTimeout):
            link.wait_event({p.Evt.RUN_DONE}, 0.3)
        link.stop_heartbeat()  # ... and ends: the stream's own heartbeats go on
        deadline = time.monotonic() + 30.0
        while sum(len(b.board_us) for b in blocks) < 150 and time.monotonic() < deadline:  # 1.5 s > the watchdog
            blocks += s.read(0.5)
        blocks += s.stop()
        us = np.concatenate([b.board_us for b in blocks])
        counts = np.concatenate([b.counts for b in blocks])
        assert len(us) >= 150 and s.lost_samples == 0 and period_us == 10_000 and np.all(np.diff(us) == period_us)
        assert np.all(counts == np.round(OFFSET + GAIN * np.array([1.0, 2.0, -3.0]))), np.unique(counts, axis=0)
        assert not link._routes and not link._hb_users  # the route and the heartbeat user are gone
        path.unlink()
