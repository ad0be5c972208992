"""The board's probes as a recording's probe source (sessions/recording/board_probes.py) where no board streams:
which calibration each channel uses, and the host-side model as the fallback, named as such.  The board's own
stream is tested through the station and the simulator (tests/server/routes/test_record_board_probes.py)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from tankside.pipeline.flume.surfaces import RegularWave
from tankside.pipeline.probes import calibration as pc
from tankside.sessions.recording.board_probes import BoardProbes, channel_calibrations
from tankside.sessions.recording.sim_rig import SimProbes


def _store(data: Path, name: str, gain: float, created: float) -> None:
    pc.store(
        pc.ProbeCalibration(
            probe=name,
            gain=gain,
            offset=0.0,
            r2=1.0,
            points=2,
            level_mm=[0.0, 1.0],
            reading=[0.0, gain],
            residual_mm=[0.0, 0.0],
            passes=["up", "up"],
            hysteresis_mm=0.0,
            residual_rms_mm=0.0,
            created_unix=created,
        ),
        data,
    )


def test_each_channel_takes_its_probes_calibration_and_channel_0_the_routines(tmp_path: Path) -> None:
    assert channel_calibrations(tmp_path, 3) == {}
    _store(tmp_path, "wp-old", 100.0, 1.0)
    _store(tmp_path, "wp-new", 150.0, 2.0)
    _store(tmp_path, "probe2", 250.0, 0.5)
    cals = channel_calibrations(tmp_path, 3)
    assert sorted(cals) == [0, 2]  # channel 1 has none: its counts stay counts
    assert cals[0][0].probe == "wp-new" and cals[0][1].name == "wp-new.json"  # the newest, for the routine's input
    assert cals[2][0].gain == 250.0
    _store(tmp_path, "probe0", 200.0, 0.1)  # a calibration named for channel 0 wins over the newest other one
    assert channel_calibrations(tmp_path, 3)[0][0].probe == "probe0"


def test_without_a_board_the_host_model_records_and_the_run_says_so() -> None:
    wave = RegularWave(amplitude_mm=1.0, freq_hz=2.0)
    src = BoardProbes(None, water=wave, fallback=SimProbes(wave, noise_mm=0.0))
    t0 = time.monotonic()
    info = src.start(t0, 0.3, 100.0)
    assert info["source"] == "host" and "no board" in info["reason"], info
    records = []
    deadline = time.monotonic() + 30.0
    while not src.done and time.monotonic() < deadline:
        records += src.read(0.2)
    records += src.stop()
    t = [v for r in records for v in r["t"]]
    mm = np.array([v for r in records for v in r["mm"]])
    assert src.done and t == [round(i / 100, 6) for i in range(30)]  # t = n / rate on the host clock, 0 ≤ t < 0.3
    assert all(r["k"] == "probe" and r["names"] == ["probe0", "probe1", "probe2"] for r in records)
    x = np.array([-100.0, 0.0, 100.0])
    assert np.allclose(mm, [wave(x, 0.0 * x, ti) for ti in t], atol=1e-4)
    assert src.summary() == {"source": "host", "kept": 30}


@pytest.mark.usefixtures("simulator")
def test_a_board_that_cannot_stream_falls_back_with_the_reason() -> None:
    """The simulator's board at a rate it cannot stream (the firmware's ceiling is 2 kHz): the host model."""
    from tankside.drivers.link_process import ProcessLink
    from tankside.drivers.probe_stream import ProbeStreamer
    from tankside.drivers.sim_board import SimOptions

    wave = RegularWave(amplitude_mm=1.0, freq_hz=2.0)
    with ProcessLink("sim", sim=SimOptions(speed=1.0)) as link:
        src = BoardProbes(ProbeStreamer(link), water=wave, fallback=SimProbes(wave))
        info = src.start(time.monotonic(), 0.05, 5000.0)
        assert info["source"] == "host" and "5000 Hz" in info["reason"], info
        assert not link._routes and not link._hb_users  # nothing of the stream left on the link


class _Trigger:
    """A board-triggered camera source's one answer the probes use: trigger 1's board time (``trigger_one_board_s``).
    ``stamp``: a board time, or a callable giving one (asked when the probes ask), or None (no pair came)."""

    train_hz = 100.0
    first_from = 1

    def __init__(self, stamp: Any, why: str = "") -> None:
        self.stamp, self.why = stamp, why
        self.asked: list[float] = []

    def trigger_one_board_s(self, timeout_s: float) -> tuple[float | None, str]:
        self.asked.append(timeout_s)
        return (self.stamp() if callable(self.stamp) else self.stamp), self.why


def _stream(trigger: _Trigger, duration_s: float = 0.3) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    from tankside.drivers.link_process import ProcessLink
    from tankside.drivers.probe_stream import ProbeStreamer
    from tankside.drivers.sim_board import SimOptions

    with ProcessLink("sim", sim=SimOptions(speed=1.0)) as link:
        t0 = time.monotonic() + 0.1
        if trigger.stamp == "tick":  # trigger 1 "fires" on the run's tick: the board's time then

            def at_tick() -> float:
                time.sleep(max(0.0, t0 - time.monotonic()))
                return float(link.status().now_us / 1e6)

            trigger.stamp = at_tick
        src = BoardProbes(ProbeStreamer(link), calibrations={})
        src.follow_trigger(trigger)
        info = src.start(t0, duration_s, 100.0)
        records: list[dict[str, Any]] = []
        deadline = time.monotonic() + 30.0
        while not src.done and time.monotonic() < deadline:
            records += src.read(0.2)
        records += src.stop()
    assert info["source"] == "board", info
    assert trigger.asked and trigger.asked[0] <= 1.6  # waited at most TRIGGER_WAIT_S after the run's tick
    return info, records


@pytest.mark.usefixtures("simulator")
def test_a_board_triggered_run_times_its_samples_from_trigger_1s_board_time() -> None:
    info, records = _stream(_Trigger("tick"))
    base = info["time_base"]
    assert base["clock"] == "trigger" and base["uncertainty_ms"] == 0.001, base
    assert info["clock_uncertainty_ms"] == 0.001
    t1 = base["trigger1_board_us"]
    samples = [(r["board_us"] + k * r["period_us"], t) for r in records for k, t in enumerate(r["t"])]
    assert len(samples) >= 25
    assert all(t == round((us - t1) / 1e6, 6) for us, t in samples)  # exactly: both are board µs
    assert all(r["k"] == "probe_counts" for r in records)  # uncalibrated: counts, on the same clock


@pytest.mark.usefixtures("simulator")
def test_a_stamp_off_the_boards_clock_or_no_pair_keeps_the_status_anchor_and_says_why() -> None:
    """Real GenICam cameras stamp frames with their own clock (ns since their power-on) unless synchronised to
    the board: such a stamp is refused, as is a run whose first pair never came; the STATUS anchor times them."""
    info, records = _stream(_Trigger(123456.789))
    base = info["time_base"]
    assert base["clock"] == "status" and "not on the board's clock" in base["not_trigger"], base
    assert info["clock_uncertainty_ms"] == base["uncertainty_ms"] < 25.0
    assert records and all(0 <= t < 0.3 for r in records for t in r["t"])
    info, _ = _stream(_Trigger(None, "a camera stopped before trigger 1's pair: cam1 silent"))
    assert info["time_base"]["clock"] == "status" and "cam1 silent" in info["time_base"]["not_trigger"]
