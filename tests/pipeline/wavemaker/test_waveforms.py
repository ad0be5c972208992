"""Waveforms: Fenton's published coefficients, Stokes heights, solitary stroke, CSV, transfer, rig TOML."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tankside.pipeline.errors import WaveformError
from tankside.pipeline.wavemaker import plunger_transfer as pt
from tankside.pipeline.wavemaker import waveforms as wf
from tankside.pipeline.wavemaker.rig import WavemakerRig
from tankside.pipeline.waves import stokes5
from tankside.pipeline.waves.dispersion import wavenumber

# Fenton (1985) Table 2: coefficients at kd = 0.753982 (column 3) and in deep water (column 1).
FENTON_KD_0753982 = {
    "B22": 2.502414,
    "B31": -5.731666,
    "B42": -32.407508,
    "B44": 14.033758,
    "B53": -103.445369,
    "B55": 37.200027,
    "C0": 0.798448,
    "C2": 1.940215,
    "C4": -12.970403,
}
FENTON_DEEP = {
    "B22": 0.5,
    "B31": -0.375,
    "B42": 1 / 3,
    "B44": 1 / 3,
    "B53": 0.7734375,
    "B55": 0.3255208,
    "C0": 1.0,
    "C2": 0.5,
    "C4": 0.125,
}


@pytest.mark.parametrize(("kd", "table", "rtol"), [(0.753982, FENTON_KD_0753982, 1e-5), (50.0, FENTON_DEEP, 1e-6)])
def test_fenton_table(kd: float, table: dict[str, float], rtol: float) -> None:
    c = stokes5.coefficients(kd)
    for name, value in table.items():
        assert c[name] == pytest.approx(value, rel=rtol), name


def test_stokes_height_and_dispersion() -> None:
    w = stokes5.solve(3.0, 0.5, 50.0)
    assert w.eta(np.array([0.0]))[0] - w.eta(np.array([math.pi]))[0] == pytest.approx(3.0, rel=1e-9)
    c = w.coeffs
    omega = math.sqrt(stokes5.G_MM_S2 * w.k_rad_mm) * (c["C0"] + w.eps**2 * c["C2"] + w.eps**4 * c["C4"])
    assert omega == pytest.approx(2 * math.pi / 0.5, rel=1e-10)
    tiny = stokes5.solve(1e-4, 0.5, 50.0)  # vanishing height: linear dispersion
    assert tiny.k_rad_mm == pytest.approx(float(wavenumber(2.0, 50.0)), rel=1e-6)
    with pytest.raises(WaveformError, match=r"Ursell number HL²/d³ = 3\d\.\d \(limit 26;"):
        stokes5.solve(10.0, 1.0, 50.0)  # H/d = 0.2 at L/d = 14: cnoidal regime


def test_stokes_trajectory_stroke() -> None:
    tr = wf.stokes(2.0, 3.0, 50.0, 3, 0, height_per_stroke=0.5)
    t = np.linspace(0, tr.duration_s, 20001)
    x = tr.position(t)
    assert x[0] == pytest.approx(0.0, abs=1e-12) and x.max() == pytest.approx(6.0, rel=1e-3)
    # crest sharper than trough: the plunger spends less time near the top of its stroke
    assert np.mean(x > 3.0) < 0.5
    v = tr.velocity(t)
    assert np.allclose(np.gradient(x, t), v, atol=0.05)


def test_regular_derivatives_and_ramp() -> None:
    tr = wf.regular(1.5, 2.0, 2, ramp_cycles=1)
    t = np.linspace(0, tr.duration_s, 40001)
    x, v, a = tr.position(t), tr.velocity(t), tr.acceleration(t)
    assert np.allclose(np.gradient(x, t), v, atol=2e-3 * np.abs(v).max())
    assert np.allclose(np.gradient(v, t), a, atol=2e-3 * np.abs(a).max())
    assert abs(x[0]) < 1e-12 and abs(x[-1]) < 1e-9 and abs(v[0]) < 1e-9 and tr.duration_s == pytest.approx(4 / 1.5)


def test_solitary_stroke_matches_volume() -> None:
    h, d, b = 10.0, 50.0, 20.0
    tr = wf.solitary(h, d, 45.0, b)
    kk = math.sqrt(3 * h / (4 * d**3))
    volume = 2 * h / kk * (1 - 1e-3) ** 0.5  # ∫ c η dt over the window (η(0) = 0.1 % of H)
    stroke = (-b + math.sqrt(b * b + 4 * volume)) / 2
    assert tr.position(np.array([tr.duration_s]))[0] == pytest.approx(stroke, rel=2e-3)
    assert np.all(tr.velocity(np.linspace(0, tr.duration_s, 1000)) > -1e-6)  # one-way push
    with pytest.raises(WaveformError, match=r"0\.78 d"):
        wf.solitary(45.0, 50.0, 45.0, 20.0)


def test_custom_csv(tmp_path) -> None:
    good = tmp_path / "x.csv"
    t = np.linspace(0, 2, 201)
    good.write_text("# my series\nt_s,x_mm\n" + "\n".join(f"{a},{np.sin(np.pi * a) ** 2}" for a in t))
    tr = wf.from_csv(good)
    assert tr.duration_s == 2.0 and tr.position(np.array([0.5]))[0] == pytest.approx(1.0, abs=1e-4)
    bad = tmp_path / "b.csv"
    bad.write_text("t_s,x_mm\n0,1.0\n1,2\n2,3\n3,4\n")
    with pytest.raises(WaveformError, match="must start at 0 mm"):
        wf.from_csv(bad)
    bad.write_text("time,x\n0,0\n")
    with pytest.raises(WaveformError, match="header must start with t_s,x_mm"):
        wf.from_csv(bad)


def test_transfer_theory_and_table(tmp_path) -> None:
    s = pt.theory_stroke_mm(3.0, 2.0, 50.0, 45.0, 20.0)
    assert pt.theory_height_mm(s, 2.0, 50.0, 45.0, 20.0) == pytest.approx(3.0, rel=1e-12)
    k = float(wavenumber(2.0, 50.0))
    assert pt.theory_height_mm(2.0, 2.0, 50.0, 45.0, 20.0) == pytest.approx(2 * k * (4 + 40), rel=1e-12)
    table = pt.TransferTable()
    assert float(table.ratio(3.0, 50.0)) == 0.5  # the thesis: H ≈ half the plunger travel
    table.update(1.0, 50.0, 4.0, 2.4)
    table.update(3.0, 50.0, 4.0, 1.6)
    assert float(table.ratio(2.0, 48.0)) == pytest.approx(0.5)  # midway between 0.6 and 0.4
    table.save(tmp_path / "t.json")
    assert pt.TransferTable.load(tmp_path / "t.json").points == table.points


def test_rig_toml(tmp_path) -> None:
    cfg = tmp_path / "rig.toml"
    cfg.write_text("[wavemaker]\nmicrostepping = 16\nmax_speed_mm_s = 80.0\n[tank]\nlength_mm = 1530\n")
    rig = WavemakerRig.from_toml(cfg)
    assert rig.microstepping == 16 and rig.max_speed_mm_s == 80.0 and rig.step_mm == 4 / 3200
    cfg.write_text("[wavemaker]\nmax_sped = 1\n")
    with pytest.raises(WaveformError, match=r"unknown \[wavemaker\] keys \['max_sped'\]"):
        WavemakerRig.from_toml(cfg)
    cfg.write_text("[wavemaker]\nstroke_limit_mm = 4.0\n")  # not a rig field: refused, never ignored
    with pytest.raises(WaveformError, match="stroke_limit_mm"):
        WavemakerRig.from_toml(cfg)
