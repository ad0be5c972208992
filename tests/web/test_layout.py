"""Layout of every page at a laptop's 1366×900 and a small 1024×700 screen (issue 15 item 7): no sideways scroll,
a one-row header (<= 56 px) at both sizes with the E-STOP in it and on screen (also scrolled down), the Wavemaker's
Arm/Start/Stop and the Probes' calibration buttons above the fold, pages opening at their top, a favicon, and the
E-STOP's keyboard shortcut (Esc twice; one Esc stops nothing).

Screenshots of every page at both sizes go to ``build/screenshots/layout/`` (git-ignored): look at them.
"""

from __future__ import annotations

import re
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from browser_driver import Browser, Page
from test_browser import PAGES, SHOTS, running_station, sign_in, take_control

SIZES = ((1366, 900), (1024, 700))
LAYOUT_SHOTS = SHOTS / "layout"


@pytest.fixture(scope="module")
def signed_in(browser: Browser, tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Any, str, Page]]:
    with running_station(tmp_path_factory.mktemp("layout"), "layout-test", ("technician",)) as (app, base):
        page = browser.new_page()
        sign_in(page, base, "technician")
        page.wait_for("document.querySelectorAll('#devices .chip').length > 0", timeout=30, what="device chips")
        take_control(page)
        yield app, base, page


def size(page: Page, w: int, h: int) -> None:
    page.viewport(w, h)


def show(page: Page, name: str) -> None:
    page.eval(f"location.hash = '#{name}'")
    page.wait_for(f"!document.getElementById('page-{name}').hidden", what=f"page {name}")
    time.sleep(0.6)  # plots follow their box's new width (ResizeObserver)


def box(page: Page, element_id: str) -> dict[str, float]:
    return dict(
        page.eval(
            f"(b => ({{top: b.top, bottom: b.bottom, left: b.left, right: b.right}}))"
            f"(document.getElementById('{element_id}').getBoundingClientRect())"
        )
    )


def test_no_page_scrolls_sideways_and_the_estop_is_always_on_screen(signed_in: tuple[Any, str, Page]) -> None:
    _, _, page = signed_in
    widths = {}
    for w, h in SIZES:
        size(page, w, h)
        for name in PAGES:
            show(page, name)
            page.screenshot(LAYOUT_SHOTS / f"{name}-{w}x{h}.png")
            widths[(w, name)] = page.eval(
                "[document.documentElement.scrollWidth, document.documentElement.clientWidth]"
            )
            stop = box(page, "estop")
            assert 0 <= stop["top"] and stop["bottom"] <= h and stop["right"] <= w, (name, w, stop)
            page.eval("window.scrollTo(0, document.documentElement.scrollHeight)")  # the header sticks
            assert 0 <= box(page, "estop")["top"] and box(page, "estop")["bottom"] <= h, (name, w, "scrolled")
            page.eval("window.scrollTo(0, 0)")
    wide = {k: v for k, v in widths.items() if v[0] > v[1]}
    assert not wide, f"pages wider than the window (scrollWidth, clientWidth): {wide}"


def header_rows(page: Page) -> dict[str, Any]:
    """The header's height, its visible items' vertical centres, the E-STOP's box, and the task links that do not
    fit their bar (nav scrolled)."""
    return dict(
        page.eval(
            """(() => {
      const h = document.querySelector('header');
      const sel = '.brand, nav, #alarm-count, #control-state, #control-button, #who-name, #estop';
      const items = [...h.querySelectorAll(sel)].filter(e => e.offsetParent !== null && !e.hidden);
      const c = e => { const b = e.getBoundingClientRect(); return Math.round(b.top + b.height / 2); };
      const nav = document.getElementById('nav');
      const s = document.getElementById('estop').getBoundingClientRect();
      return {height: h.getBoundingClientRect().height, centres: items.map(c), ids: items.map(e => e.id || e.className),
              estop: {top: s.top, bottom: s.bottom, left: s.left, right: s.right},
              navClipped: nav.scrollWidth > nav.clientWidth + 1,
              overflow: h.scrollWidth > h.clientWidth + 1};
    })()"""
        )
    )


