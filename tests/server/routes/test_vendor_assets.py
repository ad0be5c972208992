"""The pages' npm-installed browser code under ``/vendor/``: signed-in only, confined to its folder, and a
station without it (``npm ci`` not run) starts, logs what is missing and answers 404 naming the fix."""

from __future__ import annotations

import logging
import os
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from station_helpers import PASSWORD, login, make_config
from tankside.server.app import create_app
from tankside.server.routes import pages
from tankside.server.security.accounts import add_user

UPLOT = "/vendor/uplot/uPlot.esm.js"  # imported by web/lib/plot.js


def _need_npm_install() -> None:
    missing = pages.missing_vendor_files()
    if missing:
        msg = f"vendor files missing ({', '.join(map(str, missing))}): run `npm ci` (make test does)"
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        pytest.skip(msg)


def test_vendor_files_need_a_session_and_stay_in_their_folder(client: TestClient) -> None:
    _need_npm_install()
    assert client.get(UPLOT).status_code == 401
    assert client.get("/vendor/uplot/uPlot.min.css").status_code == 401
    assert client.get("/login").status_code == 200  # the sign-in page needs none of them
    assert client.get("/static/pages/login.js").status_code == 200
    login(client, "technician")
    r = client.get(UPLOT)
    assert r.status_code == 200 and "javascript" in r.headers["content-type"]
    assert r.headers["x-content-type-options"] == "nosniff" and "uPlot" in r.text[:2000]
    css = client.get("/vendor/uplot/uPlot.min.css")
    assert css.status_code == 200 and css.headers["content-type"].startswith("text/css") and ".uplot" in css.text
    assert client.get("/vendor/uplot/%2e%2e/package.json").status_code == 404
    assert client.get("/vendor/uplot/..%2F..%2Fpackage.json").status_code == 404
    assert client.get("/vendor/uplot/nothing.js").status_code == 404
    assert client.get("/vendor/left-pad/index.js").status_code == 404
    page = client.get("/")  # uPlot is preloaded by the shell and imported by lib/plot.js
    assert f'<link rel="modulepreload" href="{UPLOT}">' in page.text and "/vendor/uplot/uPlot.min.css" in page.text
    assert f'import("{UPLOT}")' in client.get("/static/lib/plot.js").text


def test_missing_vendor_files_are_logged_and_named(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    monkeypatch.setattr(pages, "NODE_MODULES", tmp_path / "node_modules")  # as on a clone before `npm ci`
    app = create_app(make_config(tmp_path / "data"))
    add_user(app.state.station.db, "technician", "technician", PASSWORD)
    with caplog.at_level(logging.WARNING, logger="tankside.server.routes.pages"), TestClient(app) as c:
        warned = [r.getMessage() for r in caplog.records if r.name == "tankside.server.routes.pages"]
        assert len(warned) == 1 and "npm ci" in warned[0] and "uPlot.esm.js" in warned[0]
        login(c, "technician")
        r = c.get(UPLOT)
        assert r.status_code == 404 and "npm ci" in r.json()["detail"]
        assert c.get("/").status_code == 200  # the station itself runs; the pages say plots are unavailable
        assert c.get("/api/health").json()["status"] == "ok"
