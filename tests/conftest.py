"""Fixtures shared by every test folder."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

#: Folders whose helper modules (flume_scenes, synthetic_runs, rec_helpers, qtm_files, station_helpers, …) the
#: tests of every sub-folder import by name (test folders are not packages).
TESTS = Path(__file__).resolve().parent
for _folder in ("pipeline", "sessions", "server"):
    sys.path.insert(0, str(TESTS / _folder))
sys.path.insert(0, str(TESTS))

from system_tools import require_tools  # noqa: E402  (found through the path set just above)


@pytest.fixture(scope="session")
def simulator() -> None:
    """The firmware simulator (``firmware/build/rig_sim``, built here with g++ and make) is ready; the one
    "needs g++: skip here, fail under CI=true" check (:func:`system_tools.require_tools`)."""
    require_tools("g++", "make")
    from tankside.drivers.sim_board import ensure_simulator_built

    ensure_simulator_built()
