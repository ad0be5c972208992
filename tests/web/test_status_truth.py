"""Status that does not lie (issue 15), in headless Chromium on the firmware simulator (fast-forwarded time).

Every chip, banner, button state and figure on screen is what the station says now: after the E-STOP every
device chip says stopped; with the link lost no chip is green; the Wavemaker preview always belongs to the
request in the form; the Probes page never offers Accept/Redo/Stop beside "idle"; a board fault (a real
WATCHDOG: the board link is frozen mid-run, so its heartbeats stop) reaches the alarm list, and alarms can be
acknowledged.  Screenshots go to ``build/screenshots/`` (git-ignored).
"""

from __future__ import annotations

import json
import os
import signal
import time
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

CHIPS = "[...document.querySelectorAll('#devices .chip')]"


@pytest.fixture(scope="module")
def station(tmp_path_factory: pytest.TempPathFactory, simulator: None) -> Iterator[tuple[Any, str]]:
    port = free_port()
    cfg = parse_config(
        {"station": {"data_dir": str(tmp_path_factory.mktemp("truth")), "viser": False, "port": port}}, "status-truth"
    )
    app = create_app(cfg)
    app.state.board_sim = SimOptions(speed=1.0)  # real time: faster, the 250 ms watchdog is missed on a loaded machine
    for role in ("technician", "supervisor"):
        add_user(app.state.station.db, role, role, PASSWORD)
    live = LiveServer(app, port)
    live.start()
    app.state.live = live
    yield app, f"http://127.0.0.1:{port}"
    live.stop()


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    b = Browser.launch(require_chromium())
    yield b
    b.close()


@pytest.fixture(scope="module")
def page(browser: Browser, station: tuple[Any, str]) -> Page:
    pg = browser.new_page()
    sign_in(pg, station[1], "technician")
    pg.wait_for("document.querySelectorAll('#devices .chip').length === 5", what="device bar")
    pg.click("#control-button")
    pg.wait_for("document.getElementById('control-state').textContent === 'Control: technician'")
    return pg


def text(page: Page, el: str) -> str:
    return str(page.eval(f"document.getElementById('{el}').textContent"))


def select(page: Page, el: str, value: str) -> None:
    page.eval(
        f"(() => {{ const s = document.getElementById('{el}'); s.value = {json.dumps(value)};"
        " s.dispatchEvent(new Event('change', {bubbles: true})); })()"
    )


def enter(page: Page, **fields: object) -> None:
    for k, v in fields.items():
        page.type_into(f"#wm-{k}", str(v))


def arm_and_start(page: Page, steps_over: int = 500) -> None:
    page.wait_for("document.getElementById('wm-check').textContent === \"Within the rig's limits\"", what="plan ok")
    page.wait_for("!document.getElementById('wm-arm').disabled", what="arm enabled")
    page.click("#wm-arm")  # the board's plan upload: over 15 s at load average 20 (as test_workflow's arm_regular)
    page.wait_for("!document.getElementById('wm-start').disabled", timeout=60, what="start enabled")
    page.click("#wm-start")
    page.wait_for(
        f"(m => m && +m[1] > {steps_over})(document.getElementById('wm-state').textContent.match(/running: (\\d+)/))",
        timeout=30,
        what="run under way",
    )


