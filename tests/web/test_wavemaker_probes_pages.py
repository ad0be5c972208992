"""Wavemaker and Probes pages in headless Chromium, on the firmware simulator (fast-forwarded time).

A technician enters a regular wave and sees the preview, sees the limit message for an over-limit
amplitude, runs a short plan to its end, stops a long one with the emergency stop, then calibrates a
probe and accepts the fit.  Screenshots go to ``build/screenshots/`` (git-ignored).
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import pytest
from browser_driver import Browser, Page, require_chromium
from live_server import LiveServer, free_port
from tankside.drivers.base import DeviceState
from tankside.drivers.sim_board import SimOptions
from tankside.server.app import create_app
from tankside.server.config import parse_config
from tankside.server.security.accounts import add_user
from test_browser import PASSWORD, SHOTS, sign_in

GAIN = 200.0  # simulated probe, ADC counts per mm
GAIN1 = 160.0  # the simulator's probe input 1 (a real rig's probes differ): the page calibrates that channel


@pytest.fixture(scope="module")
def station(tmp_path_factory: pytest.TempPathFactory, simulator: None) -> Iterator[tuple[Any, str]]:
    port = free_port()
    cfg = parse_config(
        {"station": {"data_dir": str(tmp_path_factory.mktemp("wm")), "viser": False, "port": port}}, "browser-test"
    )
    app = create_app(cfg)
    app.state.board_sim = SimOptions(speed=10.0, probe_gain=GAIN, probe_channel_gains=(GAIN, GAIN1, GAIN))
    for role in ("technician", "supervisor"):
        add_user(app.state.station.db, role, role, PASSWORD)
    live = LiveServer(app, port)
    live.start()
    yield app, f"http://127.0.0.1:{port}"
    live.stop()


@pytest.fixture(scope="module")
def page(station: tuple[Any, str]) -> Iterator[Page]:
    b = Browser.launch(require_chromium())
    pg = b.new_page()
    sign_in(pg, station[1], "technician")
    pg.wait_for("document.querySelectorAll('#devices .chip').length === 5", what="device bar")
    pg.click("#control-button")
    pg.wait_for("document.getElementById('control-state').textContent === 'Control: technician'")
    yield pg
    b.close()


def text(page: Page, el: str) -> str:
    return str(page.eval(f"document.getElementById('{el}').textContent"))


def enter(page: Page, **fields: object) -> None:
    for k, v in fields.items():
        page.type_into(f"#wm-{k}", str(v))


def select(page: Page, el: str, value: str) -> None:
    page.eval(
        f"(() => {{ const s = document.getElementById('{el}'); s.value = {json.dumps(value)};"
        " s.dispatchEvent(new Event('change', {bubbles: true})); })()"
    )


def canvas_inked(page: Page, el: str) -> int:
    """How many pixels of the plot's canvas (uPlot's, inside the element) are neither white nor the grid's
    light grey nor the black of the axes (something was drawn)."""
    return int(
        page.eval(f"""(() => {{ const c = document.querySelector('#{el} .uplot canvas');
        const g = c.getContext('2d');
        const d = g.getImageData(0, 0, c.width, c.height).data; let n = 0;
        for (let i = 0; i < d.length; i += 4) if (d[i] < 200 && (d[i+1] > d[i] + 40 || d[i+2] > d[i] + 40)) n++;
        return n; }})()""")
    )


def red_inked(page: Page, el: str) -> int:
    """How many pixels of the plot's canvas are clearly red (the residual points), not white, grey or black."""
    return int(
        page.eval(f"""(() => {{ const c = document.querySelector('#{el} .uplot canvas');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; let n = 0;
        for (let i = 0; i < d.length; i += 4) if (d[i] > 120 && d[i] > d[i+1] + 60 && d[i] > d[i+2] + 60) n++;
        return n; }})()""")
    )


def test_wavemaker_preview_limit_run_and_estop(page: Page, station: tuple[Any, str]) -> None:
    app, _ = station
    page.click("#nav a[href='#wavemaker']")
    select(page, "wm-type", "regular")
    enter(page, freq_hz=2, amp_mm=1.5, cycles=3)
    page.wait_for("document.getElementById('wm-check').textContent === \"Within the rig's limits\"", what="plan ok")
    page.wait_for("document.getElementById('wm-summary').textContent.includes('9000 steps')", what="summary")
    assert page.eval("document.querySelectorAll('#wm-plot > .uplot').length") == 1  # a uPlot chart
    assert canvas_inked(page, "wm-plot") > 500  # plunger (blue) and predicted wave (green) drawn
    assert "max 6 Hz" in text(page, "lim-freq_hz") and "mm at 2 Hz" in text(page, "lim-amp_mm")
    page.screenshot(SHOTS / "wavemaker-preview.png")

    enter(page, freq_hz=4, amp_mm=5)
    msg = page.wait_for(
        "(t => t.includes('exceeds') && t)(document.getElementById('wm-check').textContent)", what="limit message"
    )
    assert "plunger speed" in msg and "max_speed_mm_s = 100 mm/s" in msg and "first at t = 0.0366" in msg
    assert "reaches 125.7 mm/s" in msg
    assert page.eval("document.getElementById('wm-amp_mm').getAttribute('aria-invalid')") == "true"
    assert page.eval("document.getElementById('wm-arm').disabled") is True
    page.screenshot(SHOTS / "wavemaker-limit.png")
    assert not (app.state.station.data_dir / "wavemaker" / "plans").exists()

    enter(page, freq_hz=0.5, amp_mm=0.5, cycles=2)  # 2000 steps, 4 s simulated
    page.wait_for("!document.getElementById('wm-arm').disabled", what="arm enabled")
    page.click("#wm-arm")
    page.wait_for("document.getElementById('wm-plan-path').textContent.includes('PLAN-')", what="plan kept")
    plans = list((app.state.station.data_dir / "wavemaker" / "plans").glob("PLAN-*.csv"))
    assert len(plans) == 1 and str(plans[0]) in text(page, "wm-plan-path")
    page.wait_for("!document.getElementById('wm-start').disabled", what="start enabled")
    page.click("#wm-start")
    page.wait_for("document.getElementById('wm-state').textContent === 'done: 2000 / 2000 steps'", what="run done")
    page.screenshot(SHOTS / "wavemaker-done.png")

    enter(page, cycles=30)  # 60 s simulated: long enough to stop
    page.wait_for("!document.getElementById('wm-arm').disabled", what="arm enabled")
    page.click("#wm-arm")
    page.wait_for("!document.getElementById('wm-start').disabled", what="start enabled")
    page.click("#wm-start")
    page.wait_for(
        "(m => m && +m[1] > 500)(document.getElementById('wm-state').textContent.match(/running: (\\d+)/))",
        what="run under way",
    )
    page.click("#estop")
    page.wait_for("document.getElementById('wm-state').textContent === 'stopped'", what="stopped by e-stop")
    assert "ESTOP" in text(page, "wm-message")
    page.wait_for("!document.getElementById('device-banner').hidden", what="device banner")
    assert app.state.station.registry.get("wavemaker").state == DeviceState.STOPPED
    assert app.state.board.link.status().executed_steps < 30 * 1000
    page.screenshot(SHOTS / "wavemaker-estop.png")
    page.click("#nav a[href='#setup']")
    page.wait_for("!document.getElementById('rearm-button').hidden", what="re-arm button")
    page.click("#rearm-button")
    page.wait_for("document.getElementById('device-banner').hidden", what="banner cleared")


