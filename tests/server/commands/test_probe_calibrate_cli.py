"""``tankside probe calibrate --channel C``: the routine on a chosen board probe input, through the real PC firmware
simulator with three inputs of different gains (``--sim-gains``: a real rig's probes differ), stored as
``probe{C}``; a channel the board lacks is refused, naming the channel and the inputs there are, before anything
is stored."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from tankside.pipeline.probes import calibration as pc
from tankside.server.cli import build_app
from typer.testing import CliRunner

pytestmark = pytest.mark.usefixtures("simulator")
QUICK = ["--n-up", "3", "--n-down", "6", "--n-up2", "3", "--move-s", "0.5", "--dwell-s", "1", "--sim-speed", "100"]
GAINS = "200,150,250"


def _calibrate(data: Path, *args: str) -> tuple[int, str]:
    res = CliRunner().invoke(
        build_app(),
        ["probe", "calibrate", "--port", "sim", "--sim-gains", GAINS, *QUICK, "--data-dir", str(data), *args],
    )
    return res.exit_code, res.output


def test_a_chosen_channel_is_calibrated_and_stored_as_its_probe(tmp_path: Path) -> None:
    code, out = _calibrate(tmp_path, "--channel", "2", "--json")
    assert code == 0, out
    res = json.loads(out)
    assert res["probe"] == "probe2" and res["channel"] == 2 and res["points"] == 13
    assert res["gain"] == pytest.approx(250.0, rel=2e-3)  # input 2's gain: the board sampled input 2
    assert Path(res["file"]) == tmp_path / "probes" / "probe2.json"
    current, _ = pc.load(tmp_path, "probe2")
    assert current.meta["channel"] == 2
    code, out = _calibrate(tmp_path, "--probe", "P1", "--json")  # a name alone: input 0, as before channels
    assert code == 0 and json.loads(out)["gain"] == pytest.approx(200.0, rel=2e-3), out


def test_a_channel_the_board_lacks_or_a_wrong_name_is_refused(tmp_path: Path) -> None:
    code, out = _calibrate(tmp_path, "--channel", "3")
    assert code == 1 and "probe channel 3 is not on this board: it has 3 probe inputs (channels 0..2)" in out, out
    code, out = _calibrate(tmp_path, "--channel", "1", "--probe", "P1")
    assert code == 2 and "'probe1'" in out, out
    code, out = _calibrate(tmp_path)
    assert code == 2 and "give the board probe input (channel) to calibrate" in out, out
    assert not (tmp_path / "probes").exists()  # nothing stored
