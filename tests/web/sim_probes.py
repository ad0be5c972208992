"""The station's calibrations of the simulated board's three probe inputs, so that a recording's probe samples
(streamed by the board, sessions/recording/board_probes.py) are stored in mm: without a calibration they are
stored as counts and the pages show no probe traces.  The simulator's probe line: 200 counts/mm, 32768 counts at
level 0 (SimOptions' defaults), what the Probes page's routine fits on it."""

from __future__ import annotations

from pathlib import Path

from tankside.drivers.sim_board import SimOptions
from tankside.pipeline.probes import calibration as pc


def calibrate_sim_probes(data_dir: Path, probes: tuple[str, ...] = ("probe0", "probe1", "probe2")) -> None:
    sim = SimOptions()
    levels = [-4.0, 0.0, 4.0]
    for name in probes:
        cal = pc.ProbeCalibration(
            probe=name,
            gain=sim.probe_gain,
            offset=sim.probe_offset,
            r2=1.0,
            points=len(levels),
            level_mm=levels,
            reading=[sim.probe_offset + sim.probe_gain * v for v in levels],
            residual_mm=[0.0] * len(levels),
            passes=["up"] * len(levels),
            hysteresis_mm=0.0,
            residual_rms_mm=0.0,
            meta={"accepted_by": "test fixture"},
        )
        pc.store(cal, data_dir)
