"""Shared fixtures of the browser tests: one headless Chromium per test module (Debian's, over CDP)."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cdp import Browser, require_chromium


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    b = Browser.launch(require_chromium())
    yield b
    b.close()
