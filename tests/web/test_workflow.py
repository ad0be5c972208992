"""The technician's whole workflow in headless Chromium (issue 15, "Done when"), on the simulated rig with the
firmware simulator: sign in → Setup (focus ROI dragged on the image, suggested exposure in one click) →
Wavemaker (regular 1.5 mm at 1.7 Hz, arm) → Record with the armed plan (live progress, surface map, probe
traces) → a campaign pair made on the Record page and recorded → Archive → Review (metadata table, maps, the
RAO from the pair picked in one list) → 3D view (the run's surface in the frame) → E-STOP (every chip says
stopped) → re-arm.  ``GET /api/config`` shows the thesis' desktop flume.

Screenshots of every page go to ``build/screenshots/workflow-*.png`` (git-ignored) and were looked at.
"""

from __future__ import annotations

import io
import json
import re
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from browser_driver import Browser, Page, require_chromium
from PIL import Image
from rec_helpers import calibrate_sim_probes
from tankside.drivers.sim_board import SimOptions
from tankside.server.archive_access import open_archive
from test_browser import SHOTS, running_station, sign_in, take_control, wait_products
from test_record_plan import set_value, text
from view3d_labels import wait_for_labels

CHIPS = "[...document.querySelectorAll('#devices .chip')]"
FPS = "25"  # 100 frames for 4 s of 320×240 pairs: a run ends in minutes even at load average 26 on 2 cores
RUN_TIMEOUT_S = 300


@pytest.fixture(scope="module")
def station(tmp_path_factory: pytest.TempPathFactory, simulator: None) -> Iterator[tuple[Any, str]]:
    def prepare(app: Any) -> None:
        app.state.board_sim = SimOptions(speed=1.0)
        calibrate_sim_probes(app.state.station.data_dir)  # the board's probes in mm (else stored as counts)

    with running_station(
        tmp_path_factory.mktemp("workflow"), "workflow", ("technician", "supervisor"), viser=True, prepare=prepare
    ) as st:
        yield st


@pytest.fixture(scope="module")
def page(station: tuple[Any, str]) -> Iterator[Page]:
    b = Browser.launch(require_chromium())
    pg = b.new_page()
    pg.viewport(1366, 900)
    sign_in(pg, station[1], "technician")
    take_control(pg)
    yield pg
    b.close()


def shot(page: Page, name: str) -> None:
    page.eval("window.scrollTo(0, 0)")
    page.screenshot(SHOTS / f"workflow-{name}.png")


def goto(page: Page, key: str) -> None:
    page.click(f"#nav a[href='#{key}']")
    page.wait_for(f"!document.getElementById('page-{key}').hidden", what=f"page {key}")


def drag(page: Page, selector: str, dx: float, dy: float) -> None:
    """A real pointer drag (the browser's mouse events) from the middle of ``selector`` by (dx, dy) px."""
    page.eval(f"document.querySelector({json.dumps(selector)}).scrollIntoView({{block: 'center'}})")
    box = page.eval(
        f"(r => [r.left + r.width / 2, r.top + r.height / 2])"
        f"(document.querySelector({json.dumps(selector)}).getBoundingClientRect())"
    )
    x, y = box
    mouse = page.pw.mouse
    mouse.move(x, y)
    mouse.down()
    for k in range(1, 6):
        mouse.move(x + dx * k / 5, y + dy * k / 5)
    mouse.up()


def fields(page: Page, **values: str) -> None:
    """Set Record form fields (``rec-<name>``) as typed."""
    for k, v in values.items():
        page.eval(f"document.getElementById('rec-{k}').value = {json.dumps(v)}")


