"""Record, Archive and Review pages in headless Chromium: record a run on the simulated rig, find it, review it.

Screenshots go to ``build/screenshots/`` (git-ignored).
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from browser_driver import Browser, Page
from test_browser import SHOTS, running_station, sign_in, take_control, wait_products, wait_run_finished

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sessions"))
from rec_helpers import calibrate_sim_probes, write_plan

TRACES = (
    "(() => { const u = tankside.plotChart(document.getElementById('rv-plot')); return !!u &&"
    " document.querySelectorAll('#rv-plot .uplot').length === 1 && u.series.length === 5 &&"
    " u.data.slice(1).filter(c => c.filter(v => v !== null).length > 20).length === 4 })()"
)
MAPS_LOADED = (
    "['rv-amp', 'rv-phase', 'rv-xtz'].every(i => { const m = document.getElementById(i);"
    " return !m.hidden && m.complete && m.naturalWidth > 0 })"
)


@pytest.fixture(scope="module")
def station(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Any, str]]:
    data = tmp_path_factory.mktemp("station")
    (data / "plans").mkdir()
    write_plan(data / "plans" / "PLAN.csv")
    calibrate_sim_probes(data)  # the board's probes in mm (uncalibrated they are stored as counts)
    with running_station(data, "rec-test", ("technician", "supervisor")) as st:
        yield st


def _record_page(browser: Browser, base: str) -> Page:
    """A technician holding control, on the Record page."""
    page = browser.new_page()
    sign_in(page, base, "technician")
    take_control(page)
    page.click("#nav a[href='#record']")
    return page


def test_record_find_review_comment(browser: Browser, station: tuple[Any, str]) -> None:
    _app, base = station
    page = _record_page(browser, base)
    page.eval(
        "document.getElementById('rec-plan').value = 'plans/PLAN.csv'; "
        "document.getElementById('rec-duration').value = '1.5'; "
        "document.getElementById('rec-session').value = 'B1'"
    )
    page.click("#rec-start")
    page.wait_for("document.getElementById('rec-message').textContent.includes('recording')", what="run started")
    done = wait_run_finished(page)
    assert "complete" in done, done
    page.wait_for(
        "document.getElementById('rec-progress').textContent.startsWith('frames 150 / 150, dropped 0')",
        what="final frame counters",
    )
    page.screenshot(SHOTS / "record.png")
    page.click("#nav a[href='#archive']")
    page.eval(
        "document.getElementById('f-session').value = 'B1'; document.getElementById('f-state').value = 'complete'"
    )
    page.click("#f-apply")
    page.wait_for("document.querySelectorAll('#runs-table tbody tr').length === 1", what="run in the archive")
    page.eval("document.getElementById('f-state').value = 'aborted'")
    page.click("#f-apply")
    page.wait_for("document.querySelectorAll('#runs-table tbody tr').length === 0", what="state filter")
    page.eval("document.getElementById('f-state').value = ''")
    page.click("#f-apply")
    page.wait_for("document.querySelectorAll('#runs-table tbody tr').length === 1")
    page.screenshot(SHOTS / "archive.png")
    run_id = int(page.eval("document.querySelector('#runs-table tbody tr').dataset.run"))
    wait_products(page, run_id)
    page.click("#runs-table tbody tr")
    page.wait_for(TRACES, what="η + 3 probe traces in a uPlot chart")
    labels = page.eval(
        "tankside.plotChart(document.getElementById('rv-plot')).series.slice(1).map(s => s.label).join()"
    )
    assert labels == "η centre node (mm),probe0 (mm),probe1 (mm),probe2 (mm)", labels
    meta = page.eval(
        "Object.fromEntries([...document.querySelectorAll('#rv-meta-table tr')]"
        ".map(tr => [tr.cells[0].textContent, tr.cells[1].textContent]))"
    )  # the metadata table
    assert meta["State"] == "complete" and meta["Frames"] == "150 recorded, 0 dropped", meta
    page.wait_for(MAPS_LOADED, timeout=30, what="amplitude, phase and XTZ figures (matplotlib PNGs) loaded")
    sizes = page.eval("['rv-amp', 'rv-phase', 'rv-xtz'].map(i => document.getElementById(i).naturalWidth)")
    assert all(w > 300 for w in sizes), sizes
    page.wait_for("document.getElementById('rv-rao-cap').textContent.includes('no reference run')", what="RAO refusal")
    assert page.eval("document.getElementById('rv-rao').hidden") is True
    page.eval("document.getElementById('rv-plot').scrollIntoView({block: 'center'})")
    page.screenshot(SHOTS / "review-plots.png")
    links = page.eval("[...document.querySelectorAll('#rv-downloads a')].map(a => a.getAttribute('href')).join()")
    assert f"/api/runs/{run_id}/export/rrd" in links

    sup = browser.new_page()
    sign_in(sup, base, "supervisor")
    sup.click("#nav a[href='#review']")
    sup.eval(f"document.getElementById('rv-run').value = '{run_id}'")
    sup.click("#rv-open")
    sup.wait_for(TRACES)
    sup.wait_for(MAPS_LOADED, timeout=30)
    sup.type_into("#rv-comment", "wave looks clean")
    sup.click("#rv-comment-add")
    sup.wait_for(
        "document.getElementById('rv-comments').textContent.includes('supervisor: wave looks clean')",
        what="comment listed",
    )
    sup.screenshot(SHOTS / "review.png")
    status = sup.eval(
        "fetch('/api/record', {method: 'POST', headers: {'Content-Type': 'application/json'},"
        " body: JSON.stringify({session: 'B1', duration_s: 1})}).then(r => r.status)"
    )
    assert status in (403, 409)  # a supervisor never starts a recording


def test_record_until_the_reflection(browser: Browser, station: tuple[Any, str]) -> None:
    """Stop → 'when the wall reflection reaches the region': the flume fields appear, the duration is the station's."""
    _app, base = station
    page = _record_page(browser, base)
    assert page.eval("document.getElementById('rec-flume').hidden") is True
    page.eval(
        "const s = document.getElementById('rec-stop-at'); s.value = 'reflection'; s.dispatchEvent(new Event('change'))"
    )
    assert page.eval("document.getElementById('rec-flume').hidden") is False
    assert page.eval("document.getElementById('rec-duration').disabled") is True
    page.eval(
        "document.getElementById('rec-plan').value = 'plans/PLAN.csv';"
        " document.getElementById('rec-session').value = 'R1'"
    )
    page.click("#rec-start")  # no flume stored for R1 yet: refused in words
    page.wait_for("document.getElementById('rec-message').textContent.startsWith('refused (422)')", what="refusal")
    page.eval(
        "document.getElementById('rec-flume-length').value = '300'; document.getElementById('rec-roi-x0').value"
        " = '50'; document.getElementById('rec-roi-x1').value = '150'; "
        "document.getElementById('rec-depth').value = '50'"
    )
    page.click("#rec-start")
    text = page.wait_for(
        "(() => { const t = document.getElementById('rec-message').textContent;"
        " return t.includes('stops when the wall reflection') ? t : false })()",
        what="started",
    )
    duration = float(text.split("(")[1].split(" s")[0])
    done = wait_run_finished(page)
    assert "complete" in done, done
    page.wait_for(
        f"document.getElementById('rec-progress').textContent.startsWith('frames {round(duration * 100)} /')",
        what="frames of the reflection-free duration",
    )
