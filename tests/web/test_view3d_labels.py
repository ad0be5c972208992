"""The 3D view's labels are drawn in headless chromium (issue 15: "labels did not show in the headless
screenshot").

They do show there: viser draws them in WebGL, glyph by glyph over many frames, and software WebGL on a loaded
machine needs tens of seconds for that; the screenshot that had none was taken 3 s after the view connected.
This test waits for them (``view3d_labels.wait_for_labels``), checks each one is where its anchor projects with
the browser's own camera, and that the page's screenshot shows them too.

Screenshot: ``build/screenshots/view3d-labels.png``.
"""

from __future__ import annotations

import io
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from browser_driver import Browser, Page
from PIL import Image
from test_browser import SHOTS, running_station, sign_in
from view3d_labels import label_handles, wait_for_labels

# every label the framed view must show (the cameras' labels hang above the tank, out of frame)
IN_FRAME = {"wavemaker", "region", "probe0", "probe1", "probe2", "scale", "x"}


@pytest.fixture(scope="module")
def opened(browser: Browser, tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Any, Any, Page]]:
    with running_station(tmp_path_factory.mktemp("labels"), "labels-test", ("technician",), viser=True) as (app, base):
        view = app.state.station.view
        (x0, y0), (x1, y1) = view.region
        x, y = np.meshgrid(np.linspace(x0, x1, 40), np.linspace(y0, y1, 20))
        view.update_surface(x, y, np.sin(x / 25.0))  # a surface in the measured region too
        page = browser.new_page()
        page.viewport(1366, 900)
        sign_in(page, base, "technician")
        page.click("#nav a[href='#view3d']")
        end = time.monotonic() + 60
        while not view.viewers():
            assert time.monotonic() < end, "the 3D view's client never connected"
            time.sleep(0.2)
        client = next(iter(view.server.get_clients().values()))
        yield view, client, page


def test_every_label_is_drawn_where_it_belongs(opened: tuple[Any, Any, Page]) -> None:
    view, client, _ = opened
    took_s, px = wait_for_labels(view, client)
    print(f"labels drawn {took_s:.1f} s after the view connected: {px.inside}")
    assert set(px.inside) == IN_FRAME, (px.inside, px.outside_frame)
    assert px.diff_in_boxes >= 0.9 * px.diff_total, (px.diff_in_boxes, px.diff_total)
    texts = {n: h.text for n, h in label_handles(view).items()}
    assert texts["wavemaker"].startswith("wavemaker") and texts["scale"] == "100 mm", texts
    assert {"cam0", "cam1"} <= set(texts) and all("px" in texts[c] for c in ("cam0", "cam1")), texts


def _shot(page: Page) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(page.screenshot_png())).convert("RGB")).astype(int)


def test_the_page_screenshot_shows_the_labels(opened: tuple[Any, Any, Page]) -> None:
    view, client, page = opened
    wait_for_labels(view, client)
    frame = page.eval(
        "(b => [b.left, b.top, b.right, b.bottom].map(Math.round))"
        "(document.getElementById('viser-frame').getBoundingClientRect())"
    )
    x0, y0, x1, y1 = frame
    handles = label_handles(view).values()
    best = 0
    for _ in range(5):  # the browser redraws on its own time: try a few pairs
        shown = _shot(page)
        for h in handles:
            h.visible = False
        time.sleep(2.0)
        hidden = _shot(page)
        for h in handles:
            h.visible = True
        diff = np.abs(shown - hidden).max(axis=-1) > 40
        best = max(best, int(diff[y0:y1, x0:x1].sum()))
        if best > 3000 and diff.sum() == diff[y0:y1, x0:x1].sum():
            break
        time.sleep(2.0)
    time.sleep(2.0)
    page.screenshot(SHOTS / "view3d-labels.png")
    assert best > 3000, f"the labels changed {best} px of the 3D view's frame in the page screenshot"