def arm_regular(page: Page) -> str:
    """Arm 1.5 mm at 1.7 Hz, 4 cycles on the Wavemaker page; the absolute plan path it shows.  (As
    test_record_plan's, with room for the board's first open on a loaded machine: 9 s at load average 26.)"""
    goto(page, "wavemaker")
    set_value(page, "wm-type", "regular")
    for k, v in (("freq_hz", 1.7), ("amp_mm", 1.5), ("cycles", 4)):
        page.type_into(f"#wm-{k}", str(v))
    page.wait_for(
        "document.getElementById('wm-check').textContent === \"Within the rig's limits\"",
        timeout=60,
        what="plan within the limits",
    )
    page.wait_for("!document.getElementById('wm-arm').disabled", timeout=30, what="Arm enabled")
    page.click("#wm-arm")
    shown = page.wait_for(
        "(t => t.includes('PLAN-') && t)(document.getElementById('wm-plan-path').textContent)",
        timeout=90,
        what="plan armed and kept",
    )
    assert page.eval("document.getElementById('wm-state').textContent").startswith("armed"), text(page, "wm-state")
    return str(shown).removeprefix("Plan kept: ")


def record(page: Page, how: str = "#rec-start", allow_abort: bool = False) -> int:
    """Start a run (Start, or the campaign's next item) and wait for its end; the run id (``allow_abort``: an
    aborted run is returned too, for the caller to redo)."""
    page.eval("document.getElementById('rec-message').textContent = ''")
    page.click(how)
    said = page.wait_for("document.getElementById('rec-message').textContent", timeout=60, what="the station's answer")
    m = re.match(r"run (\d+) recording", said)
    assert m, said
    started = m.group(1)
    done = page.wait_for(
        f"(t => (t.includes('run {started} complete') || t.includes('run {started} aborted')) && t)"
        "(document.getElementById('rec-message').textContent)",
        timeout=RUN_TIMEOUT_S,
        what="run finished",
    )
    assert "complete" in done or (allow_abort and "aborted" in done), done
    wait_products(page, int(started))
    return int(started)


def test_config_is_the_thesis_flume(page: Page) -> None:
    cfg = page.eval("window.tankside.api('GET', '/api/config').then(r => r.data)")
    tank = cfg["config"]["tank"]
    assert (tank["length_mm"], tank["width_mm"], tank["water_depth_mm"]) == (1530.0, 600.0, 50.0), tank


def test_setup_focus_and_exposure(page: Page, station: tuple[Any, str]) -> None:
    app, _ = station
    goto(page, "setup")
    page.wait_for("(window.tankside.cameras['cam0'] || {}).frames > 3", timeout=40, what="cam0 live")
    # focus: a focus ROI set in the form is drawn on the image, then dragged there with the mouse
    for k, v in (("x", 100), ("y", 100), ("w", 300), ("h", 200)):
        page.eval(f"document.getElementById('cam0-roi-{k}').value = '{v}'")
    page.click("#focusapply-cam0")
    page.wait_for(
        "JSON.stringify(window.tankside.cameras['cam0'].meta.focus_roi) === '[100,100,300,200]' && "
        "!document.getElementById('roibox-cam0').hidden",
        timeout=20,
        what="ROI drawn",
    )
    scale = page.eval("document.getElementById('live-cam0').clientWidth / window.tankside.cameras['cam0'].width")
    drag(page, "#roibox-cam0", 80 * scale, 40 * scale)
    roi = page.wait_for(
        "(r => r && r[0] !== 100 && r)(window.tankside.cameras['cam0'].meta.focus_roi)",
        timeout=20,
        what="ROI moved by dragging",
    )
    assert abs(roi[0] - 180) <= 2 and abs(roi[1] - 140) <= 2 and roi[2:] == [300, 200], roi
    assert page.eval("document.getElementById('cam0-roi-x').value") == str(roi[0])
    # exposure: the suggested exposure in one click
    page.wait_for(
        "(b => !b.disabled && +b.dataset.us)(document.getElementById('suggest-cam0'))",
        timeout=20,
        what="a suggested exposure",
    )
    page.click("#suggest-cam0")  # (the suggestion follows every frame: the value applied is the one shown then)
    said = page.wait_for(
        "(m => m && +m[1])(document.getElementById('msg-cam0').textContent.match(/^exposure (\\d+) µs applied$/))",
        timeout=30,
        what="applied",
    )
    assert app.state.station._live_cameras.cameras["cam0"].settings().exposure_us == int(said)
    focus = page.eval("document.getElementById('cam0-focus_mm').value")
    assert re.fullmatch(r"\d+(\.\d)?", focus), focus  # 1996.2, not 1996.246477
    shot(page, "setup")


