"""Fixtures shared by every test folder."""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

import pytest

#: Folders whose helper modules (flume_scenes, synthetic_runs, rec_helpers, qtm_files, station_helpers, …) the
#: tests of every sub-folder import by name (test folders are not packages).
TESTS = Path(__file__).resolve().parent
for _folder in ("pipeline", "sessions", "server"):
    sys.path.insert(0, str(TESTS / _folder))


@pytest.fixture(scope="module")
def simulator() -> None:
    """The board simulator is compiled with g++: fail under CI (docker/system-deps.sh installs it), else skip."""
    if shutil.which("g++") is None:
        if os.environ.get("CI") == "true":
            pytest.fail("g++ missing: docker/system-deps.sh installs it")
        pytest.skip("g++ not installed")
