"""Concurrent NetCDF access: the netCDF4 wheels' C libraries are not thread-safe; NC_LOCK serialises them.

The station draws a run's four maps in four request threads while a recording writes surface.nc and a tracking
job writes tracks.nc; without the lock that crashed the process (seen in the Review page test).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

STRESS = Path(__file__).resolve().parents[1] / "nc_stress.py"


def test_threads_share_netcdf_safely() -> None:
    p = subprocess.run([sys.executable, str(STRESS)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, f"exit {p.returncode} (-11/139 = segmentation fault)\n{p.stdout}\n{p.stderr[-2000:]}"
    assert "0 errors" in p.stdout