def test_wavemaker_arm_then_record_the_armed_plan_live(page: Page, station: tuple[Any, str]) -> None:
    app, _ = station
    abs_path = arm_regular(page)  # regular, 1.5 mm at 1.7 Hz
    shot(page, "wavemaker")
    rel = abs_path.split(str(app.state.station.data_dir.resolve()) + "/")[1]
    goto(page, "record")
    page.wait_for(f"document.getElementById('rec-plan-pick').value === {json.dumps(rel)}", what="armed plan picked")
    fields(page, session="W1", duration="4", fps=FPS)
    page.type_into("#rec-tags", "workflow, first")
    page.type_into("#rec-note", "the armed plan, recorded from the Record page")
    page.click("#rec-start")
    page.wait_for(
        "/s left of 4.0 s/.test(document.getElementById('rec-time-left').textContent)", timeout=60, what="time left"
    )
    page.wait_for(
        "+document.getElementById('rec-surface-map').dataset.cells > 100", timeout=60, what="live surface map"
    )
    page.wait_for(
        "(u => !!u && u.data[0].length > 20)(window.tankside.plotChart(document.getElementById('rec-probe-plot')))",
        timeout=60,
        what="live probe traces",
    )
    shot(page, "record-live")
    done = page.wait_for(
        "(t => (t.includes('complete') || t.includes('aborted')) && t)"
        "(document.getElementById('rec-message').textContent)",
        timeout=RUN_TIMEOUT_S,
        what="run finished",
    )
    assert "complete" in done, done
    run_id = int(re.search(r"run (\d+) complete", done).group(1))  # type: ignore[union-attr]
    row = open_archive(app, app.state.station).get_run(run_id)
    assert row.plan["path"] == abs_path and row.tags == ["workflow", "first"], (row.plan, row.tags)
    shot(page, "record-done")


def test_campaign_pair_archive_review_rao(page: Page, station: tuple[Any, str]) -> None:
    app, _ = station
    goto(page, "record")
    fields(page, session="C1", duration="4", fps=FPS)
    page.type_into("#camp-name", "structure A at 1.7 Hz")
    page.eval(
        "document.getElementById('camp-wave').value = 'frequency_hz: 1.7';"
        " document.getElementById('camp-structure').value = 'structure: A'"
    )
    page.click("#camp-create")
    msg = page.wait_for(
        "(t => t.startsWith('campaign') && t)(document.getElementById('camp-create-msg').textContent)",
        what="campaign created",
    )
    assert "2 runs planned in session C1" in msg, msg
    runs = []
    for k in range(2):  # the checklist moves on by itself when a run ends
        run = record(page, "#camp-next", allow_abort=True)
        if "aborted" in text(page, "rec-message"):  # e.g. the board link timing out at load average 20+: redo it
            print(f"campaign run {run} {text(page, 'rec-message')!r}: redone from the page")
            page.wait_for(
                f"!!document.querySelector('#camp-list button.redo[data-run=\"{run}\"]')",
                timeout=30,
                what="Redo on the aborted run",
            )
            page.click(f'#camp-list button.redo[data-run="{run}"]')
            page.wait_for(
                "document.getElementById('camp-edit-msg').textContent.includes('planned again')",
                timeout=30,
                what="planned again",
            )
            run = record(page, "#camp-next")
        runs.append(run)
        page.wait_for(
            f"document.getElementById('camp-progress').textContent.includes('{k + 1} of ')",
            timeout=30,
            what="the checklist moved on",
        )
    a = open_archive(app, app.state.station)
    rows = [a.get_run(r) for r in runs]
    structure = next(r for r in rows if r.reference_run_id)
    assert structure.reference_run_id in runs and all(r.state == "complete" for r in rows)
    # Archive: the runs are listed; a row opens Review
    goto(page, "archive")
    page.click("#archive-filter button[type=submit]")
    page.wait_for(f"!!document.querySelector('#runs-table tr[data-run=\"{structure.id}\"]')", what="run listed")
    shot(page, "archive")
    # Review: the pair picked in one list (two clicks): its metadata, maps and the RAO against its reference
    goto(page, "review")
    pair = f"{structure.id}:{structure.reference_run_id}"
    page.wait_for(
        f"[...document.getElementById('rv-pair').options].some(o => o.value === '{pair}')",
        timeout=20,
        what="the campaign pair offered",
    )
    set_value(page, "rv-pair", pair)
    page.wait_for("!document.getElementById('rv-meta-table').hidden", what="metadata table")
    meta = page.eval(
        "Object.fromEntries([...document.querySelectorAll('#rv-meta-table tr')]"
        ".map(r => [r.querySelector('th').textContent, r.querySelector('td').textContent]))"
    )
    assert meta["Reference run"] == str(structure.reference_run_id) and meta["Wave"].startswith("regular"), meta
    page.wait_for(
        "['rv-amp', 'rv-phase', 'rv-xtz', 'rv-rao'].every(i => !document.getElementById(i).hidden)",
        timeout=90,
        what="maps and the RAO shown",
    )
    assert page.eval("document.getElementById('rv-motion').hidden") is True  # a water-surface run: no motion panel
    page.wait_for(
        f"document.getElementById('rv-compare-plot').dataset.runs === '{structure.id},{structure.reference_run_id}'",
        timeout=30,
        what="the pair overlaid",
    )
    shot(page, "review")
    # the surface animated in the 3D view, from a frame where the wave is in the region (2.4 s at 25 fps)
    page.eval("document.getElementById('rv-frame').value = '60'")
    page.click("#rv-show3d")
    shown = page.wait_for(
        "(t => t.startsWith('shown') && t)(document.getElementById('rv-show3d-result').textContent)",
        timeout=30,
        what="shown in the 3D view",
    )
    assert re.search(r"shown: \d+ frames", shown), shown


