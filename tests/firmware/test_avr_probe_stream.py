"""Probe streaming on the Mega 2560 image under simavr (issue 13 item 4): PROBE_STREAM samples the ADC on board
time at ≥ 100 samples/s and sends PROBE_SAMPLES frames whose sample times follow the period exactly, while the
board still answers heartbeats.  (simavr's ADC has no probe wired in: the values are not checked here; the PC
simulator's tests check them, tests/drivers/test_probe_stream.py.)"""

from __future__ import annotations

import struct

import numpy as np
import pytest
from avr_board import CYCLES_PER_US, AvrScript, build_avr, build_runner
from tankside.drivers.probe_stream import parse_samples
from tankside.drivers.protocol import Cmd, ConfigKey, Evt, Result, pack_config


@pytest.fixture(scope="module")
def runner() -> None:
    build_avr()
    build_runner()


@pytest.mark.usefixtures("runner")
def test_the_mega_streams_probe_samples_on_board_time() -> None:
    s = AvrScript()
    s.run(20_000)  # boot
    s.cmd(Cmd.SET_CONFIG, pack_config(ConfigKey.WATCHDOG_MS, 200))
    on = s.cmd(Cmd.PROBE_STREAM, struct.pack("<HBB", 200, 1, 1))
    beats = [s.cmd(Cmd.HEARTBEAT, wait_us=50_000) for _ in range(20)]  # 1 s, heartbeats keep the stream on
    off = s.cmd(Cmd.PROBE_STREAM, struct.pack("<HBB", 0, 0, 0))
    run = s.execute(timeout_s=120)
    _, resp = run.response(on, Cmd.PROBE_STREAM)
    res, t0_us, period_us = struct.unpack("<BQI", resp.payload)
    assert res == Result.OK and period_us == 5000
    for b in beats:
        assert run.response(b, Cmd.HEARTBEAT)[1].payload[0] == Result.OK
    assert run.response(off, Cmd.PROBE_STREAM)[1].payload == bytes([Result.OK])
    times, expect = [], t0_us
    for cycle, f in run.events(Evt.PROBE_SAMPLES):
        first_us, per, mask, counts = parse_samples(f.payload)
        assert (first_us, per, mask) == (expect, period_us, 1)  # no frame lost, no gap
        assert counts.shape[1] == 1 and np.all((counts >= 0) & (counts <= 1023))  # the 10-bit ADC
        last_us = first_us + (len(counts) - 1) * per
        assert last_us <= cycle / CYCLES_PER_US  # sent after its last sample was due, on board time
        times += [first_us + i * per for i in range(len(counts))]
        expect = first_us + len(counts) * per
    t = np.array(times, float) / 1e6
    assert len(t) >= 190  # about 1 s at 200 Hz
    assert np.all(np.diff(t) == pytest.approx(0.005, abs=1e-9))
    assert (len(t) - 1) / (t[-1] - t[0]) >= 100.0
