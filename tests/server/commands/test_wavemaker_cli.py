"""The wavemaker / probe / devices CLI contract, end to end through the firmware simulator."""

from __future__ import annotations

import json
import os

import pytest
from tankside.server.cli import build_app
from typer.testing import CliRunner


def _run(args: list[str]):
    return CliRunner().invoke(build_app(), args)


def test_plan_then_run_on_sim(tmp_path, simulator) -> None:
    plan = tmp_path / "PLAN.csv"
    r = _run(
        [
            "wavemaker",
            "plan",
            "--type",
            "regular",
            "--freq",
            "2.0",
            "--amp",
            "1.5",
            "--cycles",
            "3",
            "--ramp",
            "1",
            "--out",
            str(plan),
        ]
    )
    assert r.exit_code == 0, r.output
    text = plan.read_text()
    assert text.startswith("# ") and "t_us,steps,direction,position_um" in text and "# method: step-time" in text
    r = _run(["wavemaker", "run", str(plan), "--port", "sim", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert out["executed_steps"] == out["planned_steps"] > 0 and out["final_position_steps"] == 0
    assert out["trigger"]["actual_hz"] == 125.0 and out["trigger_pulses"] > 0


def test_refused_plan_names_the_limit_and_writes_nothing(tmp_path) -> None:
    plan = tmp_path / "PLAN.csv"
    r = _run(
        ["wavemaker", "plan", "--type", "regular", "--freq", "4.0", "--amp", "5", "--cycles", "2", "--out", str(plan)]
    )
    assert r.exit_code == 2
    assert "max_speed_mm_s = 100 mm/s" in r.output and "first at t = 0.0366" in r.output
    assert not plan.exists()
    cfg = tmp_path / "rig.toml"
    cfg.write_text("[wavemaker]\nmax_frequency_hz = 1.5\n")
    r = _run(
        [
            "wavemaker",
            "plan",
            "--type",
            "regular",
            "--freq",
            "2.0",
            "--amp",
            "1.0",
            "--config",
            str(cfg),
            "--out",
            str(plan),
        ]
    )
    assert r.exit_code == 2 and "max_frequency_hz = 1.5 Hz" in r.output and not plan.exists()


def test_plan_types(tmp_path) -> None:
    for args in (
        ["--type", "regular", "--freq", "1.0", "--wave-height", "2.0"],
        ["--type", "regular", "--freq", "1.0", "--wave-height", "2.0", "--transfer", "theory"],
        ["--type", "stokes", "--freq", "2.0", "--wave-height", "3.0", "--ramp", "1"],
        ["--type", "solitary", "--wave-height", "1.0"],
        ["--type", "jonswap", "--hs", "4", "--tp", "1.1", "--duration", "20", "--seed", "2"],
        ["--type", "regular", "--freq", "2.0", "--amp", "1.5", "--method", "pulse-rate"],
    ):
        out = tmp_path / "p.csv"
        r = _run(["wavemaker", "plan", *args, "--out", str(out)])
        assert r.exit_code == 0, (args, r.output)
        assert out.exists()
        out.unlink()
    r = _run(["wavemaker", "plan", "--type", "regular", "--freq", "1.0", "--out", str(tmp_path / "x.csv")])
    assert r.exit_code == 2 and "--amp" in r.output


def test_run_refuses_plan_for_another_rig(tmp_path) -> None:
    plan = tmp_path / "PLAN.csv"
    assert (
        _run(
            [
                "wavemaker",
                "plan",
                "--type",
                "regular",
                "--freq",
                "2.0",
                "--amp",
                "1.5",
                "--microstepping",
                "16",
                "--out",
                str(plan),
            ]
        ).exit_code
        == 0
    )
    r = _run(["wavemaker", "run", str(plan), "--port", "/dev/ttyNOPE"])  # refused before any port is opened
    assert r.exit_code == 2 and "micro-step" in r.output


def test_run_without_board_is_a_clear_error(tmp_path) -> None:
    plan = tmp_path / "PLAN.csv"
    assert (
        _run(["wavemaker", "plan", "--type", "regular", "--freq", "2.0", "--amp", "1.5", "--out", str(plan)]).exit_code
        == 0
    )
    r = _run(["wavemaker", "run", str(plan), "--port", "/dev/ttyNOPE"])
    assert r.exit_code == 1 and "no board at /dev/ttyNOPE" in r.output


def test_probe_calibrate_json(tmp_path, simulator) -> None:
    cfg = tmp_path / "rig.toml"  # the board comes from the rig file, as the station's does
    cfg.write_text('[serial]\nport = "sim"\n')
    r = _run(["probe", "calibrate", "--probe", "P1", "--config", str(cfg), "--json", "--data-dir", str(tmp_path)])
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert set(out) >= {"gain", "offset", "r2", "points", "file"}
    assert out["points"] == 53 and abs(out["gain"] - 200.0) / 200.0 < 1e-3  # the simulator's probe
    assert os.path.exists(out["file"])
    r = _run(["probe", "show", "--probe", "P1", "--data-dir", str(tmp_path), "--json"])
    assert r.exit_code == 0 and len(json.loads(r.output)["history"]) == 1


def test_devices_json() -> None:
    r = _run(["devices", "--json"])
    assert r.exit_code == 0
    inv = json.loads(r.output)
    assert "usb_available" in inv and "serial_ports" in inv


@pytest.mark.parametrize(
    "cmd", [["wavemaker", "plan"], ["wavemaker", "run"], ["probe", "calibrate"], ["probe", "show"], ["devices"]]
)
def test_help(cmd: list[str]) -> None:
    r = _run([*cmd, "--help"])
    assert r.exit_code == 0 and "Usage" in r.output


def test_transfer_table_update_changes_planned_stroke(tmp_path) -> None:
    r = _run(
        [
            "wavemaker",
            "transfer",
            "--freq",
            "2.0",
            "--stroke",
            "3.0",
            "--measured-height",
            "2.4",
            "--data-dir",
            str(tmp_path),
            "--json",
        ]
    )
    assert r.exit_code == 0, r.output
    assert [2.0, 50.0, pytest.approx(0.8)] in json.loads(r.output)["points"]
    plan = tmp_path / "PLAN.csv"
    r = _run(
        [
            "wavemaker",
            "plan",
            "--type",
            "regular",
            "--freq",
            "2.0",
            "--wave-height",
            "2.4",
            "--data-dir",
            str(tmp_path),
            "--out",
            str(plan),
        ]
    )
    assert r.exit_code == 0, r.output
    amp = json.loads(plan.read_text().split("# amplitude_mm: ")[1].splitlines()[0])
    assert amp["requested"] == pytest.approx(1.5)  # stroke 3.0 mm = 2.4 mm / 0.8
    r = _run(["wavemaker", "transfer", "--freq", "2.0", "--data-dir", str(tmp_path)])
    assert r.exit_code == 2 and "together" in r.output
