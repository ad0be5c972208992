"""The web shell in real headless Chromium: sign in, every page, control, e-stop, 3D view, dropped link.

Screenshots go to ``build/screenshots/`` (git-ignored).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from browser_driver import Browser, Page
from live_server import LiveServer, free_port
from tankside.drivers.base import DeviceState
from tankside.server.app import create_app
from tankside.server.config import parse_config
from tankside.server.security.accounts import add_user

SHOTS = Path(__file__).resolve().parents[2] / "build" / "screenshots"
PASSWORD = "correct horse battery"
PAGES = {
    "setup": "Setup",
    "wavemaker": "Wavemaker",
    "probes": "Probes",
    "record": "Record",
    "archive": "Archive",
    "review": "Review",
    "view3d": "3D view",
}


@contextmanager
def running_station(
    data: Path,
    name: str,
    roles: Sequence[str] = ("technician",),
    viser: bool = False,
    prepare: Callable[[Any], None] | None = None,
) -> Iterator[tuple[Any, str]]:
    """A station on a free port (data folder ``data``, users ``roles`` with PASSWORD): (app, base URL)."""
    port = free_port()
    app = create_app(parse_config({"station": {"data_dir": str(data), "viser": viser, "port": port}}, name))
    if prepare is not None:
        prepare(app)
    for role in roles:
        add_user(app.state.station.db, role, role, PASSWORD)
    live = LiveServer(app, port)
    live.start()
    app.state.live = live
    try:
        yield app, f"http://127.0.0.1:{port}"
    finally:
        live.stop()


@pytest.fixture(scope="module")
def station(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Any, str]]:
    with running_station(
        tmp_path_factory.mktemp("station"), "browser-test", ("technician", "supervisor"), viser=True
    ) as st:
        yield st


def wait_run_finished(page: Page) -> str:
    """The Record page's message once the run it started is complete or aborted."""
    return str(
        page.wait_for(
            "(() => { const t = document.getElementById('rec-message').textContent;"
            " return t.includes('complete') || t.includes('aborted') ? t : false })()",
            timeout=60,
            what="run finished",
        )
    )


def wait_products(page: Page, run_id: int, timeout: float = 240) -> None:
    """Until the station has made run ``run_id``'s products (surface, series, maps): a run's end is told when it
    is written, before its products are made (in a child process, seconds to minutes on a loaded machine), and
    Review shows what is made when it opens the run."""
    page.wait_for(
        f"tankside.api('GET', '/api/record').then((r) => r.ok && !r.data.products_pending.includes({run_id}))",
        timeout=timeout,
        what=f"run {run_id}'s products made",
    )


def take_control(page: Page, name: str = "technician") -> None:
    """Take control through the page's own API client, then wait for the header to show it.

    Not with the header button: it toggles on what the page believes, and a click that races the page's
    first lease event (control still held from an earlier test) releases control instead (a clean-clone CI
    run got 409 "control is not taken" right after such a click).
    """
    status = page.eval("tankside.api('POST', '/api/control/take', {handover: false}).then((r) => r.status)")
    assert status == 200, f"POST /api/control/take answered {status}"
    page.wait_for(f"document.getElementById('control-state').textContent === 'Control: {name}'", what="control")


def sign_in(page: Page, base: str, name: str) -> None:
    page.browser.clear_cookies()  # pages share one cookie jar: start signed out
    page.goto(base + "/")
    page.wait_for("location.pathname === '/login' && !!document.getElementById('login-form')", what="login page")
    page.wait_for("document.cookie.includes('tankside_csrf=')", what="pre-session CSRF cookie")
    page.type_into("#name", name)
    page.type_into("#password", PASSWORD)
    page.click("#login-button")
    page.wait_for(f"(document.getElementById('who')||{{}}).textContent === '{name} ({name})'", what="signed in")


def test_wrong_password_shows_error(browser: Browser, station: tuple[Any, str]) -> None:
    _, base = station
    page = browser.new_page()
    page.goto(base + "/login")
    page.wait_for("!!document.getElementById('login-form') && document.cookie.includes('tankside_csrf=')")
    page.type_into("#name", "technician")
    page.type_into("#password", "not the password")
    page.click("#login-button")
    text = page.wait_for("document.getElementById('login-error').textContent", what="error text")
    assert "wrong user name or password" in text
    assert page.eval("location.pathname") == "/login"


