"""The station's run archive for request handlers: one :class:`~tankside.sessions.archive.index.Archive` per app.

Opened when the station starts (:func:`archive_lifespan`, the lifespan of the run routes' router, which
FastAPI merges into the app's): that runs the migrations and marks runs left ``recording`` by a dead process
(a killed station) ``interrupted`` before the first request.  An app used without its lifespan (a bare
``TestClient``) opens it on first use instead.  ``app.state.recording`` holds the one recording in progress.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from fastapi import Depends, FastAPI, HTTPException, Request
from tankside.sessions.archive import run_files as rf
from tankside.sessions.archive.index import Archive

from .station import Station, get_station

_lock = threading.Lock()
log = logging.getLogger("tankside.archive")


def open_archive(app: Any, st: Station) -> Archive:
    """The app's archive, opened (migrated, recovered) on the first call."""
    with _lock:
        a: Archive | None = getattr(app.state, "archive", None)
        if a is None:
            a = Archive(st.data_dir, st.config.station.database_url, recover=False)
            fixed = a.recover()
            if fixed:
                log.warning("runs %s were left recording by a process that is gone: marked interrupted", fixed)
                threading.Thread(target=_finalize, args=(a, fixed), name="finalize-interrupted", daemon=True).start()
            app.state.archive = a
            app.state.archive_recovered = fixed
            app.state.recording = st.recording
        return a


def _finalize(a: Archive, run_ids: list[int]) -> None:
    """Make the interrupted runs' products in the background (start-up does not wait for it)."""
    from tankside.sessions.reconstruct.reprocess import finalize_interrupted

    try:
        for rid, what in finalize_interrupted(a, run_ids).items():
            log.warning("interrupted run %d: %s", rid, what)
    except Exception:  # a closed archive at shutdown, say: logged, the runs stay as recovered
        log.exception("finalising interrupted runs %s failed", run_ids)


@asynccontextmanager
async def archive_lifespan(app: FastAPI) -> AsyncIterator[None]:
    """Open the archive at station start (recovery of interrupted runs); stop a recording and close at the end."""
    open_archive(app, app.state.station)
    try:
        yield
    finally:
        rs = getattr(app.state, "recording", {})
        if rs.get("recorder") is not None and rs.get("thread") is not None and rs["thread"].is_alive():
            rs["recorder"].request_stop("station shut down")
            rs["thread"].join(timeout=30)
        for th in list(rs.get("finishing", {}).values()):  # earlier runs' products (their own processes)
            th.join(timeout=30)
        a = getattr(app.state, "archive", None)
        if a is not None:
            a.close()
            app.state.archive = None


def get_archive(request: Request, st: Station = Depends(get_station)) -> Archive:
    return open_archive(request.app, st)


def reference_products(a: Archive, run: Any) -> Path | None:
    """The ``PRODUCTS.nc`` path of ``run``'s reference run (the file may not exist yet), or None without one."""
    if not run.reference_run_id:
        return None
    return a.run_dir(a.get_run(run.reference_run_id)) / rf.PRODUCTS


def find_run(a: Archive, run_id: int) -> tuple[Any, str]:
    for r, n in a.runs():
        if r.id == run_id:
            return r, n
    raise HTTPException(404, f"no run with id {run_id}")
