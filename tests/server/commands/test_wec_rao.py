"""`tankside wec rao` on files: a frequency sweep under two damping configurations (eq. 4.10, Fig. 4.9)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from tankside.server.cli import build_app
from typer.testing import CliRunner

runner = CliRunner()


def _cli(*args: Any) -> Any:
    return runner.invoke(build_app(), [str(a) for a in args])


def _csv(path: Path, t: np.ndarray, column: str, x: np.ndarray) -> Path:
    path.write_text(f"t_s,{column}\n" + "\n".join(f"{a:.4f},{b:.6f}" for a, b in zip(t, x, strict=True)) + "\n")
    return path


def _sweep(tmp_path: Path) -> tuple[list[str], dict[tuple[str, float], float]]:
    """Pitch (deg) and probe (mm) CSVs at 0.5, 0.8, 1.1 Hz for 'open' and '6 holes' with known RAOs."""
    rng = np.random.default_rng(5)
    t = np.arange(0, 20, 0.01)
    args: list[str] = []
    truth: dict[tuple[str, float], float] = {}
    for config, peak in (("open", 3000.0), ("6 holes", 1800.0)):
        for f in (0.5, 0.8, 1.1):
            rao = peak / (1 + ((f - 0.8) / 0.25) ** 2)  # deg/m, a resonance at 0.8 Hz
            wave = 2.0 * np.sin(2 * np.pi * f * t) + rng.normal(0, 0.02, t.size)
            pitch = rao * 2.0e-3 * np.sin(2 * np.pi * f * t - 0.7) + rng.normal(0, 0.01, t.size)
            name = f"{config.replace(' ', '')}_{f}"
            args += [
                str(_csv(tmp_path / f"{name}_pitch.csv", t, "pitch_deg", pitch)),
                "--probe",
                str(_csv(tmp_path / f"{name}_probe.csv", t, "front_mm", wave)),
                "--config",
                config,
            ]
            truth[(config, f)] = rao
    return args, truth


def test_rao_sweep_two_configurations(tmp_path: Path) -> None:
    args, truth = _sweep(tmp_path)
    res = _cli("wec", "rao", *args, "--json")
    assert res.exit_code == 0, res.output
    rows = json.loads(res.output)["tests"]
    assert [r["config"] for r in rows] == ["6 holes"] * 3 + ["open"] * 3  # one curve per configuration
    for r in rows:
        f = round(r["freq_hz"], 3)
        assert r["frequency_from"] == "probe" and r["freq_hz"] == pytest.approx(f, abs=2e-4)
        assert r["rao"] == pytest.approx(truth[(r["config"], f)], rel=0.005) and r["rao_unit"] == "deg/m"
        assert r["full_scale"]["period_s"] == pytest.approx(np.sqrt(10) / f, rel=1e-3)
    text = _cli("wec", "rao", *args, "--plot", tmp_path / "rao.svg")
    assert text.exit_code == 0 and "deg/m" in text.output and "6 holes" in text.output
    svg = (tmp_path / "rao.svg").read_text()
    assert svg.startswith("<?xml") and "6 holes" in svg and "open" in svg  # one legend entry per configuration
    bad = _cli("wec", "rao", *args, "--plot", tmp_path / "rao.jpg")
    assert bad.exit_code == 2 and "must end in .png or .svg" in bad.output


def test_rao_refusals(tmp_path: Path) -> None:
    args, _ = _sweep(tmp_path)
    motion, probe = args[0], args[2]
    bad = _cli("wec", "rao", motion)
    assert bad.exit_code == 2 and "need as many --probe" in bad.output
    bad = _cli("wec", "rao", motion, "--probe", probe, "--freq", "0")
    assert bad.exit_code == 2 and "--freq 0.0 Hz must be > 0 Hz" in bad.output
    bad = _cli("wec", "rao", motion, "--probe", probe, "--freq", "0.5", "--freq", "0.8")
    assert bad.exit_code == 2 and "--freq given 2 time(s) for 1 test(s)" in bad.output
    bad = _cli("wec", "rao", motion, "--probe", motion)  # an angle is not a wave probe
    assert bad.exit_code == 2 and "probe trace is in deg" in bad.output
    bad = _cli("wec", "rao", "--run", "3", "--data", tmp_path / "none")
    assert bad.exit_code == 2 and "no run archive" in bad.output


def test_rao_refused_without_a_regular_wave(tmp_path: Path) -> None:
    """Still water (probe noise only) or a free decay: the harmonic explains too little of the probe to be a wave."""
    rng = np.random.default_rng(9)
    t = np.arange(0, 20, 0.01)
    pitch = _csv(tmp_path / "pitch.csv", t, "pitch_deg", 3.0 * np.exp(-0.3 * t) * np.cos(2 * np.pi * 1.2 * t))
    still = _csv(tmp_path / "still.csv", t, "front_mm", rng.normal(0, 0.02, t.size))
    bad = _cli("wec", "rao", pitch, "--probe", still, "--freq", "1.2")
    assert bad.exit_code == 2 and "is not a regular wave at 1.2 Hz" in bad.output, bad.output
    assert "an RAO needs at least 50 %" in bad.output
    bad = _cli("wec", "rao", pitch, "--probe", still)  # the probe's own dominant frequency: still noise
    assert bad.exit_code == 2 and "is not a regular wave" in bad.output, bad.output
    late = np.where(t > 15, 2.0 * np.sin(2 * np.pi * 1.2 * t), 0.0) + rng.normal(0, 0.02, t.size)
    front = _csv(tmp_path / "late.csv", t, "front_mm", late)
    bad = _cli("wec", "rao", pitch, "--probe", front, "--freq", "1.2", "--window", "2:12")  # before the waves
    assert bad.exit_code == 2 and "is not a regular wave" in bad.output, bad.output
    ok = _cli("wec", "rao", pitch, "--probe", front, "--freq", "1.2", "--window", "15.5:19.5", "--json")
    assert ok.exit_code == 0, ok.output
