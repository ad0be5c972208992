"""Review page, motion-capture panel, in headless Chromium: record a free-decay run of the simulated float from the
Record page (Scene: floating body — free decay), open it in Review, click the first pair in both images with real
mouse events (positions from the candidates the API returns), track, and read the plots, ζ and the power.

Then compare the tracks with a QTM 6D export uploaded through the page's file input.

Screenshots: ``build/screenshots/review-motion.png``, ``review-compare.png`` (git-ignored).
"""

from __future__ import annotations

import json
import re
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from browser_driver import Browser, Page
from test_browser import SHOTS, running_station, sign_in, take_control, wait_products, wait_run_finished


@pytest.fixture(scope="module")
def station(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Any, str]]:
    with running_station(tmp_path_factory.mktemp("station"), "mc-test") as st:
        yield st


def _record(page: Page, scene: str, mode: str, duration: str, fps: str) -> int:
    page.click("#nav a[href='#record']")
    page.eval(
        f"document.getElementById('rec-duration').value = '{duration}';"
        f"document.getElementById('rec-fps').value = '{fps}';"
        f"document.getElementById('rec-mode').value = '{mode}';"
        f"document.getElementById('rec-body').value = '{scene}';"
        "document.getElementById('rec-body').dispatchEvent(new Event('change'));"
        "document.getElementById('rec-session').value = 'float';"
        "document.getElementById('rec-message').textContent = ''"
    )
    page.click("#rec-start")
    started = page.wait_for(
        "(() => { const t = document.getElementById('rec-message').textContent;"
        " if (t.startsWith('refused')) return t;"
        " const m = /run (\\d+) (recording|complete)/.exec(t); return m ? m[1] : false })()",
        what="run started",
    )
    assert started.isdigit(), started
    done = wait_run_finished(page)
    assert "complete" in done, done
    wait_products(page, int(started))
    return int(started)


def _click_pixel(page: Page, camera: int, u: float, v: float) -> None:
    """A real mouse click (the browser's mouse events) on image pixel (u, v) of one camera's view."""
    pos = page.eval(
        f"(() => {{ const s = document.getElementById('mc-svg-{camera}');"
        " s.scrollIntoView({block: 'center'}); const r = s.getBoundingClientRect(), vb = s.viewBox.baseVal;"
        f" return [r.left + ({u} + 0.5) * r.width / vb.width,"
        f" r.top + ({v} + 0.5) * r.height / vb.height] }})()"
    )
    page.pw.mouse.click(pos[0], pos[1])


