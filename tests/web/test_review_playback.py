"""Review page's surface playback in headless Chromium (issue 15: "Review's animation exists only in the 3D view").

A run whose surface.nc holds a known travelling wave (``surface_runs.wave_surface_run``: η = 1 mm · sin(2π(x/L −
f t)), L = 300 mm, f = 1 Hz, 40 frames at 20 fps) is opened in Review by a supervisor (reading only): the map's
colours follow the wave frame by frame (the slider moves the crest by a quarter wavelength in a quarter period),
the series plot carries the frame's time as a line, Play runs to the last frame and stops, Pause holds, and a run
with no surface says so instead of playing the previous one.

Screenshot: ``build/screenshots/review-playback.png``.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from browser_driver import Browser, Page
from surface_runs import X0_MM, X1_MM, wave_eta, wave_surface_run
from tankside.server.archive_access import open_archive
from tankside.sessions.archive import run_files as rf
from test_browser import SHOTS, running_station, sign_in

FPS, FRAMES, AMP, FREQ, L = 20.0, 40, 1.0, 1.0, 300.0


@pytest.fixture(scope="module")
def opened(browser: Browser, tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Any, Page, int, int]]:
    with running_station(tmp_path_factory.mktemp("playback"), "playback-test", ("supervisor",)) as (app, base):
        a = open_archive(app, app.state.station)
        run = wave_surface_run(a, frames=FRAMES, fps=FPS, rows=9, cols=21, amp_mm=AMP, freq_hz=FREQ, wavelength_mm=L)
        bare = wave_surface_run(a, frames=4)
        (a.run_dir(bare) / rf.SURFACE).unlink()  # listed as a surface run, but its file is gone
        page = browser.new_page()
        page.viewport(1366, 900)
        sign_in(page, base, "supervisor")
        page.eval("location.hash = '#review'")
        open_run(page, run.id)
        yield app, page, run.id, bare.id


def open_run(page: Page, run_id: int) -> None:
    page.eval(f"document.getElementById('rv-run').value = '{run_id}'")
    page.click("#rv-open")
    page.wait_for(f"document.getElementById('rv-meta').textContent.startsWith('run {run_id}')", what="run opened")


def frame(page: Page) -> int:
    return int(page.eval("Number(document.getElementById('rv-surface-map').dataset.frame)"))


def map_signs(page: Page) -> np.ndarray:
    """Per canvas column along the map's middle row: +1 red (crest), −1 blue (trough), 0 white or grey."""
    px = page.eval(
        "(() => { const c = document.getElementById('rv-surface-map'), g = c.getContext('2d');"
        " return Array.from(g.getImageData(0, Math.floor(c.height / 2), c.width, 1).data); })()"
    )
    rgb = np.asarray(px, dtype=int).reshape(-1, 4)[:, :3]
    r, b = rgb[:, 0], rgb[:, 2]
    return np.where(r - b > 60, 1, np.where(b - r > 60, -1, 0))


def expected_signs(width: int, t: float) -> np.ndarray:
    """The wave's sign at each canvas column's node (columns are nodes from X0 to X1, equal width)."""
    cols = 21
    node = np.minimum((np.arange(width) + 0.5) * cols / width, cols - 1).astype(int)
    x = np.linspace(X0_MM, X1_MM, cols)[node]
    eta = wave_eta(x, t, AMP, FREQ, L)
    return np.where(eta > 0.25, 1, np.where(eta < -0.25, -1, 0))


def agreement(got: np.ndarray, want: np.ndarray) -> float:
    strong = want != 0
    return float((got[strong] == want[strong]).mean())


def test_the_map_follows_the_wave_frame_by_frame(opened: tuple[Any, Page, int, int]) -> None:
    _, page, _, _ = opened
    page.wait_for("!document.getElementById('rv-play-body').hidden", timeout=30, what="surface playback offered")
    assert page.eval("document.getElementById('rv-time').max") == str(FRAMES - 1)
    assert frame(page) == 0 and page.eval("document.getElementById('rv-time-label').textContent").startswith(
        "t = 0.00 s of 1.95 s"
    )
    width = int(page.eval("document.getElementById('rv-surface-map').width"))
    assert agreement(map_signs(page), expected_signs(width, 0.0)) >= 0.95
    # a quarter period later (frame 5, 0.25 s) the crest has moved a quarter wavelength down the flume
    page.eval("(s => { s.value = '5'; s.dispatchEvent(new Event('input')); })(document.getElementById('rv-time'))")
    assert frame(page) == 5
    moved = map_signs(page)
    assert agreement(moved, expected_signs(width, 0.25)) >= 0.95
    assert agreement(moved, expected_signs(width, 0.0)) < 0.6  # not the first frame's picture
    assert page.eval("document.getElementById('rv-frame').value") == "5"  # the 3D view would open at this frame
    assert "blue −" in page.eval("document.getElementById('rv-surface-cap').textContent")
    # no comparison asked for: its (hidden) plot takes no room on the page
    assert page.eval("document.getElementById('rv-compare-plot').getBoundingClientRect().height") == 0