def test_technician_pages_control_estop(browser: Browser, station: tuple[Any, str]) -> None:
    app, base = station
    st = app.state.station
    page = browser.new_page()
    sign_in(page, base, "technician")
    page.wait_for("document.querySelectorAll('#devices .chip').length === 5", what="device bar")
    assert page.eval("document.getElementById('estop').hidden") is False
    for key, title in PAGES.items():
        page.click(f"#nav a[href='#{key}']")
        shown = page.wait_for(
            "[...document.querySelectorAll('section[data-page]')].filter(s => !s.hidden).map(s => s.dataset.page)"
            f".join() === '{key}' && document.querySelector('#page-{key} h2').textContent",
            what=f"page {key}",
        )
        assert shown == title
    page.click("#nav a[href='#setup']")
    page.click("#control-button")
    page.wait_for("document.getElementById('control-state').textContent === 'Control: technician'")
    assert st.lease.held_by("technician")
    page.screenshot(SHOTS / "shell-technician.png")
    page.click("#estop")
    page.wait_for("!document.getElementById('device-banner').hidden", what="device banner after e-stop")
    assert "stopped" in page.eval("document.getElementById('device-banner').textContent")
    assert all(d.state == DeviceState.STOPPED for d in st.registry)
    page.wait_for("document.getElementById('alarms').textContent.includes('EMERGENCY STOP by technician')")
    page.screenshot(SHOTS / "estop.png")
    page.wait_for("!document.getElementById('rearm-button').hidden", what="re-arm button")
    page.click("#rearm-button")
    page.wait_for("document.getElementById('device-banner').hidden", what="banner cleared after re-arm")
    # usable again: idle, or acquiring again (the Setup page's live camera view resumes after a re-arm)
    assert all(d.state in (DeviceState.OK, DeviceState.BUSY) for d in st.registry), [d.state for d in st.registry]


def test_supervisor_sees_no_estop(browser: Browser, station: tuple[Any, str]) -> None:
    _, base = station
    page = browser.new_page()
    sign_in(page, base, "supervisor")
    page.wait_for("document.querySelectorAll('#devices .chip').length === 5")
    assert page.eval("document.getElementById('estop').hidden") is True
    assert page.eval("document.getElementById('control-button').hidden") is True


def test_viser_view_loads_through_proxy(browser: Browser, station: tuple[Any, str]) -> None:
    app, base = station
    view = app.state.station.view
    page = browser.new_page()
    sign_in(page, base, "technician")
    before = len(view.server.get_clients())
    page.click("#nav a[href='#view3d']")
    end = time.monotonic() + 30
    while len(view.server.get_clients()) <= before:
        assert time.monotonic() < end, "the viser client never connected through /viser/"
        time.sleep(0.2)
    (x0, y0), (x1, y1) = view.region  # where the cameras look (the view is framed on it)
    x, y = np.meshgrid(np.linspace(x0, x1, 50), np.linspace(y0, y1, 27))
    view.update_surface(x, y, 8 * np.sin(x / 40.0))
    page.wait_for(
        "(() => { const d = document.getElementById('viser-frame').contentDocument;"
        " return d && d.querySelector('canvas') !== null; })()",
        timeout=30,
        what="viser canvas in the 3D view frame",
    )
    time.sleep(2.0)  # let the scene draw for the screenshot
    page.screenshot(SHOTS / "view3d.png")


def test_banner_when_link_drops_and_recovers(browser: Browser, station: tuple[Any, str]) -> None:
    app, base = station
    page = browser.new_page()
    sign_in(page, base, "supervisor")
    page.wait_for("document.querySelectorAll('#devices .chip').length === 5")
    assert page.eval("document.getElementById('link-banner').hidden") is True
    app.state.live.stop()
    try:
        page.wait_for("!document.getElementById('link-banner').hidden", timeout=15, what="link-lost banner")
        page.screenshot(SHOTS / "link-lost.png")
    finally:
        app.state.live.start()
    page.wait_for("document.getElementById('link-banner').hidden", timeout=20, what="banner cleared on reconnect")
