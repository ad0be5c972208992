"""System tools some tests need (g++, make, chromium, …): skipped where this machine lacks them, failed under
``CI=true`` (the CI image installs them: docker/system-deps.sh)."""

from __future__ import annotations

import os
import shutil

import pytest


def require_tools(*tools: str, install: str = "docker/system-deps.sh installs them") -> None:
    """Skip the test when one of ``tools`` is not on PATH; fail instead when ``CI=true``."""
    missing = [t for t in tools if shutil.which(t) is None]
    if not missing:
        return
    msg = f"{'/'.join(missing)} missing: {install}"
    if os.environ.get("CI") == "true":
        pytest.fail(msg)
    pytest.skip(msg)
