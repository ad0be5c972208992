"""`tankside spectrum TRACE.csv`: a plain probe/buoy time series, no still-water frames; `--g` stated and used."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from tankside.pipeline.waves.spectra import jonswap_spectrum, random_phase_series, spectral_moment
from tankside.server.cli import build_app
from typer.testing import CliRunner


def _cli(*args: object):  # type: ignore[no-untyped-def]
    return CliRunner().invoke(build_app(), [str(a) for a in args])


def _buoy(path: Path, unit: str = "m") -> tuple[Path, np.ndarray, np.ndarray]:
    """A 30-min JONSWAP record (Hm0 100 mm, Tp 1.5 s) at 10 Hz, waves from the first sample (no still water)."""
    f = np.linspace(0.05, 5.0, 2000)
    S = jonswap_spectrum(f, 100.0, 1.5)
    t, eta = random_phase_series(f, S, 1800.0, 10.0, seed=11)
    scale = 1e-3 if unit == "m" else 1.0
    path.write_text(
        f"# buoy record\nt_s,eta_{unit}\n"
        + "\n".join(f"{a:.2f},{b * scale:.7f}" for a, b in zip(t, eta, strict=True))
        + "\n"
    )
    return path, f, S


def test_plain_series_parameters(tmp_path: Path) -> None:
    p, f, S = _buoy(tmp_path / "buoy.csv")
    res = _cli("spectrum", p, "--json", "--segment", "100")
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    m0, m_1, m2 = (spectral_moment(f, S, n) for n in (0, -1, 2))
    assert d["hm0_mm"] == pytest.approx(100.0, rel=0.04) and d["tp_s"] == pytest.approx(1.5, rel=0.05)
    assert d["te_s"] == pytest.approx(m_1 / m0, rel=0.03) and d["tm02_s"] == pytest.approx(np.sqrt(m0 / m2), rel=0.03)
    assert d["g_m_s2"] == 9.80665 and d["fs_hz"] == pytest.approx(10.0) and d["series"] == "eta_m"
    assert d["segment_s"] == pytest.approx(100.0) and d["water"] == "deep"
    # deep water: J = ρ g² m₋₁ / (4π) with m₋₁ = Te · m0 and m0 = (Hm0 / 4)²
    j = 1025 * 9.80665**2 * d["te_s"] * (d["hm0_mm"] / 4000) ** 2 / (4 * np.pi)
    assert d["energy_flux_w_per_m"] == pytest.approx(j, rel=1e-3)
    text = _cli("spectrum", p, "--segment", "100")
    assert "Hm0" in text.output and "g 9.80665 m/s²" in text.output


def test_gravity_option(tmp_path: Path) -> None:
    p, _, _ = _buoy(tmp_path / "buoy_mm.csv", unit="mm")
    a = json.loads(_cli("spectrum", p, "--json").output)
    b = json.loads(_cli("spectrum", p, "--json", "--g", "9.81").output)
    assert b["g_m_s2"] == 9.81 and b["hm0_mm"] == a["hm0_mm"] and b["tp_s"] == a["tp_s"]
    assert b["wavelength_tp_mm"] / a["wavelength_tp_mm"] == pytest.approx(9.81 / 9.80665, rel=1e-9)
    assert b["energy_flux_w_per_m"] / a["energy_flux_w_per_m"] == pytest.approx((9.81 / 9.80665) ** 2, rel=1e-9)
    deep = a["wavelength_tp_mm"]
    assert deep == pytest.approx(9806.65 * a["tp_s"] ** 2 / (2 * np.pi), rel=1e-9)
    shallow = json.loads(_cli("spectrum", p, "--json", "--depth", "300").output)
    assert shallow["wavelength_tp_mm"] < deep and shallow["water"] == "depth 300 mm"
    bad = _cli("spectrum", p, "--g", "98.1")
    assert bad.exit_code == 2 and "g 98.1 m/s² is outside 9.7..9.9 m/s²" in bad.output


def test_series_refusals_name_the_line(tmp_path: Path) -> None:
    rows = [f"{i * 0.1:.2f},{np.sin(i * 0.4):.4f}" for i in range(400)]
    gap = rows.copy()
    gap[57] = "5.70,"
    (tmp_path / "gap.csv").write_text("t_s,eta_mm\n" + "\n".join(gap) + "\n")
    res = _cli("spectrum", tmp_path / "gap.csv")
    assert res.exit_code == 2 and "line 59, column 2 (eta_mm): '' is not a number" in res.output
    jump = rows[:200] + [f"{20.05 + i * 0.1:.2f},0.0" for i in range(200)]
    (tmp_path / "jump.csv").write_text("t_s,eta_mm\n" + "\n".join(jump) + "\n")
    res = _cli("spectrum", tmp_path / "jump.csv")
    assert res.exit_code == 2 and "line 202: t_s steps by 0.15 s, the median step is 0.1 s (limit ±1 %)" in res.output
    (tmp_path / "unit.csv").write_text("t_s,eta\n" + "\n".join(rows) + "\n")
    res = _cli("spectrum", tmp_path / "unit.csv")
    assert res.exit_code == 2 and "line 1: column 'eta' does not end in its unit" in res.output
    short = [f"{i * 0.1:.2f},{np.sin(i * 0.05):.4f}" for i in range(100)]  # 10 s of a 12.6 s period
    (tmp_path / "short.csv").write_text("t_s,eta_mm\n" + "\n".join(short) + "\n")
    res = _cli("spectrum", tmp_path / "short.csv", "--json")
    assert res.exit_code == 2 and "peak periods" in res.output and "hm0" not in res.output