def test_probe_calibration_wizard(page: Page, station: tuple[Any, str]) -> None:
    app, _ = station
    page.click("#nav a[href='#probes']")
    page.wait_for("[...document.getElementById('pr-channel').options].some(o => o.value === '1')", what="channel 1")
    page.eval("(s => { s.value = '1'; s.dispatchEvent(new Event('change')); })(document.getElementById('pr-channel'))")
    assert "probe1" in text(page, "pr-channel-note")
    page.type_into("#pr-move_s", "0.5")
    page.type_into("#pr-dwell_s", "1")  # 79 s of routine in simulated time, about 8 s here
    page.wait_for("!document.getElementById('pr-start').disabled", what="start enabled")
    page.click("#pr-start")
    page.wait_for("document.getElementById('pr-progress').value >= 20", timeout=30, what="points coming in")
    assert page.eval("document.getElementById('pr-progress').value") < 53
    assert page.eval("['pr-plot', 'pr-resid'].every(id => document.querySelectorAll(`#${id} > .uplot`).length === 1)")
    assert canvas_inked(page, "pr-plot") > 50
    page.screenshot(SHOTS / "probes-live.png")
    page.wait_for("document.getElementById('pr-state').textContent.startsWith('fitted')", timeout=40, what="fit")
    fit = text(page, "pr-fit")
    gain = float(fit.split("Gain")[1].split(" counts")[0])
    assert gain == pytest.approx(GAIN1, rel=1e-3) and "Hysteresis" in fit  # channel 1's input, not channel 0's
    assert red_inked(page, "pr-resid") > 20  # the residuals are red points (#b00020)
    page.screenshot(SHOTS / "probes-fit.png")
    page.click("#pr-accept")
    page.wait_for("document.querySelectorAll('#pr-history tbody tr').length === 1", what="history row")
    assert (app.state.station.data_dir / "probes" / "probe1.json").exists()
    assert "probe1" in text(page, "pr-probes")
    # each channel's calibration state: channel 1 has probe1, the others none yet (their counts stay counts)
    row = "document.querySelector('#pr-channels tr[data-channel=\"{}\"]').textContent"
    page.wait_for(f"{row.format(1)}.includes('probe1')", what="channel 1 calibrated")
    assert "none" in page.eval(row.format(0)) and "none" in page.eval(row.format(2))
    assert "3 probe input" in text(page, "pr-channels-note")
    page.screenshot(SHOTS / "probes-accepted.png")


def test_supervisor_sees_everything_read_only(page: Page, station: tuple[Any, str]) -> None:
    _, base = station
    sign_in(page, base, "supervisor")  # the same browser profile: the technician is signed out
    page.click("#nav a[href='#wavemaker']")
    page.wait_for("!document.getElementById('wm-readonly').hidden", what="read-only note")
    # the last run's waveform is shown (30 cycles, stopped by the e-stop), with its preview
    page.wait_for("document.getElementById('wm-cycles').value === '30'", what="last run's request")
    page.wait_for("document.getElementById('wm-summary').textContent.includes('30000 steps')", what="its preview")
    assert text(page, "wm-check") == "Within the rig's limits"
    assert page.eval("[...document.querySelectorAll('#wm-form input, #wm-form select')].every(e => e.disabled)")
    assert page.eval("['wm-arm', 'wm-start', 'wm-stop'].every(id => document.getElementById(id).disabled)")
    assert page.eval("document.getElementById('estop').hidden") is True
    page.screenshot(SHOTS / "wavemaker-supervisor.png")
    page.click("#nav a[href='#probes']")
    page.wait_for("document.querySelectorAll('#pr-probes tbody tr').length === 1", what="probe list")
    assert page.eval("['pr-start', 'pr-accept', 'pr-redo'].every(id => document.getElementById(id).disabled)")
    assert page.eval("document.getElementById('pr-state').textContent") == "accepted"
