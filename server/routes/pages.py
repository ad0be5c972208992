"""The web shell's pages and assets from ``web/`` (plain HTML, JS and CSS), and the third-party browser
code they load from the npm install (``/vendor/<package>/…``, e.g. uPlot from ``node_modules/uplot/dist``).

Only the sign-in page, the assets it needs and the favicon are public; the shell and the vendor files need a
session. The pages are ES modules (``web/lib/``, ``web/pages/``; ``docs/pages.md``).
``npm ci`` (``make run`` / ``make test`` do it) installs the vendor files; without them the station still
starts, logs a warning naming the missing files, and the pages say that plots are unavailable.
"""

from __future__ import annotations

import logging
import os
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from fastapi import APIRouter, HTTPException, Request
from fastapi.responses import FileResponse, RedirectResponse, Response
from tankside.server.security.auth import principal_of
from tankside.server.security.paths import PathEscape, safe_join

log = logging.getLogger(__name__)
WEB_DIR = Path(__file__).resolve().parents[2] / "web"
# what the sign-in page loads before anyone has signed in
PUBLIC = frozenset({"login.html", "style.css", "lib/api.js", "pages/login.js", "favicon.ico"})
# node_modules of the repository (``TANKSIDE_NODE_MODULES`` overrides: an installed package has no repository)
NODE_MODULES = Path(os.environ.get("TANKSIDE_NODE_MODULES") or WEB_DIR.parent / "node_modules")
# /vendor/<name>/ → folder under node_modules, and the files the pages load from it
VENDOR = {"uplot": ("uplot/dist", ("uPlot.esm.js", "uPlot.min.css"))}  # web/lib/plot.js imports the ES module


def missing_vendor_files(node_modules: Path | None = None) -> list[Path]:
    """The vendor files the pages load that are not installed (empty when ``npm ci`` has run)."""
    root = node_modules or NODE_MODULES
    return [root / sub / f for sub, files in VENDOR.values() for f in files if not (root / sub / f).is_file()]


@asynccontextmanager
async def _check_vendor(app: Any) -> AsyncIterator[None]:
    missing = missing_vendor_files()
    if missing:
        log.warning(
            "web pages: %d vendor file(s) missing (%s): plots will be unavailable; run `npm ci` in %s "
            "(make run does it)",
            len(missing),
            ", ".join(map(str, missing)),
            NODE_MODULES.parent,
        )
    yield


router = APIRouter(include_in_schema=False, lifespan=_check_vendor)


def _file(name: str, root: Path = WEB_DIR) -> FileResponse:
    try:
        p = safe_join(root, name)
    except PathEscape:
        raise HTTPException(404, "not found") from None
    if not p.is_file():
        raise HTTPException(404, "not found")
    return FileResponse(p, headers={"Cache-Control": "no-cache", "X-Content-Type-Options": "nosniff"})


@router.get("/")
def index(request: Request) -> Response:
    if principal_of(request) is None:
        return RedirectResponse("/login", status_code=303)
    return _file("index.html")


@router.get("/login")
def login_page() -> Response:
    return _file("login.html")


@router.get("/favicon.ico")
def favicon() -> Response:
    """The station's icon (browsers ask for it on every page, the sign-in page included)."""
    return _file("favicon.ico")


@router.get("/static/{name:path}")
def static(name: str, request: Request) -> Response:
    if name not in PUBLIC and principal_of(request) is None:
        raise HTTPException(401, "sign in first")
    return _file(name)


@router.get("/vendor/{package}/{name:path}")
def vendor(package: str, name: str, request: Request) -> Response:
    """A file of an npm-installed browser package (signed-in users only, like the shell's own assets)."""
    if principal_of(request) is None:
        raise HTTPException(401, "sign in first")
    if package not in VENDOR:
        raise HTTPException(404, "not found")
    root = NODE_MODULES / VENDOR[package][0]
    if not root.is_dir():
        raise HTTPException(404, f"{package} is not installed on the station: run `npm ci` (make run does it)")
    return _file(name, root)
