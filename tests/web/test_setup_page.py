"""The Setup page in headless Chromium: both live camera streams visible, exposure change takes effect.

Reuses the station/browser fixtures pattern of test_browser.py.  Screenshot: build/screenshots/setup.png.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import pytest
from browser_driver import Browser, require_chromium
from live_server import LiveServer, free_port
from tankside.server.app import create_app
from tankside.server.config import parse_config
from tankside.server.security.accounts import add_user
from test_browser import SHOTS, sign_in, take_control

PASSWORD = "correct horse battery"


@pytest.fixture(scope="module")
def setup_station(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Any, str]]:
    port = free_port()
    cfg = parse_config(
        {"station": {"data_dir": str(tmp_path_factory.mktemp("setup")), "viser": False, "port": port}}, "setup-test"
    )
    app = create_app(cfg)
    add_user(app.state.station.db, "technician", "technician", PASSWORD)
    live = LiveServer(app, port)
    live.start()
    yield app, f"http://127.0.0.1:{port}"
    live.stop()


def test_setup_page_streams_both_cameras_and_applies_exposure(setup_station: tuple[Any, str]) -> None:
    app, base = setup_station
    b = Browser.launch(require_chromium())
    try:
        page = b.new_page()
        sign_in(page, base, "technician")
        take_control(page)
        for name in ("cam0", "cam1"):
            page.wait_for(
                f"(window.tankside.cameras['{name}']||{{}}).frames > 5 && "
                f"document.getElementById('live-{name}').naturalWidth === 1024",
                timeout=40,
                what=f"{name} live stream",
            )
        before = page.eval("window.tankside.cameras['cam0'].meta.mean_dn")
        page.eval("document.getElementById('cam0-exposure_us').value = '2000'")
        page.click("#apply-cam0")
        page.wait_for("document.getElementById('msg-cam0').textContent === 'applied'", what="applied")
        page.wait_for("window.tankside.cameras['cam0'].meta.settings.exposure_us === 2000", what="new frames")
        time.sleep(0.5)
        after = page.eval("window.tankside.cameras['cam0'].meta.mean_dn")
        assert after < 0.6 * before
        assert "exposure 2000 µs" in page.eval("document.getElementById('readback-cam0').textContent")
        assert app.state.station._live_cameras.cameras["cam0"].settings().exposure_us == 2000
        page.eval("document.getElementById('cam1-gain_db').value = '40'")
        assert page.eval("document.getElementById('cam1-gain_db').validity.rangeOverflow") is True  # bounded input
        page.eval("document.querySelector('#cam-cam1 form').noValidate = true")  # let it reach the camera anyway
        page.click("#apply-cam1")
        msg = page.wait_for(
            "document.getElementById('msg-cam1').textContent.includes('exceeds') && "
            "document.getElementById('msg-cam1').textContent",
            what="refusal",
        )
        assert "maximum 24 dB" in msg
        assert app.state.station._live_cameras.cameras["cam1"].settings().gain_db == 10
        for n in ("cam0", "cam1"):  # both streams keep coming (their rate is the bench's, not a test's, business)
            seen = page.eval(f"window.tankside.cameras['{n}'].frames")
            page.wait_for(f"window.tankside.cameras['{n}'].frames >= {seen + 3}", timeout=40, what=f"{n} frames go on")
            assert page.eval(f"window.tankside.cameras['{n}'].fps") > 0
        page.wait_for("document.querySelectorAll('#camera-setup .plot .uplot').length === 4", what="uPlot charts")
        for name in ("cam0", "cam1"):  # histogram bars and focus history, updated in place from the live metadata
            hist = page.eval(f"Array.from(tankside.plotChart(document.getElementById('hist-{name}')).data[1])")
            live = page.eval(f"window.tankside.cameras['{name}'].meta.histogram")
            assert len(hist) == 64 and sum(hist) == sum(live) > 0  # same pixel count in every frame
            assert page.eval(f"tankside.plotChart(document.getElementById('focus-{name}')).data[1].length") > 2
        chart = page.eval("(window._h = tankside.plotChart(document.getElementById('hist-cam0'))) && 1")
        page.wait_for(
            "(() => { const d = tankside.plotChart(document.getElementById('hist-cam0')).data[1];"
            " return JSON.stringify(d) !== JSON.stringify(window.tankside.cameras['cam0']._seen ||"
            " (window.tankside.cameras['cam0']._seen = d.slice())) })()",
            timeout=10,
            what="histogram updates",
        )
        assert chart == 1  # the same chart, updated in place:
        assert page.eval("window._h === tankside.plotChart(document.getElementById('hist-cam0'))")
        page.screenshot(SHOTS / "setup.png")
        page.eval("document.getElementById('hist-cam0').scrollIntoView({block: 'center'})")
        page.screenshot(SHOTS / "setup-plots.png")
    finally:
        b.close()


def test_setup_page_presets_threshold_and_focus_roi(setup_station: tuple[Any, str]) -> None:
    app, base = setup_station
    b = Browser.launch(require_chromium())
    try:
        page = b.new_page()
        sign_in(page, base, "technician")
        take_control(page)  # control is still held from the first test: the header button would toggle it off
        page.wait_for("(window.tankside.cameras['cam0']||{}).frames > 2", timeout=40, what="cam0 stream")
        assert page.eval("tankside.api('POST', '/api/sessions', {name: 'B1'}).then((r) => r.status)") == 201
        assert (
            page.eval("tankside.api('POST', '/api/cameras/cam0/settings', {exposure_us: 2500}).then((r) => r.status)")
            == 200
        )
        page.eval("document.getElementById('preset-session').value = 'B1'")
        page.click("#preset-save")
        saved = page.wait_for(
            "document.getElementById('preset-result').textContent.startsWith('saved to B1') && "
            "document.getElementById('preset-result').textContent",
            what="preset saved",
        )
        assert "cam0: exposure 2500 µs" in saved
        assert (
            page.eval("tankside.api('POST', '/api/cameras/cam0/settings', {exposure_us: 4000}).then((r) => r.status)")
            == 200
        )
        page.click("#preset-apply")
        applied = page.wait_for(
            "document.getElementById('preset-result').textContent.startsWith('cameras accepted') "
            "&& document.getElementById('preset-result').textContent",
            what="preset applied",
        )
        assert "cam0: exposure 2500 µs" in applied
        assert app.state.station._live_cameras.cameras["cam0"].settings().exposure_us == 2500
        # The read-back line follows the settings events too; the 4000 µs event may land after the apply answer.
        page.wait_for(
            "document.getElementById('readback-cam0').textContent.includes('exposure 2500 µs')",
            what="read-back of the applied preset",
        )
        page.eval(
            "document.getElementById('focusform-cam0').noValidate = true;"
            "document.getElementById('cam0-threshold').value = '5000'"
        )
        page.click("#focusapply-cam0")
        msg = page.wait_for(
            "document.getElementById('focusmsg-cam0').textContent.includes('exceeds') && "
            "document.getElementById('focusmsg-cam0').textContent",
            what="threshold refusal",
        )
        assert "peaking threshold 5000 DN/px exceeds the maximum 1442 DN/px" in msg
        assert app.state.station._live_cameras.previews["cam0"].peaking_threshold != 5000
        for k, v in (("threshold", 200), ("roi-x", 100), ("roi-y", 120), ("roi-w", 300), ("roi-h", 200)):
            page.eval(f"document.getElementById('cam0-{k}').value = '{v}'")
        page.click("#focusapply-cam0")
        page.wait_for(
            "document.getElementById('focusmsg-cam0').textContent === "
            "'threshold 200 DN/px · focus ROI 100, 120, 300, 200'",
            what="ROI set",
        )
        page.wait_for(
            "JSON.stringify(window.tankside.cameras['cam0'].meta.focus_roi) === '[100,120,300,200]' && "
            "window.tankside.cameras['cam0'].meta.peaking_threshold === 200",
            what="frames with the ROI",
        )
        page.screenshot(SHOTS / "setup-presets.png")
    finally:
        b.close()
