"""Issue 16, item 5 (sign-in and e-stop parts): the station stays usable when its database cannot grow.

The disk is "full" the way SQLite sees a full disk: ``PRAGMA max_page_count`` caps the file at its current
size and filler rows take the last free space, so every further write fails with SQLITE_FULL ("database or
disk is full"), the same error a full file system gives.  Sign-in, the e-stop and sign-out still answer,
through uvicorn, and say what could not be written."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import requests
from security_helpers import live_station, try_login
from sqlalchemy import event, text
from sqlalchemy.exc import OperationalError
from station_helpers import PASSWORD
from tankside.server.db import AuditEntry


def fill_database(db: Any) -> int:
    """Cap ``db``'s SQLite file where it is and fill the remaining free pages; returns the rows it took."""
    with db.engine.connect() as c:
        pages = int(c.execute(text("PRAGMA page_count")).scalar() or 0)

    def cap(conn: Any, _record: Any) -> None:
        conn.execute(f"PRAGMA max_page_count = {pages}")

    event.listen(db.engine, "connect", cap)
    db.engine.dispose()  # every connection from now on is capped
    rows = 0
    for pad in (2000, 300, 30, 0):  # big rows first, then smaller ones into what is left
        try:
            while rows < 100_000:
                with db.session() as s:
                    s.add(AuditEntry(user="filler", action="filler", detail={"pad": "x" * pad}))
                rows += 1
        except OperationalError as exc:
            assert "full" in str(exc), exc
    return rows


def test_sign_in_estop_and_sign_out_work_with_the_database_full(tmp_path: Path) -> None:
    with live_station(tmp_path / "d") as live:
        fill_database(live.st.db)
        s = requests.Session()
        r = try_login(s, live.base, "technician", PASSWORD)
        assert r.status_code == 200, r.text
        me = r.json()
        assert "full" in me["warning"], me
        h = {"X-CSRF-Token": me["csrf"]}
        assert s.get(f"{live.base}/api/me").json()["name"] == "technician"  # the in-memory session works
        stop = s.post(f"{live.base}/api/estop", headers=h)
        assert stop.status_code == 200, stop.text
        body = stop.json()
        assert body["stopped"] and "full" in body["audit_error"], body
        assert try_login(requests.Session(), live.base, "technician", "wrong password here").status_code == 401
        assert s.post(f"{live.base}/api/logout", headers=h).status_code == 200
        again = requests.Session()
        again.cookies.set("tankside_session", str(r.cookies.get("tankside_session")))
        assert again.get(f"{live.base}/api/me").status_code == 401  # signed out, though nothing could be deleted


def test_an_ended_stored_session_stays_ended_when_the_database_cannot_delete_it(tmp_path: Path) -> None:
    with live_station(tmp_path / "d") as live:
        s = requests.Session()
        r = try_login(s, live.base, "supervisor", PASSWORD)
        token = r.cookies.get("tankside_session")
        fill_database(live.st.db)
        assert s.post(f"{live.base}/api/logout", headers={"X-CSRF-Token": r.json()["csrf"]}).status_code == 200
        replay = requests.Session()
        replay.cookies.set("tankside_session", str(token))
        assert replay.get(f"{live.base}/api/me").status_code == 401


def test_a_recording_on_a_disk_that_fills_ends_aborted_and_says_so(tmp_path: Path) -> None:
    """The station's default set-up (index, run files and accounts in one data directory) on a real tmpfs that
    fills during a recording: the run ends ``aborted`` naming the full disk, ``/api/runs/{id}`` counts exactly
    the frames its journal holds, and sign-in and the e-stop still answer."""
    import time

    from disk_limits import try_mount, unavailable
    from tankside.sessions.archive.journal import Journal

    fs = tmp_path / "fs"
    why = try_mount(fs, 256)
    if why:
        unavailable(why)
    try:
        with live_station(fs / "d") as live:
            s = requests.Session()
            r = try_login(s, live.base, "technician", PASSWORD)
            s.headers["X-CSRF-Token"] = r.json()["csrf"]
            assert s.post(f"{live.base}/api/control/take", json={}).status_code == 200
            r = s.post(f"{live.base}/api/record", json={"session": "F", "duration_s": 30.0, "fps": 50.0})
            assert r.status_code == 202, r.text
            run_id = r.json()["run_id"]
            run = s.get(f"{live.base}/api/runs/{run_id}").json()
            journal = fs / "d" / run["directory"] / "journal.jsonl"
            end = time.monotonic() + 120
            while not (journal.exists() and Journal.summarize(journal).frames >= 20):
                assert time.monotonic() < end, "20 frames not journaled within 120 s"
                time.sleep(0.1)
            with open(fs / "filler.bin", "wb") as fh:  # the disk fills up
                try:
                    while True:
                        fh.write(b"\0" * (1 << 20))
                        fh.flush()
                except OSError:
                    pass
            end = time.monotonic() + 120
            while time.monotonic() < end and s.get(f"{live.base}/api/runs/{run_id}").json()["state"] == "recording":
                time.sleep(0.2)
            run = s.get(f"{live.base}/api/runs/{run_id}").json()
            assert run["state"] == "aborted" and "disk full" in run["reason"], run
            assert run["frames_recorded"] == Journal.summarize(journal).frames >= 20, run
            assert [x["state"] for x in s.get(f"{live.base}/api/runs").json()["runs"] if x["id"] == run_id] == [
                "aborted"
            ]
            assert try_login(requests.Session(), live.base, "technician", PASSWORD).status_code == 200
            stop = s.post(f"{live.base}/api/estop")
            assert stop.status_code == 200 and stop.json()["stopped"], stop.text
            (fs / "filler.bin").unlink()
    finally:
        import subprocess

        subprocess.run(["umount", "-l", str(fs)], capture_output=True)
