"""``tankside probe stream``: probe ADC samples on board time through the real PC firmware simulator."""

from __future__ import annotations

import json

import numpy as np
import pytest
from tankside.server.cli import build_app
from typer.testing import CliRunner

pytestmark = pytest.mark.usefixtures("simulator")


def test_stream_prints_samples_rate_and_channels_as_json() -> None:
    res = CliRunner().invoke(
        build_app(),
        [
            "probe",
            "stream",
            "--port",
            "sim",
            "--seconds",
            "1",
            "--rate-hz",
            "150",
            "--sim-speed",
            "5",
            "--sim-wave",
            "1.5:2",
            "--json",
        ],
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["channels"] == [0] and out["period_us"] == 6667
    rows = np.array(out["samples"], float)
    assert rows.shape == (150, 2)
    t, counts = rows[:, 0], rows[:, 1]
    assert np.allclose(np.diff(t), 6667e-6, atol=2e-6, rtol=0)  # spaced by the period (JSON rounds to 1 µs)
    assert (len(t) - 1) / (t[-1] - t[0]) >= 100.0 and out["measured_rate_hz"] >= 100.0
    level_mm = (counts - 32768.0) / 200.0  # SimOptions' default gain and offset, noise 3 counts
    assert np.max(np.abs(level_mm - 1.5 * np.sin(2 * np.pi * 2.0 * t))) < 0.1


def test_a_channel_the_board_lacks_is_refused() -> None:
    res = CliRunner().invoke(
        build_app(), ["probe", "stream", "--port", "sim", "--seconds", "0.2", "--channels", "0,3", "--sim-speed", "5"]
    )
    assert res.exit_code == 1 and "BAD_VALUE" in res.output, res.output