def test_wavemaker_preview_never_shows_the_previous_request(page: Page) -> None:
    page.click("#nav a[href='#wavemaker']")
    select(page, "wm-type", "jonswap")
    enter(page, hs_mm=4, tp_s=1.1, duration_s=20)
    page.wait_for(
        "(u => u && u.data[0].length > 0 && u.data[0][u.data[0].length - 1] > 15)"
        "(tankside.plotChart(document.getElementById('wm-plot')))",
        timeout=30,
        what="JONSWAP preview (20 s)",
    )
    # the same instant the form says "regular, 2 Hz, 3 cycles" (1.5 s), the 20 s JONSWAP plot must be gone
    last_x = page.eval(
        "(() => { const s = document.getElementById('wm-type'); s.value = 'regular';"
        " s.dispatchEvent(new Event('change', {bubbles: true}));"
        " const u = tankside.plotChart(document.getElementById('wm-plot'));"
        " return u && u.data[0].length ? u.data[0][u.data[0].length - 1] : null })()"
    )
    assert last_x is None, f"the JONSWAP preview (x up to {last_x} s) is still drawn under the regular-wave form"
    enter(page, freq_hz=2, amp_mm=1.5, cycles=3)
    page.wait_for("document.getElementById('wm-check').textContent === \"Within the rig's limits\"", what="plan ok")
    last = page.wait_for(
        "(u => u && u.data[0].length ? u.data[0][u.data[0].length - 1] : false)"
        "(tankside.plotChart(document.getElementById('wm-plot')))",
        what="regular preview",
    )
    assert last < 5, last  # 1.5 s of waves (+ the plot's margins), not the 20 s sea state
    drawn_for = json.loads(page.eval("document.getElementById('wm-plot').dataset.request"))
    assert drawn_for["type"] == "regular" and drawn_for["freq_hz"] == 2 and drawn_for["amp_mm"] == 1.5
    page.screenshot(SHOTS / "truth-wavemaker-preview.png")


def test_estop_every_chip_says_stopped_and_alarms_are_acknowledged(page: Page, station: tuple[Any, str]) -> None:
    app, _ = station
    page.click("#nav a[href='#wavemaker']")
    select(page, "wm-type", "regular")
    enter(page, freq_hz=0.5, amp_mm=0.5, cycles=30)  # 60 s: long enough to stop
    arm_and_start(page)
    page.click("#estop")
    t0 = time.monotonic()
    chips = page.wait_for(
        f"(c => c.length === 5 && c.every(e => e.textContent.includes(': stopped')) &&"
        f" c.map(e => e.textContent))({CHIPS})",
        what="every chip stopped",
    )
    took = time.monotonic() - t0
    assert all(d.state == DeviceState.STOPPED for d in app.state.station.registry)
    assert any(c.startswith("wavemaker: stopped") for c in chips), chips
    page.screenshot(SHOTS / "truth-estop-chips.png")
    print(f"chips all 'stopped' {took:.2f} s after the click: {chips}")
    # the e-stop alarm can be acknowledged; every page shows who did
    li = (
        "[...document.querySelectorAll('#alarms li')].find(l => l.textContent.includes('EMERGENCY STOP by technician'))"
    )
    page.wait_for(f"(l => !!l && !!l.querySelector('button.ack'))({li})", what="Acknowledge on the e-stop alarm")
    assert not page.eval("document.getElementById('alarm-count').hidden")
    page.eval(f"{li}.querySelector('button.ack').click()")
    page.wait_for(
        f"(l => l && l.textContent.includes('acknowledged by technician') && !l.querySelector('button.ack'))({li})",
        what="alarm acknowledged",
    )
    acked = [a for a in app.state.station.hub.alarms if "EMERGENCY STOP" in a["text"]]
    assert acked and acked[-1]["acked_by"] == "technician"
    page.screenshot(SHOTS / "truth-alarm-acked.png")
    page.click("#nav a[href='#setup']")
    page.wait_for("!document.getElementById('rearm-button').hidden", what="re-arm button")
    page.click("#rearm-button")
    page.wait_for(
        f"(c => c.length === 5 && c.every(e => !e.textContent.includes('stopped')))({CHIPS})", what="chips re-armed"
    )