def test_click_pairs_track_decay_power(browser: Browser, station: tuple[Any, str]) -> None:
    _app, base = station
    page = browser.new_page()
    sign_in(page, base, "technician")
    take_control(page)
    rid = _record(page, "decay", "dots", "6", "25")
    assert page.eval("document.getElementById('rec-mode').value") == "raw"  # a body is recorded in raw mode
    page.eval(f"document.getElementById('rv-run').value = '{rid}'; location.hash = '#review'")
    page.click("#rv-open")
    page.wait_for(
        "!document.getElementById('mc-body').hidden && ['mc-img-0', 'mc-img-1'].every(i => {"
        " const m = document.getElementById(i); return m.complete && m.naturalWidth === 320 })",
        timeout=30,
        what="first frame pair shown",
    )
    status = page.eval("document.getElementById('mc-status').textContent")
    assert "Simulated float (decay; true ζ 0.06" in status and "4 candidate(s) left, 4 right" in status, status
    assert page.eval("document.querySelectorAll('#mc-svg-0 .mc-cand').length") == 4
    cand = page.eval(f"fetch('/api/runs/{rid}/markers/first').then(r => r.json())")
    assert cand["match"] is not None and len(cand["match"]) == 4
    for i_left, i_right in cand["match"]:  # which right candidate is whose partner: the epipolar oracle
        _click_pixel(page, 0, *cand["cameras"][0][i_left])
        _click_pixel(page, 1, *cand["cameras"][1][i_right])
    assert page.eval("document.querySelectorAll('#mc-pairs li').length") == 4
    assert page.eval("document.getElementById('mc-help').textContent").startswith("4 of 4 marker(s) paired")
    page.click("#mc-clear")
    assert page.eval("document.querySelectorAll('#mc-pairs li').length") == 0
    for i_left, i_right in cand["match"]:
        _click_pixel(page, 0, *cand["cameras"][0][i_left])
        _click_pixel(page, 1, *cand["cameras"][1][i_right])
    sent = page.eval("JSON.stringify([...document.querySelectorAll('#mc-pairs li')].map(l => l.textContent))")
    assert len(json.loads(sent)) == 4
    page.click("#mc-track")
    page.wait_for(
        "document.getElementById('mc-track-status').textContent.startsWith('Tracked 150 frame pairs')",
        timeout=60,
        what="tracking finished",
    )
    assert "4 markers, 100.0 % measured" in page.eval("document.getElementById('mc-track-status').textContent")
    page.wait_for(
        "(() => { const u = tankside.plotChart(document.getElementById('mc-plot-z'));"
        " return !!u && u.series.length === 5"
        " && u.data.slice(1).every(c => c.filter(v => v !== null).length > 100) })()",
        what="z of 4 markers plotted",
    )
    n_pitch = page.eval(
        "tankside.plotChart(document.getElementById('mc-plot-body')).data[1].filter(v => v !== null).length"
    )
    assert n_pitch > 100
    assert page.eval("document.getElementById('mc-start').value") == "0.5"  # the release time, from run.json
    page.eval(
        "document.getElementById('mc-inertia').value = '1.4533'; document.getElementById('mc-stiffness').value = '62.4'"
    )
    page.click("#mc-decay-run")
    text = page.wait_for(
        "(() => { const t = document.getElementById('mc-decay-result').textContent;"
        " return t.includes('ζ') ? t : false })()",
        what="ζ printed",
    )
    zeta = float(re.search(r"ζ \(damping ratio\)([0-9.]+)", text).group(1))  # type: ignore[union-attr]
    assert zeta == pytest.approx(0.06, rel=0.01), text
    assert "critical damping" in text and "N·m·s/rad" in text
    peaks = page.eval(
        "tankside.plotChart(document.getElementById('mc-plot-decay')).data[2].filter(v => v !== null).length"
    )
    assert peaks >= 6
    page.eval("document.getElementById('mc-window').value = '0.5:5'")
    page.click("#mc-power-run")
    ptext = page.wait_for(
        "(() => { const t = document.getElementById('mc-power-result').textContent;"
        " return t.includes('full scale') ? t : false })()",
        what="mean power printed",
    )
    assert "mean power, model" in ptext and "W" in ptext
    page.eval("document.getElementById('mc-window').value = '9:1'")
    page.click("#mc-power-run")
    page.wait_for("document.getElementById('mc-power-result').textContent.includes('t0 < t1')", what="refusal shown")
    page.eval("document.getElementById('mc-window').value = '0.5:5'")
    page.click("#mc-power-run")
    page.wait_for("document.getElementById('mc-power-result').textContent.includes('full scale')")
    page.viewport(1366, 2000)
    page.eval("document.getElementById('rv-motion').scrollIntoView({block: 'start'})")
    page.screenshot(SHOTS / "review-motion.png")
    page.viewport()  # the window's size again

    wave = _record(page, "", "dots", "1", "25")  # an ordinary water-surface run: no motion-capture panel
    page.eval(f"document.getElementById('rv-run').value = '{wave}'; location.hash = '#review'")
    page.click("#rv-open")
    page.wait_for(f"document.getElementById('rv-plot').dataset.run === '{wave}'", what="the surface run opened")
    assert page.eval("document.getElementById('rv-motion').hidden") is True  # the panel is for floating bodies
    assert page.eval("document.getElementById('mc-body').hidden") is True


