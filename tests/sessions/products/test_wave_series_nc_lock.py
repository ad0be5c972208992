"""Plain elevation series from CSV (sessions/products/wave_series.py) and the process-wide NetCDF lock
(sessions/products/nc_lock.py), exercised directly."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest
from tankside.sessions.errors import ProductError
from tankside.sessions.products.nc_lock import NC_LOCK
from tankside.sessions.products.wave_series import read_series_csv


def test_series_in_metres_is_read_in_mm(tmp_path: Path) -> None:
    p = tmp_path / "buoy.csv"
    t = np.arange(5) * 0.5
    p.write_text("# a buoy\nt_s,eta_m\n" + "".join(f"{a:g},{0.001 * k:g}\n" for k, a in enumerate(t)))
    tt, v, col = read_series_csv(p)
    assert col == "eta_m" and np.array_equal(tt, t) and np.allclose(v, [0.0, 1.0, 2.0, 3.0, 4.0])


@pytest.mark.parametrize(
    ("text", "column", "why"),
    [
        ("t_s,a_mm,b_mm\n0,1,2\n1,1,2\n", None, "pick one with --column"),
        ("t_s,eta\n0,1\n1,1\n", None, "does not end in its unit"),
        ("time,eta_mm\n0,1\n1,1\n", None, "no 't_s' column"),
        ("t_s,eta_mm\n0,1\n0,2\n", None, "does not increase"),
        ("t_s,eta_mm\n0,1\n1,x\n", None, "'x' is not a number"),
        ("t_s,eta_mm\n0,1\n1,1\n3,1\n", None, "not uniformly sampled"),
        ("t_s,eta_mm\n0,1\n1,1\n", "z_mm", "no column 'z_mm'"),
    ],
)
def test_bad_series_are_refused_naming_the_line(tmp_path: Path, text: str, column: str | None, why: str) -> None:
    p = tmp_path / "s.csv"
    p.write_text(text)
    with pytest.raises(ProductError, match=why):
        read_series_csv(p, column)


def test_nc_lock_is_reentrant_and_excludes_other_threads() -> None:
    order: list[str] = []
    with NC_LOCK, NC_LOCK:  # a reader holding it may call a helper that takes it again
        worker = threading.Thread(target=lambda: (NC_LOCK.acquire(), order.append("other"), NC_LOCK.release()))
        worker.start()
        worker.join(0.2)
        assert worker.is_alive() and order == []  # the other thread waits while this one holds the lock
        order.append("holder")
    worker.join(5)
    assert order == ["holder", "other"]
