"""Sea-state tables of §4.4.4 (sessions/wec/power.py), exercised directly."""

from __future__ import annotations

import math

import pytest
from tankside.sessions.errors import ProductError
from tankside.sessions.wec.power import parse_sea_state, power_grid, sea_state_rows


def test_sea_states_at_model_scale_follow_froude() -> None:
    rows = sea_state_rows([parse_sea_state("1.5,8"), parse_sea_state("0.5,6")], scale=25.0)
    assert rows[0]["hs_model_m"] == pytest.approx(1.5 / 25) and rows[0]["tp_model_s"] == pytest.approx(8 / 5)
    assert rows[1]["hs_full_m"] == 0.5 and rows[1]["tp_full_s"] == 6.0


@pytest.mark.parametrize(
    ("text", "why"),
    [("1.5", "must read HS,TP"), ("0,8", "must be finite and > 0"), ("nan,8", "must be finite and > 0")],
)
def test_bad_sea_states_are_named(text: str, why: str) -> None:
    with pytest.raises(ProductError, match=why):
        parse_sea_state(text)


def test_bad_scale_is_refused() -> None:
    with pytest.raises(ProductError, match="scale factor 0 must be finite and > 0"):
        sea_state_rows([(1.0, 6.0)], 0)


def test_power_grid_places_each_state_once() -> None:
    rows = [
        {"hs_full_m": 1.0, "tp_full_s": 6.0, "p": 10.0},
        {"hs_full_m": 2.0, "tp_full_s": 6.0, "p": 40.0},
        {"hs_full_m": 1.0, "tp_full_s": 8.0, "p": 12.0},
    ]
    g = power_grid(rows, "p")
    assert g["hs_full_m"] == [1.0, 2.0] and g["tp_full_s"] == [6.0, 8.0]
    assert g["p"] == [[10.0, 12.0], [40.0, None]]
    with pytest.raises(ProductError, match="given twice"):
        power_grid([*rows, {"hs_full_m": 1.0, "tp_full_s": 6.0, "p": 0.0}], "p")
    assert not math.isnan(g["p"][0][0])