def test_board_fault_watchdog_reaches_the_alarm_list(page: Page, station: tuple[Any, str]) -> None:
    app, _ = station
    page.click("#nav a[href='#wavemaker']")
    enter(page, freq_hz=0.5, amp_mm=0.5, cycles=30)
    arm_and_start(page)
    pid = app.state.board.link.pid
    os.kill(pid, signal.SIGSTOP)  # the board link freezes: no heartbeat reaches the board
    time.sleep(0.4)  # the board's watchdog is 250 ms ; a request waits 1 s
    os.kill(pid, signal.SIGCONT)
    try:
        alarm = page.wait_for(
            "(l => l && l.textContent)([...document.querySelectorAll('#alarms li')]"
            ".find(l => /WATCHDOG|UNDERRUN/.test(l.textContent)))",
            timeout=20,
            what="board fault alarm",
        )
    except AssertionError:
        print(
            text(page, "alarms"), "|", text(page, "wm-state"), "|", text(page, "wm-message"), "|", text(page, "devices")
        )
        raise
    assert "wavemaker stopped" in alarm and "Acknowledge" in alarm, alarm
    page.wait_for("document.getElementById('wm-state').textContent === 'stopped'", what="run stopped")
    page.wait_for(
        "document.getElementById('devices').textContent.includes('wavemaker: stopped (board fault WATCHDOG)')",
        what="the wavemaker chip names the fault",
    )
    page.screenshot(SHOTS / "truth-watchdog-alarm.png")
    assert not page.eval("document.getElementById('alarm-count').hidden")  # the header says so on every page


def _fit_waiting(app: Any, probe: str = "P3", gain: float = 200.0) -> None:
    """A fit waiting for Accept/Redo, as the calibration job leaves it (the station's own fit of the routine's
    points; the points are made here, not by the firmware, whose routine is not what is tested)."""
    import numpy as np
    from tankside.drivers.probe import CalPoint
    from tankside.pipeline.probes.calibration import fit_points
    from tankside.server.rig_board import get_board, publish_job
    from tankside.server.routes.probes import CalibrateRequest, _fit_json, _state

    req = CalibrateRequest(probe=probe, n_up=3, n_down=6, n_up2=3, move_s=0.3, dwell_s=0.6)
    settings = req.settings()
    passes, pos, points = settings.passes(), 0.0, []
    rng = np.random.default_rng(3)
    for i, ps in enumerate(passes):
        pos += 0.0 if i == 0 else (req.step_mm if ps == "up" else -req.step_mm)
        points.append(CalPoint(i, pos, 32768.0 - gain * pos + rng.normal(0, 3.0, 30)))
    cal = fit_points(probe, points, settings, req.settle, "test")
    st = app.state.station

    class _R:  # get_board's request: the app
        def __init__(self, a: Any) -> None:
            self.app = a

    board = get_board(_R(app))
    shown = [
        {
            "index": pt.index,
            "position_mm": pt.position_mm,
            "reading": float(pt.samples.mean()),
            "pass": passes[pt.index],
            "samples": int(pt.samples.size),
        }
        for pt in points
    ]
    publish_job(
        st,
        _state(board),
        "probe_cal",
        state="fitted",
        probe=probe,
        request=req.model_dump(),
        points=shown,
        expected=settings.points,
        fit=_fit_json(cal),
        _cal=cal,
        finished_at=time.time(),
        message=f"{len(points)} points fitted: accept or redo",
    )


def test_probes_never_idle_beside_enabled_buttons(browser: Browser, page: Page, station: tuple[Any, str]) -> None:
    app, base = station
    page.click("#nav a[href='#probes']")
    _fit_waiting(app)
    page.wait_for("document.getElementById('pr-state').textContent.startsWith('fitted')", what="fit")
    # a second tab opening the Probes page while the fit waits: every frame of its loading is sampled
    other = browser.new_page()
    other.pw.add_init_script(
        script="""
        window.__snaps = [];
        const snap = () => { const g = (id) => document.getElementById(id);
          if (g('pr-state') && g('pr-accept')) window.__snaps.push({ state: g('pr-state').textContent,
            accept: !g('pr-accept').disabled, redo: !g('pr-redo').disabled, stop: !g('pr-stop').disabled });
          requestAnimationFrame(snap); };
        requestAnimationFrame(snap);""",
    )
    other.goto(base + "/#probes")
    other.wait_for("document.getElementById('pr-state').textContent.startsWith('fitted')", what="fit in the new tab")
    snaps = other.eval("window.__snaps")
    other.close()
    page.pw.bring_to_front()
    lies = [s for s in snaps if s["state"] in ("idle", "") and (s["accept"] or s["redo"] or s["stop"])]
    assert snaps and not lies, f"{len(lies)} of {len(snaps)} frames showed 'idle' with buttons enabled: {lies[:1]}"
    states = sorted({s["state"] for s in snaps})
    print(f"second tab: {len(snaps)} frames sampled, states {states}")
    page.click("#pr-accept")
    page.wait_for("document.getElementById('pr-state').textContent === 'accepted'", what="accepted")