def _surface_pixels(png: bytes) -> int:
    """Pixels of the elevation colour map's saturated ends (coolwarm red or blue) in a screenshot."""
    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    red = (r > 150) & (g < 120) & (b < 120)
    blue = (b > 150) & (r < 120) & (g < 150)
    return int((red | blue).sum())


def test_view3d_shows_the_surface_in_the_frame(page: Page, station: tuple[Any, str]) -> None:
    app, _ = station
    view = app.state.station.view
    goto(page, "view3d")
    page.wait_for(
        "(f => !!f && !!f.contentDocument && !!f.contentDocument.querySelector('canvas'))"
        "(document.getElementById('viser-frame'))",
        timeout=60,
        what="viser canvas",
    )
    end = time.monotonic() + 30
    while not view.viewers():
        assert time.monotonic() < end, "the 3D view's client never connected"
        time.sleep(0.2)
    st = view.status()
    (x0, y0), (x1, y1) = st["region_mm"]
    box = st["surface_box_mm"]
    assert box is not None and x0 <= box[0][0] and box[1][0] <= x1 and y0 <= box[0][1] and box[1][1] <= y1, (st, box)
    # the labels too: viser draws them glyph by glyph, tens of seconds after the canvas in software WebGL
    wait_for_labels(view, next(iter(view.server.get_clients().values())))
    shot(page, "view3d")
    png = (SHOTS / "workflow-view3d.png").read_bytes()
    assert _surface_pixels(png) > 2000, "no coloured surface in the 3D view's frame"


def test_estop_every_chip_stopped_then_rearm(page: Page, station: tuple[Any, str]) -> None:
    goto(page, "setup")
    page.click("#estop")
    chips = page.wait_for(
        f"(c => c.length === 5 && c.every(e => e.textContent.includes(': stopped')) &&"
        f" c.map(e => e.textContent))({CHIPS})",
        what="every chip stopped",
    )
    assert len(chips) == 5
    shot(page, "estop")
    page.wait_for("!document.getElementById('rearm-button').hidden", what="re-arm button")
    page.click("#rearm-button")
    page.wait_for(
        f"(c => c.length === 5 && c.every(e => !e.textContent.includes('stopped')))({CHIPS})",
        timeout=30,
        what="chips re-armed",
    )
    assert text(page, "device-banner") == "" or page.eval("document.getElementById('device-banner').hidden")
    shot(page, "rearmed")