def _tracked_run(page: Page, app: Any) -> int:
    """A free-decay run of this station with marker tracks: the one the test above tracked, else one recorded now."""
    from tankside.server.archive_access import open_archive

    a = open_archive(app, app.state.station)
    for r, _session in a.runs(state="complete"):
        d = a.run_dir(r)
        body = (json.loads((d / "run.json").read_text()).get("rig") or {}).get("body") or {}
        if (d / "tracks.nc").exists() and body.get("motion") == "decay":
            return int(r.id)
    return _record_and_track(page, "decay", "6", "25")


def _record_and_track(page: Page, scene: str, duration: str, fps: str) -> int:
    """Record a float run from the Record page and track it through the API (automatic first-pair match)."""
    take_control(page)
    rid = _record(page, scene, "raw", duration, fps)
    st = page.eval(f"tankside.api('POST', '/api/runs/{rid}/tracks', {{}}).then(r => r.status)")
    assert st == 202, st
    page.wait_for(
        f"fetch('/api/runs/{rid}/tracks/status').then(r => r.json()).then(s => s.state === 'done')",
        timeout=60,
        what="tracked",
    )
    return rid


def test_compare_with_a_qtm_6d_export(browser: Browser, station: tuple[Any, str], tmp_path: Path) -> None:
    """Upload a QTM 6D export of the float's true pitch (QTM's clock 0.137 s ahead, its zero level) through the file
    input (set_input_files): both traces and S − Q plotted, the lag and the release-angle offset recovered."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sessions"))
    from qtm_files import write_qtm_6d
    from tankside.pipeline.flume.body import PitchingBody
    from tankside.server.archive_access import open_archive

    app, base = station
    page = browser.new_page()
    sign_in(page, base, "technician")
    rid = _tracked_run(page, app)
    a = open_archive(app, app.state.station)
    b = json.loads((a.run_dir(a.get_run(rid)) / "run.json").read_text())["rig"]["body"]
    body = PitchingBody(**{**b, "hinge_mm": tuple(b["hinge_mm"]), "markers_mm": tuple(map(tuple, b["markers_mm"]))})
    lead = 0.137
    t_q = np.arange(0.0, 6.2, 0.01)
    pitch = np.degrees(body.pitch_rad(t_q - lead)) + np.random.default_rng(3).normal(0, 0.005, t_q.size)
    z = np.zeros_like(t_q)
    ref = write_qtm_6d(
        tmp_path / "float_6D.tsv", t_q, np.stack([z, z, z + 50], 1), np.stack([z, pitch, z], 1), name="FLOAT"
    )

    page.eval(f"document.getElementById('rv-run').value = '{rid}'; location.hash = '#review'")
    page.click("#rv-open")
    page.wait_for("!document.getElementById('mc-results').hidden", timeout=30, what="tracks shown")
    assert page.eval("document.getElementById('mc-cmp-q').value") == "pitch"  # 4 markers: the body pitch
    page.pw.set_input_files("#mc-ref-file", str(ref))
    assert page.eval("document.getElementById('mc-ref-file').files[0].name") == "float_6D.tsv"

    page.eval("document.getElementById('mc-cmp-q').value = 'distance'")  # a 6D file holds no marker distance
    page.click("#mc-compare-run")
    refused = page.wait_for(
        "(() => { const t = document.getElementById('mc-compare-status').textContent;"
        " return t.startsWith('Comparison refused') ? t : false })()",
        what="refusal shown",
    )
    assert "(422)" in refused and "not in a 6D export" in refused, refused

    page.eval(
        "document.getElementById('mc-cmp-q').value = 'pitch';"
        " document.getElementById('mc-cmp-offset').checked = true;"
        " document.getElementById('mc-cmp-min').value = '2'"
    )
    page.click("#mc-compare-run")
    page.wait_for(
        "document.getElementById('mc-compare-status').textContent.includes('against FLOAT pitch')",
        timeout=30,
        what="comparison shown",
    )
    page.wait_for(
        "(() => { const u = tankside.plotChart(document.getElementById('mc-plot-cmp'));"
        " return !!u && u.series.length === 3 && u.data.slice(1).every(c => c.filter(v => v !== null).length"
        " > 100) })()",
        what="both traces plotted",
    )
    diff = page.eval("tankside.plotChart(document.getElementById('mc-plot-diff')).data[1].filter(v => v !== null)")
    assert len(diff) > 100 and max(abs(v) for v in diff) < 0.3  # degrees: S − Q after the offset
    text = page.eval("document.getElementById('mc-compare-result').textContent")
    lag = float(re.search(r"lag \(S behind Q\)(-?[0-9.]+) s", text).group(1))  # type: ignore[union-attr]
    offset = float(re.search(r"offset removed(-?[0-9.]+) deg", text).group(1))  # type: ignore[union-attr]
    rmse = float(re.search(r"RMSE \(eq. 4.7\)([0-9.e-]+) deg", text).group(1))  # type: ignore[union-attr]
    print(
        f"\nthrough the page: lag {lag} s (true {-lead}), offset {offset}° (release {body.pitch0_deg}°), "
        f"RMSE {rmse}°; {text}"
    )
    assert lag == pytest.approx(-lead, abs=0.004)
    assert offset == pytest.approx(-body.pitch0_deg, abs=0.05)
    assert rmse < 0.05 and "mean % difference" in text
    page.viewport(1366, 1400)
    page.eval("document.getElementById('mc-compare').scrollIntoView({block: 'start'})")
    page.screenshot(SHOTS / "review-compare.png")
    page.viewport()  # the window's size again


def test_rao_panel(browser: Browser, station: tuple[Any, str]) -> None:
    """The RAO sub-panel: on the tracked free-decay run it refuses (no regular-wave response); on a regular-wave float
    run recorded and tracked here (no plan) the frequency comes from the front probe, both traces are plotted, and
    a window outside the record is refused in words."""
    app, base = station
    page = browser.new_page()
    sign_in(page, base, "technician")

    def open_run(rid: int, motion: str) -> None:  # once per run: a reopen would reset the panel under a click
        page.eval(f"document.getElementById('rv-run').value = '{rid}'; location.hash = '#review'")
        page.click("#rv-open")
        page.wait_for(
            f"document.getElementById('mc-status').textContent.includes('Simulated float ({motion};')"
            " && !document.getElementById('mc-results').hidden",
            timeout=30,
            what=f"{motion} run's tracks",
        )

    def rao(window: str, words: str) -> str:
        page.eval(
            f"document.getElementById('mc-rao-window').value = '{window}';"
            " document.getElementById('mc-rao-result').textContent = ''"
        )
        page.click("#mc-rao-run")
        return str(
            page.wait_for(
                "(() => { const t = document.getElementById('mc-rao-result').textContent;"
                f" return t.includes({json.dumps(words)}) ? t : false }})()",
                what=words,
            )
        )

    open_run(_tracked_run(page, app), "decay")
    text = rao("", "refused")
    assert "free-decay run" in text, text
    rid = _record_and_track(page, "regular", "5", "50")
    open_run(rid, "regular")
    refused = rao("0:99", "refused")
    assert "outside" in refused or "window" in refused, refused
    text = rao("2:4.9", "RAO, model")
    assert "(from the probe)" in text and "deg/m" in text, text
    value = float(re.search(r"RAO, model([0-9.]+) deg/m", text).group(1))  # type: ignore[union-attr]
    assert value == pytest.approx(2000.0, rel=0.01), text  # SimRigSpec.BODY_RAO_DEG_PER_MM × 1000
    page.wait_for(
        "(() => { const u = tankside.plotChart(document.getElementById('mc-plot-rao'));"
        " return !!u && u.series.length === 3 && u.data.slice(1).every(c => c.filter(v => v !== null).length"
        " > 50) })()",
        what="motion and probe plotted",
    )
    page.eval("document.getElementById('mc-rao').scrollIntoView({block: 'center'})")
    page.screenshot(SHOTS / "review-rao.png")
