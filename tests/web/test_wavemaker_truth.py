"""The wavemaker's state on screen after what the Wavemaker page did not do itself (issue 15, server-side status):

* a plan armed on the Wavemaker page and then played by a recording on the Record page is no longer "armed" there
  (nor offered as armed on the Record page): the page says which run used it up, and Start is off;
* a run that the host's side of the link ended (the station's board-link process dies mid-run: no board fault)
  leaves the wavemaker chip not "ok": degraded or lost, naming the failure, and the page "failed".

Headless Chromium, the station on the firmware simulator (real time). Screenshots ``build/screenshots/truth-*``.
"""

from __future__ import annotations

import json
import os
import re
import signal
import time
from collections.abc import Iterator
from typing import Any

import pytest
from browser_driver import Browser, Page, require_chromium
from tankside.drivers.sim_board import SimOptions
from test_browser import SHOTS, running_station, sign_in, take_control
from test_record_plan import arm_regular, set_value, text

CHIP = "(c => c ? c.textContent : '')(document.querySelector('#devices .chip[data-device=\"wavemaker\"]'))"


@pytest.fixture(scope="module")
def station(tmp_path_factory: pytest.TempPathFactory, simulator: None) -> Iterator[tuple[Any, str]]:
    def prepare(app: Any) -> None:
        app.state.board_sim = SimOptions(speed=1.0)

    with running_station(tmp_path_factory.mktemp("wmtruth"), "wm-truth", ("technician",), prepare=prepare) as st:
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


def test_a_plan_played_by_a_recording_is_no_longer_armed(page: Page, station: tuple[Any, str]) -> None:
    app, _ = station
    abs_path = arm_regular(page)
    assert text(page, "wm-state") == "armed — press Start"
    rel = abs_path.split(str(app.state.station.data_dir.resolve()) + "/")[1]
    page.click("#nav a[href='#record']")
    page.wait_for(f"document.getElementById('rec-plan-pick').value === {json.dumps(rel)}", what="the armed plan picked")
    page.eval(
        "document.getElementById('rec-duration').value = '3'; document.getElementById('rec-fps').value = '20';"
        " document.getElementById('rec-session').value = 'T'"
    )
    page.click("#rec-start")
    page.wait_for("document.getElementById('rec-message').textContent.includes('recording')", what="run started")
    done = str(  # minutes at load average 20 on two cores (the recording, not the pages)
        page.wait_for(
            "(t => (t.includes('complete') || t.includes('aborted')) && t)"
            "(document.getElementById('rec-message').textContent)",
            timeout=300,
            what="run finished",
        )
    )
    assert "complete" in done, done
    run_id = int(re.search(r"run (\d+) complete", done).group(1))  # type: ignore[union-attr]
    # the Record page no longer offers the plan as armed
    page.wait_for(
        "![...document.getElementById('rec-plan-pick').options].some(o => o.textContent.startsWith('armed'))",
        timeout=20,
        what="no plan offered as armed",
    )
    page.click("#nav a[href='#wavemaker']")
    page.wait_for("document.getElementById('wm-state').textContent === 'idle'", timeout=20, what="not armed")
    msg = text(page, "wm-message")
    assert f"run {run_id}" in msg and "arm again" in msg, msg
    assert page.eval("document.getElementById('wm-start').disabled") is True
    page.screenshot(SHOTS / "truth-wavemaker-after-record.png")
    assert app.state.board.jobs["wavemaker"]["state"] == "idle"


def test_a_host_side_failure_is_not_ok_on_the_chip(page: Page, station: tuple[Any, str]) -> None:
    app, _ = station
    page.click("#nav a[href='#wavemaker']")
    set_value(page, "wm-type", "regular")
    for k, v in (("freq_hz", 0.5), ("amp_mm", 0.5), ("cycles", 30)):
        page.type_into(f"#wm-{k}", str(v))
    page.wait_for("document.getElementById('wm-check').textContent === \"Within the rig's limits\"", what="plan ok")
    page.wait_for("!document.getElementById('wm-arm').disabled", what="arm enabled")
    page.click("#wm-arm")
    page.wait_for("!document.getElementById('wm-start').disabled", timeout=60, what="start enabled")
    page.click("#wm-start")
    page.wait_for(
        "(m => m && +m[1] > 200)(document.getElementById('wm-state').textContent.match(/running: (\\d+)/))",
        timeout=30,
        what="run under way",
    )
    # the host's side of the link fails mid-run: the station's board-link process dies (the board itself is fine,
    # so no board fault). A frozen board is no such failure: it raises WATCHDOG once it runs again.
    os.kill(app.state.board.link.pid, signal.SIGKILL)
    try:
        page.wait_for("document.getElementById('wm-state').textContent === 'failed'", timeout=30, what="run failed")
    except AssertionError:
        print(" | ".join(text(page, e) for e in ("wm-state", "wm-message", "devices", "alarms")))
        raise
    chip = page.wait_for(f"(t => /wavemaker: (degraded|lost)/.test(t) && t)({CHIP})", timeout=20, what="chip not ok")
    assert "last run failed" in chip, chip  # the old code said "wavemaker: ok"
    assert "board fault" not in chip, chip
    page.screenshot(SHOTS / "truth-wavemaker-host-failure.png")
    time.sleep(1.0)
    assert "wavemaker: ok" not in str(page.eval(CHIP))  # and it stays so (until the next Arm succeeds)
