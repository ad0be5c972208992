"""A station whose uPlot files are missing (``npm ci`` not run) still serves the shell, and the pages say
so: a banner on every page and a note in each plot box instead of a chart.  Screenshot in
``build/screenshots/`` (git-ignored)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from browser_driver import Browser, require_chromium
from live_server import LiveServer, free_port
from tankside.server.app import create_app
from tankside.server.config import parse_config
from tankside.server.routes import pages
from tankside.server.security.accounts import add_user
from test_browser import PASSWORD, SHOTS, sign_in


@pytest.fixture
def bare_station(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    monkeypatch.setattr(pages, "NODE_MODULES", tmp_path / "node_modules")  # nothing installed there
    port = free_port()
    cfg = parse_config({"station": {"data_dir": str(tmp_path / "data"), "viser": False, "port": port}}, "browser-test")
    app: Any = create_app(cfg)
    add_user(app.state.station.db, "technician", "technician", PASSWORD)
    live = LiveServer(app, port)
    live.start()
    yield f"http://127.0.0.1:{port}"
    live.stop()


def test_pages_say_the_plot_library_is_missing(bare_station: str) -> None:
    b = Browser.launch(require_chromium())
    try:
        page = b.new_page()
        sign_in(page, bare_station, "technician")
        banner = page.wait_for(
            "(e => !e.hidden && e.textContent)(document.getElementById('vendor-banner'))", what="missing-library banner"
        )
        assert "uPlot is not installed" in banner and "npm ci" in banner
        page.click("#nav a[href='#wavemaker']")
        assert page.eval(
            "['wm-plot', 'pr-plot', 'pr-resid'].every(id => document.querySelector(`#${id} .plot-missing`) !== null)"
        )
        assert page.eval("document.querySelector('.uplot')") is None
        page.screenshot(SHOTS / "plot-library-missing.png")
    finally:
        b.close()
