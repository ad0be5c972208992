"""Record joined to Wavemaker (issue 15), in headless Chromium on the firmware simulator.

A technician arms a regular wave (1.5 mm at 1.7 Hz) on the Wavemaker page; the Record page offers that plan
first, records it while showing the time left, the live probe traces and the newest surface's figures; the
absolute path the Wavemaker page shows is accepted as typed, one outside the data directory is refused naming
it; a run stopped early says how far it got (frames of planned, not 100 %); Review clears what it showed when
the run asked for does not exist.  Screenshots go to ``build/screenshots/`` (git-ignored).
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Iterator
from typing import Any

import pytest
from browser_driver import Browser, Page, require_chromium
from rec_helpers import calibrate_sim_probes
from tankside.drivers.sim_board import SimOptions
from tankside.server.archive_access import open_archive
from test_browser import SHOTS, running_station, sign_in, take_control, wait_products, wait_run_finished


@pytest.fixture(scope="module")
def station(tmp_path_factory: pytest.TempPathFactory, simulator: None) -> Iterator[tuple[Any, str]]:
    def prepare(app: Any) -> None:
        app.state.board_sim = SimOptions(speed=1.0)
        calibrate_sim_probes(app.state.station.data_dir)  # the board's probes in mm (else stored as counts)

    with running_station(
        tmp_path_factory.mktemp("recplan"), "record-plan", ("technician", "supervisor"), prepare=prepare
    ) as st:
        yield st


@pytest.fixture(scope="module")
def page(station: tuple[Any, str]) -> Iterator[Page]:
    b = Browser.launch(require_chromium())
    pg = b.new_page()
    sign_in(pg, station[1], "technician")
    take_control(pg)
    yield pg
    b.close()


def text(page: Page, el: str) -> str:
    return str(page.eval(f"document.getElementById('{el}').textContent"))


def set_value(page: Page, el: str, value: str) -> None:
    page.eval(
        f"(() => {{ const s = document.getElementById('{el}'); s.value = {json.dumps(value)};"
        " s.dispatchEvent(new Event('input', {bubbles: true}));"
        " s.dispatchEvent(new Event('change', {bubbles: true})); })()"
    )


def arm_regular(page: Page) -> str:
    """Arm 1.5 mm at 1.7 Hz, 4 cycles on the Wavemaker page; the absolute plan path it shows."""
    page.click("#nav a[href='#wavemaker']")
    set_value(page, "wm-type", "regular")
    for k, v in (("freq_hz", 1.7), ("amp_mm", 1.5), ("cycles", 4)):
        page.type_into(f"#wm-{k}", str(v))
    page.wait_for("document.getElementById('wm-check').textContent === \"Within the rig's limits\"", what="plan ok")
    page.wait_for("!document.getElementById('wm-arm').disabled", what="arm enabled")
    page.click("#wm-arm")
    shown = page.wait_for(
        "(t => t.includes('PLAN-') && t)(document.getElementById('wm-plan-path').textContent)", what="plan kept"
    )
    return str(shown).removeprefix("Plan kept: ")


def test_record_the_armed_plan_with_live_figures(page: Page, station: tuple[Any, str]) -> None:
    app, _ = station
    abs_path = arm_regular(page)
    rel = abs_path.split(str(app.state.station.data_dir.resolve()) + "/")[1]
    page.click("#nav a[href='#record']")
    page.wait_for(f"document.getElementById('rec-plan-pick').value === {json.dumps(rel)}", what="the armed plan picked")
    label = page.eval("(s => s.options[s.selectedIndex].textContent)(document.getElementById('rec-plan-pick'))")
    assert label.startswith("armed on the Wavemaker page: regular 1.7 Hz") and rel in label, label
    assert page.eval("document.getElementById('rec-plan').value") == rel
    assert abs_path in text(page, "rec-plan-info")
    page.eval(
        "document.getElementById('rec-duration').value = '4'; document.getElementById('rec-fps').value = '50';"
        " document.getElementById('rec-session').value = 'W1'"
    )
    page.click("#rec-start")
    page.wait_for("document.getElementById('rec-message').textContent.includes('recording')", what="run started")
    lefts = []
    for _ in range(2):
        t = page.wait_for(
            "(m => m && +m[1])(document.getElementById('rec-time-left').textContent"
            ".match(/^([\\d.]+) s left of 4.0 s/))",
            timeout=30,
            what="time left",
        )
        lefts.append(float(t))
        time.sleep(1.0)
    assert lefts[1] < lefts[0] <= 4.0, lefts
    page.wait_for(
        "(u => !!u && u.series.length === 4 && u.data[0].length > 20)"
        "(tankside.plotChart(document.getElementById('rec-probe-plot')))",
        timeout=30,
        what="3 live probe traces",
    )
    labels = page.eval(
        "tankside.plotChart(document.getElementById('rec-probe-plot')).series.slice(1).map(s => s.label).join()"
    )
    assert labels == "probe0 (mm),probe1 (mm),probe2 (mm)", labels
    page.wait_for(
        "document.getElementById('rec-surface').textContent.includes('η centre')",
        timeout=30,
        what="live surface figures",
    )
    page.screenshot(SHOTS / "record-plan-live.png")
    done = wait_run_finished(page)
    assert "complete" in done, done
    run_id = int(re.search(r"run (\d+) complete", done).group(1))  # type: ignore[union-attr]
    assert text(page, "run-state") == f"run {run_id} complete 200 / 200 frames"
    row = open_archive(app, app.state.station).get_run(run_id)
    assert row.plan["path"] == abs_path and row.plan["header"]["waveform"] == "regular", row.plan
    assert row.frames_recorded == 200
    surf = text(page, "rec-surface")
    peak = float(re.search(r"η min … max(-?[\d.]+) … (-?[\d.]+) mm", surf).group(2))  # type: ignore[union-attr]
    print(f"live: time left {lefts}, surface figures {surf!r}, peak {peak} mm")
    page.screenshot(SHOTS / "record-plan-done.png")


def test_absolute_plan_path_typed_and_a_run_stopped_early(page: Page, station: tuple[Any, str]) -> None:
    app, _ = station
    data = str(app.state.station.data_dir.resolve())
    abs_path = arm_regular(page)
    page.click("#nav a[href='#record']")
    set_value(page, "rec-plan", "/etc/passwd")
    page.click("#rec-start")
    refused = page.wait_for(
        "(t => t.startsWith('refused') && t)(document.getElementById('rec-message').textContent)",
        what="outside path refused",
    )
    assert "422" in refused and "outside the data directory" in refused and data in refused, refused
    set_value(page, "rec-plan", abs_path)  # as the Wavemaker page shows it
    page.eval("document.getElementById('rec-duration').value = '20'; document.getElementById('rec-fps').value = '50'")
    page.click("#rec-start")
    page.wait_for("document.getElementById('rec-message').textContent.includes('recording')", what="run started")
    page.wait_for(
        "/s left of 20.0 s/.test(document.getElementById('rec-time-left').textContent)",
        timeout=30,
        what="recording under way",
    )
    page.click("#rec-stop")
    done = wait_run_finished(page)
    assert "aborted" in done and "stopped by technician" in done, done
    state = page.wait_for(
        "(t => /aborted \\d+ \\/ 1000 frames/.test(t) && t)(document.getElementById('run-state').textContent)",
        what="aborted with its frames",
    )
    got = int(re.search(r"aborted (\d+) / 1000", state).group(1))  # type: ignore[union-attr]
    assert 0 < got < 1000 and "%" not in state, state
    assert f"ended: {got} of 1000 frames" == text(page, "rec-time-left")
    page.screenshot(SHOTS / "record-plan-aborted.png")
    print(f"stopped early: {state!r}")


def test_review_clears_when_a_run_does_not_exist(page: Page) -> None:
    wait_products(page, 1)  # the run the first test recorded
    page.click("#nav a[href='#review']")
    page.eval("document.getElementById('rv-run').value = '1'; performance.clearResourceTimings()")
    page.click("#rv-open")
    page.wait_for(
        "document.getElementById('rv-plot').dataset.run === '1' &&"
        " tankside.plotChart(document.getElementById('rv-plot')).data[0].length > 10",
        timeout=30,
        what="run 1 plotted",
    )
    page.wait_for("document.querySelectorAll('#rv-downloads a').length === 4", what="downloads")
    page.wait_for(
        "document.getElementById('rv-rao-cap').textContent.includes('no reference run')",
        timeout=30,
        what="RAO refusal in the caption",
    )
    page.wait_for(
        "['rv-amp', 'rv-phase', 'rv-xtz'].every(i => !document.getElementById(i).hidden)", timeout=60, what="maps shown"
    )
    asked = page.eval(
        "['amplitude', 'phase', 'xtz', 'rao'].map(k => performance.getEntriesByType('resource')"
        ".filter(e => e.name.endsWith(`/api/runs/1/maps/${k}.png`)).length)"
    )
    assert asked == [1, 1, 1, 1], f"requests per map (amplitude, phase, xtz, rao): {asked}"
    page.eval("document.getElementById('rv-run').value = '987654'")
    page.click("#rv-open")
    page.wait_for("document.getElementById('rv-meta').textContent.includes('987654')", what="not-found message")
    left = page.eval(
        "({ points: tankside.plotChart(document.getElementById('rv-plot')).data[0].length, maps:"
        " ['rv-amp', 'rv-phase', 'rv-xtz', 'rv-rao'].filter(i => !document.getElementById(i).hidden),"
        " downloads: document.querySelectorAll('#rv-downloads a').length })"
    )
    assert left == {"points": 0, "maps": [], "downloads": 0}, left
    page.screenshot(SHOTS / "review-missing-run.png")


def test_campaign_created_from_the_record_page(page: Page) -> None:
    page.click("#nav a[href='#record']")
    page.eval("document.getElementById('rec-session').value = 'C1'")
    page.type_into("#camp-name", "wave-structure pair")
    page.eval(
        "document.getElementById('camp-wave').value = 'frequency_hz: 1.7, 2.0';"
        " document.getElementById('camp-structure').value = 'structure: A'"
    )
    page.click("#camp-create")
    msg = page.wait_for(
        "(t => t.startsWith('campaign') && t)(document.getElementById('camp-create-msg').textContent)",
        what="campaign created",
    )
    assert "4 runs planned in session C1" in msg, msg  # each wave with structure A and as its reference
    items = page.eval("[...document.querySelectorAll('#camp-list li')].map(l => l.textContent)")
    assert len(items) == 4 and sum("reference run" in i for i in items) == 2, items
    assert sum('"frequency_hz":1.7}' in i for i in items) == 2 and sum('"frequency_hz":2}' in i for i in items) == 2
    assert not page.eval("document.getElementById('camp-next').hidden")
    page.screenshot(SHOTS / "record-campaign.png")
    page.eval("document.getElementById('camp-wave').value = 'frequency_hz'")
    page.click("#camp-create")
    bad = page.wait_for(
        "(t => t.startsWith('not created') && t)(document.getElementById('camp-create-msg').textContent)",
        what="refused",
    )
    assert "name: level" in bad, bad


def test_record_buttons_only_for_the_technician_holding_control(page: Page, station: tuple[Any, str]) -> None:
    _, base = station
    page.click("#nav a[href='#record']")
    page.wait_for("!document.getElementById('rec-start').disabled", what="Start for the control holder")
    page.click("#control-button")  # release control
    page.wait_for("document.getElementById('control-state').textContent === 'Control: free'")
    assert page.eval("document.getElementById('rec-start').disabled && document.getElementById('rec-stop').disabled")
    assert text(page, "rec-readonly") == "Take control (header) to record runs."
    sign_in(page, base, "supervisor")
    page.click("#nav a[href='#record']")
    page.wait_for("!document.getElementById('rec-readonly').hidden", what="read-only note")
    assert text(page, "rec-readonly").startswith("Read-only")
    assert page.eval(
        "['rec-start', 'rec-stop', 'camp-next', 'camp-create'].every(id => document.getElementById(id).disabled)"
    )
    page.screenshot(SHOTS / "record-supervisor.png")
