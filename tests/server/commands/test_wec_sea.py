"""`tankside wec sea-states` (Table 4.1 and JONSWAP plans) and `wec power` over sea states (Tables 4.3/4.4)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from tankside.pipeline.wavemaker.step_schedule import StepPlan
from tankside.server.cli import build_app
from typer.testing import CliRunner

runner = CliRunner()
TABLE_4_1 = [  # thesis Table 4.1: H_f (m), T_f (s) → H_m (m), T_m (s) at 1:10
    (0.15, 3.501, 0.015, 1.107),
    (0.15, 4.5, 0.015, 1.423),
    (0.15, 6.5, 0.015, 2.055),
    (0.15, 7.498, 0.015, 2.371),
    (0.15, 8.5, 0.015, 2.688),
    (0.35, 6.5, 0.035, 2.056),
    (0.75, 8.498, 0.075, 2.687),
]


def _cli(*args: Any) -> Any:
    return runner.invoke(build_app(), [str(a) for a in args])


def test_sea_states_reproduce_table_4_1() -> None:
    res = _cli("wec", "sea-states", *[a for hf, tf, _, _ in TABLE_4_1 for a in ("--state", f"{hf},{tf}")], "--json")
    assert res.exit_code == 0, res.output
    rows = json.loads(res.output)["sea_states"]
    for r, (_hf, _tf, hm, tm) in zip(rows, TABLE_4_1, strict=True):
        assert r["hs_model_m"] == pytest.approx(hm, abs=5e-4) and r["tp_model_s"] == pytest.approx(tm, abs=2e-3)
    text = _cli("wec", "sea-states", "--state", "0.15,3.5")
    assert text.exit_code == 0 and "T_m (s)" in text.output and "1.107" in text.output


def test_sea_state_plans_all_or_nothing(tmp_path: Path) -> None:
    ok = _cli(
        "wec",
        "sea-states",
        "--state",
        "0.15,3.5",
        "--state",
        "0.2,6.5",
        "--scale",
        "50",
        "--plans",
        tmp_path,
        "--duration",
        "20",
        "--json",
    )
    assert ok.exit_code == 0, ok.output
    rows = json.loads(ok.output)["sea_states"]
    for r in rows:
        plan = StepPlan.read_csv(r["plan"])
        assert plan.header["waveform"] == "jonswap"
        assert json.loads(plan.header["parameters"])["tp_s"] == pytest.approx(r["tp_model_s"])
    other = tmp_path / "other"
    other.mkdir()
    bad = _cli(
        "wec",
        "sea-states",
        "--state",
        "0.15,3.5",
        "--state",
        "0.75,8.5",
        "--scale",
        "50",
        "--plans",
        other,
        "--duration",
        "20",
    )
    assert bad.exit_code == 2 and "sea state 2 (Hs 0.75 m, Tp 8.5 s" in bad.output and "exceeds the limit" in bad.output
    assert list(other.iterdir()) == []  # the first state's plan is not written either
    for args, msg in (
        (["--state", "0.15,-3"], "Tp -3.0 s must be finite and > 0"),
        (["--state", "1"], "must read HS,TP"),
        (["--state", "0.1,3", "--plans", tmp_path / "none"], "folder does not exist"),
    ):
        bad = _cli("wec", "sea-states", *args)
        assert bad.exit_code == 2 and msg in bad.output


def test_power_over_sea_states(tmp_path: Path) -> None:
    """θ = A sin ωt: P = c (Aω cos ωt)², its mean over the 5–35 s window, peak c (Aω)²; full scale × λ^3.5;
    cells left empty stay None."""
    t = np.arange(0, 40, 0.01)
    c, lam = 0.876, 10.0
    args: list[str] = []
    truth = {}
    for hs, tp, amp_deg in ((0.15, 3.5, 2.0), (0.15, 6.5, 5.0), (0.35, 6.5, 9.0)):
        f_model = np.sqrt(lam) / tp
        p = tmp_path / f"pitch_{hs}_{tp}.csv"
        x = amp_deg * np.sin(2 * np.pi * f_model * t)
        p.write_text("t_s,pitch_deg\n" + "\n".join(f"{a:.3f},{b:.7f}" for a, b in zip(t, x, strict=True)) + "\n")
        args += [str(p), "--sea-state", f"{hs},{tp}"]
        om = 2 * np.pi * f_model
        rate = np.deg2rad(amp_deg) * om
        cos2 = 0.5 + (np.sin(2 * om * 35) - np.sin(2 * om * 5)) / (4 * om * 30)  # mean of cos² ωt over 5–35 s
        truth[(hs, tp)] = (c * rate**2 * cos2 * lam**3.5, c * rate**2 * lam**3.5)
    res = _cli("wec", "power", *args, "--damping", c, "--window", "5:35", "--json")
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    g = d["mean_power_full_w"]
    assert g["hs_full_m"] == [0.15, 0.35] and g["tp_full_s"] == [3.5, 6.5]
    assert g["mean_power_full_w"][1][0] is None  # 0.35 m at 3.5 s was not tested
    for i, hs in enumerate(g["hs_full_m"]):
        for j, tp in enumerate(g["tp_full_s"]):
            if (hs, tp) in truth:
                assert g["mean_power_full_w"][i][j] == pytest.approx(truth[(hs, tp)][0], rel=2e-3)
                assert d["max_power_full_w"]["max_power_full_w"][i][j] == pytest.approx(truth[(hs, tp)][1], rel=2e-3)
    text = _cli("wec", "power", *args, "--damping", c)
    assert text.exit_code == 0 and "Mean power, full scale (W)" in text.output
    one = _cli("wec", "power", args[0], "--damping", c, "--window", "5:35", "--plot", tmp_path / "p.png")
    assert one.exit_code == 0 and (tmp_path / "p.png").stat().st_size > 10_000
    bad = _cli("wec", "power", *args[:4], "--damping", c)  # two traces, one sea state
    assert bad.exit_code == 2 and "--sea-state given 1 time(s) for 2 trace(s)" in bad.output
    twice = _cli("wec", "power", args[0], "--sea-state", "0.15,3.5", args[0], "--sea-state", "0.15,3.5", "--damping", c)
    assert twice.exit_code == 2 and "given twice" in twice.output
