"""Builds the firmware host binaries once per session (firmware/build/, gitignored)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from system_tools import require_tools

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"


def build_firmware() -> Path:
    """Run ``make -C firmware all``; returns the build directory.  Fails under CI=true without g++."""
    require_tools("g++", "make")
    proc = subprocess.run(["make", "-C", str(FIRMWARE), "all"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"firmware build failed:\n{proc.stdout}\n{proc.stderr}"
    return FIRMWARE / "build"


@pytest.fixture(scope="session")
def firmware_build() -> Path:
    return build_firmware()