def test_one_header_row_at_both_sizes_with_the_estop_in_it(signed_in: tuple[Any, str, Page]) -> None:
    """One row of at most 56 px at 1366×900 and 1024×700 (it was 83 px, two rows, at 1024), with an alarm to
    acknowledge shown too (that wrapped even 1366 px); the E-STOP on that row and on screen, every task link shown."""
    app, _, page = signed_in
    for alarm in (False, True):
        if alarm:
            app.state.station.hub.alarm("warning", "layout test: an alarm to acknowledge")
            page.wait_for("!document.getElementById('alarm-count').hidden", what="alarm count in the header")
        for w, h in SIZES:
            size(page, w, h)
            show(page, "setup")
            r = header_rows(page)
            where = (w, "with an alarm" if alarm else "no alarm", r)
            assert len(r["centres"]) >= 5 and max(r["centres"]) - min(r["centres"]) <= 4, where
            assert r["height"] <= 56, where
            stop = r["estop"]
            assert stop["bottom"] <= r["height"] and stop["right"] <= w and stop["left"] > w / 2, where
            assert not r["navClipped"] and not r["overflow"], where
            page.screenshot(LAYOUT_SHOTS / f"header-{w}x{h}{'-alarm' if alarm else ''}.png")
    # the user menu holds the role and Sign out
    page.click("#who-name")
    page.wait_for("document.getElementById('user-menu').open", what="user menu open")
    out = box(page, "logout-button")
    assert out["top"] > 0 and out["right"] <= 1024 and out["bottom"] <= 700, out
    assert page.eval("document.getElementById('who').textContent") == "technician (technician)"
    page.click("#page-setup h2")  # a click elsewhere closes it
    page.wait_for("!document.getElementById('user-menu').open", what="user menu closed")
    for a in app.state.station.hub.alarms:  # the later tests start with none to acknowledge
        app.state.station.hub.ack(a["id"], "layout-test")


def test_the_run_buttons_are_above_the_fold(signed_in: tuple[Any, str, Page]) -> None:
    _, _, page = signed_in
    size(page, 1024, 700)
    for name, ids in (
        ("wavemaker", ("wm-arm", "wm-start", "wm-stop", "wm-state")),
        ("probes", ("pr-start", "pr-stop", "pr-accept", "pr-redo", "pr-state")),
    ):
        show(page, name)
        for i in ids:
            b = box(page, i)
            assert b["bottom"] <= 700 and b["right"] <= 1024, (name, i, b)


def test_pages_open_at_their_top(signed_in: tuple[Any, str, Page]) -> None:
    _, _, page = signed_in
    size(page, 1024, 700)
    show(page, "wavemaker")
    page.eval("window.scrollTo(0, 500)")
    assert page.eval("window.scrollY") > 0
    show(page, "probes")
    assert page.eval("window.scrollY") == 0


def test_favicon(signed_in: tuple[Any, str, Page]) -> None:
    _, base, page = signed_in
    with urllib.request.urlopen(base + "/favicon.ico") as r:  # before sign-in too: the login page asks for it
        body = r.read()
        assert r.status == 200 and r.headers["Content-Type"] in ("image/x-icon", "image/vnd.microsoft.icon")
    assert body[:4] == b"\x00\x00\x01\x00"  # an ICO file
    assert page.eval("document.querySelector('link[rel=icon]').getAttribute('href')") == "/favicon.ico"


def esc(page: Page) -> None:
    page.pw.keyboard.press("Escape")


def test_estop_shortcut_is_esc_twice(signed_in: tuple[Any, str, Page]) -> None:
    app, _, page = signed_in
    show(page, "wavemaker")
    page.eval("document.getElementById('wm-freq_hz').focus()")  # from inside a field too
    assert "Esc twice" in page.eval("document.getElementById('estop').title")
    esc(page)
    assert page.eval("!document.getElementById('estop-hint').hidden")
    time.sleep(1.8)  # one Esc, then nothing: no stop
    assert app.state.station.estop_reason == ""
    assert page.eval("document.getElementById('estop-hint').hidden")
    esc(page)
    esc(page)
    page.wait_for(
        "[...document.querySelectorAll('#devices .chip')].every(e => e.textContent.includes('stopped'))",
        timeout=15,
        what="every chip stopped after Esc Esc",
    )
    assert app.state.station.estop_reason == "emergency stop by technician"
    show(page, "setup")
    page.wait_for("!document.getElementById('rearm-button').hidden", what="re-arm offered")
    assert box(page, "rearm-button")["bottom"] <= 700  # above the fold, before the cameras
    page.click("#rearm-button")
    page.wait_for(
        "[...document.querySelectorAll('#devices .chip')].every(e => !e.textContent.includes('stopped'))",
        timeout=15,
        what="re-armed",
    )


def test_every_page_script_is_a_module_and_preloaded() -> None:
    web = Path(__file__).resolve().parents[2] / "web"
    html = (web / "index.html").read_text()
    scripts = re.findall(r"<script\b[^>]*>", html)
    assert scripts == ['<script type="module" src="/static/pages/index.js">'], scripts
    login = re.findall(r"<script\b[^>]*>", (web / "login.html").read_text())
    assert login == ['<script type="module" src="/static/pages/login.js">'], login
    preloaded = set(re.findall(r'<link rel="modulepreload" href="/static/([^"]+)">', html))
    modules = {p.relative_to(web).as_posix() for p in [*web.glob("lib/*.js"), *web.glob("pages/*.js")]}
    assert preloaded == modules - {"pages/index.js", "pages/login.js"}, "index.html's modulepreload list is stale"
    assert not list(web.glob("*.js")), "page scripts live in web/lib/ and web/pages/"
    html_sinks = re.compile(r"\.(innerHTML|outerHTML)\b|insertAdjacentHTML|document\.write\(")
    assert not [p.name for p in web.rglob("*.js") if html_sinks.search(p.read_text())], "text goes in as textContent"