def test_no_chip_green_while_the_link_is_lost(page: Page, station: tuple[Any, str]) -> None:
    app, _ = station
    page.wait_for(f"{CHIPS}.some(e => e.classList.contains('state-ok'))", what="green chips while linked")
    app.state.live.stop()
    try:
        page.wait_for("!document.getElementById('link-banner').hidden", timeout=15, what="link-lost banner")
        chips = page.eval(f"{CHIPS}.map(e => [e.className, e.textContent])")
        page.screenshot(SHOTS / "truth-link-lost.png")
        assert len(chips) == 5 and all("state-unknown" in c and t.endswith(": unknown") for c, t in chips), chips
        assert page.eval("document.getElementById('device-banner').hidden")  # no stale device claims either
        assert page.eval("document.getElementById('pr-start').disabled")
    finally:
        app.state.live.start()
    page.wait_for("document.getElementById('link-banner').hidden", timeout=20, what="banner cleared on reconnect")
    page.wait_for(f"{CHIPS}.every(e => !e.classList.contains('state-unknown'))", what="chips current again")


def test_probe_routine_shows_rail_position_and_time_left(page: Page, station: tuple[Any, str]) -> None:
    """The 53-point routine while it runs: points of planned, where the rail is and about how long is left."""
    from tankside.server.rig_board import get_board, publish_job
    from tankside.server.routes.probes import CalibrateRequest, _state

    app, _ = station

    class _R:
        def __init__(self, a: Any) -> None:
            self.app = a

    req = CalibrateRequest(probe="P5")  # the thesis routine: 13 up, 26 down, 13 up (53 points), 6 s a point
    settings = req.settings()
    points = [
        {
            "index": i,
            "position_mm": 4.0 * min(i, 12) - 4.0 * max(0, i - 12),
            "reading": 0.0,
            "pass": settings.passes()[i],
            "samples": 150,
        }
        for i in range(20)
    ]
    page.click("#nav a[href='#probes']")
    # the page asks for the routine's state on every (re)connect (the link test just above dropped it); an answer
    # that reaches the page after the event published below would be drawn over it: wait for that answer first
    now = str(_state(get_board(_R(app)))["state"])
    page.wait_for(
        f"document.getElementById('pr-state').textContent.startsWith({json.dumps(now)})",
        what=f"the Probes page showing the station's state ({now}) before the routine starts",
    )
    publish_job(
        app.state.station,
        _state(get_board(_R(app))),
        "probe_cal",
        state="running",
        probe="P5",
        request=req.model_dump(),
        points=points,
        expected=settings.points,
        fit=None,
        started_at=time.time(),
        finished_at=None,
        duration_s=settings.duration_s,
        time_scale=2.0,
        message="calibrating P5",
    )
    left = settings.duration_s / 2.0 * (1 - 20 / 53)
    want = f"running: 20 / 53 points (P5); rail at {points[-1]['position_mm']:g} mm; about {left:.0f} s left"
    page.wait_for(f"document.getElementById('pr-state').textContent === {json.dumps(want)}", what=want)
    assert page.eval("document.getElementById('pr-progress').value") == 20
    # the buttons follow the control lease too, which can reach the page after the state (it re-renders on it)
    page.wait_for(
        "!document.getElementById('pr-stop').disabled && document.getElementById('pr-accept').disabled",
        what="Stop enabled and Accept disabled while the routine runs",
    )
    page.screenshot(SHOTS / "truth-probes-eta.png")


def test_pages_open_at_their_top(page: Page) -> None:
    page.click("#nav a[href='#wavemaker']")
    page.eval("window.scrollTo(0, 600)")
    assert page.wait_for("window.scrollY", what="scrolled down") > 100
    page.click("#nav a[href='#probes']")
    page.wait_for("!document.getElementById('page-probes').hidden", what="Probes shown")
    assert page.eval("window.scrollY") == 0
