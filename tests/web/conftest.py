"""Shared fixtures of the browser tests: one headless Chromium per test module (Debian's, through Playwright)."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from browser_driver import Browser, Page, close_all, close_pages_except, require_chromium


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    b = Browser.launch(require_chromium())
    yield b
    b.close()


@pytest.fixture(scope="module", autouse=True)
def _no_browser_left_open() -> Iterator[None]:
    """After each module, no chromium of its tests is left running (a fixture that failed before its close)."""
    yield
    close_all()


@pytest.fixture(autouse=True)
def _pages_of_the_test_closed() -> Iterator[None]:
    """The pages a test opens are closed when it ends (its module's fixtures' pages, opened before, stay)."""
    before = list(Page.open)
    yield
    close_pages_except(before)
