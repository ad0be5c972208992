"""Fixtures shared by every test folder."""

from __future__ import annotations

import os
import shutil

import pytest


@pytest.fixture(scope="module")
def simulator() -> None:
    """The board simulator is compiled with g++: fail under CI (docker/system-deps.sh installs it), else skip."""
    if shutil.which("g++") is None:
        if os.environ.get("CI") == "true":
            pytest.fail("g++ missing: docker/system-deps.sh installs it")
        pytest.skip("g++ not installed")