def test_the_series_plot_shows_the_frame_time(opened: tuple[Any, Page, int, int]) -> None:
    _, page, _, _ = opened
    page.wait_for("!!window.tankside.plotChart(document.getElementById('rv-plot'))", what="series plot")
    for i in (10, 30):
        page.eval(
            f"(s => {{ s.value = '{i}'; s.dispatchEvent(new Event('input')); }})(document.getElementById('rv-time'))"
        )
        t = i / FPS
        dark = page.eval(
            f"""(() => {{ const u = window.tankside.plotChart(document.getElementById('rv-plot'));
            const X = Math.round(u.valToPos({t}, 'x', true)), b = u.bbox; let n = 0;  // the line covers X-1..X
            for (let k = 1; k < 20; k++) {{
              const p = u.ctx.getImageData(X - 1, Math.round(b.top + b.height * k / 20), 2, 1).data;
              const dark = (i) => p[i + 3] > 200 && Math.max(p[i], p[i + 1], p[i + 2]) < 130;  // opaque: not the clear
              if (dark(0) || dark(4)) n++; }}
            return n; }})()"""
        )
        assert dark >= 6, f"time line at t = {t} s: {dark} of 19 samples dark"


def test_play_runs_to_the_end_and_pause_holds(opened: tuple[Any, Page, int, int]) -> None:
    _, page, _, _ = opened
    page.eval("(s => { s.value = '0'; s.dispatchEvent(new Event('input')); })(document.getElementById('rv-time'))")
    page.click("#rv-play-button")
    assert page.eval("document.getElementById('rv-play-button').textContent") == "Pause"
    # paused in the same turn as it is seen playing past frame 8: a separate click could come after the last
    # frame (2 s of play), when the button says Play again and restarts from 0 (seen at load average 20)
    page.wait_for(
        "(b => Number(document.getElementById('rv-surface-map').dataset.frame) >= 8 && b.textContent === 'Pause'"
        " && (b.click(), true))(document.getElementById('rv-play-button'))",
        timeout=20,
        what="playing, then paused",
    )
    held = frame(page)
    time.sleep(1.0)
    assert frame(page) == held and page.eval("document.getElementById('rv-play-button').textContent") == "Play"
    page.eval("document.getElementById('rv-speed').value = '2'")
    page.click("#rv-play-button")
    page.wait_for(
        "document.getElementById('rv-play-button').textContent === 'Play'"
        f" && Number(document.getElementById('rv-surface-map').dataset.frame) === {FRAMES - 1}",
        timeout=30,
        what="played to the last frame and stopped",
    )
    page.eval("window.scrollTo(0, document.getElementById('rv-play').getBoundingClientRect().top + scrollY - 60)")
    page.screenshot(SHOTS / "review-playback.png")
    page.eval("window.scrollTo(0, 0)")
    page.click("#rv-play-button")  # Play at the end starts again from the first frame
    page.wait_for(f"Number(document.getElementById('rv-surface-map').dataset.frame) < {FRAMES - 1}", what="again")
    page.click("#rv-play-button")


def test_a_run_without_a_surface_says_so(opened: tuple[Any, Page, int, int]) -> None:
    _, page, run_id, bare_id = opened
    open_run(page, bare_id)
    page.wait_for(
        "document.getElementById('rv-play-status').textContent.includes('no reconstructed surface')",
        timeout=20,
        what="no surface said",
    )
    assert page.eval("document.getElementById('rv-play-body').hidden") is True
    assert page.eval("document.getElementById('rv-surface-map').dataset.frame") is None  # nothing left of the last run
    open_run(page, run_id)
    page.wait_for("!document.getElementById('rv-play-body').hidden", timeout=30, what="playback back")
