"""One comment store: run comments are the station's ``comments`` rows with subject ``run/<id>``.

Migration 0002 moves comments of an older archive there (and back on downgrade); both routes, the Review
page's ``/api/runs/<id>/comments`` and the station's ``/api/comments``, read and write the same rows; the
archive is opened (and interrupted runs recovered) when the station starts, before any archive request.
"""

from __future__ import annotations

import datetime as dt
import socket
from pathlib import Path

from fastapi.testclient import TestClient
from sqlalchemy import create_engine, inspect, text
from station_helpers import PASSWORD, login, make_config
from tankside.server.app import create_app
from tankside.server.security.accounts import add_user
from tankside.sessions.archive.index import MIGRATIONS, Archive, migrate


def _alembic(eng: object, verb: str, rev: str) -> None:
    from alembic import command
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    with eng.begin() as conn:  # type: ignore[attr-defined]
        cfg.attributes["connection"] = conn
        getattr(command, verb)(cfg, rev)


def test_migration_moves_run_comments_into_the_station_store(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'tankside.sqlite'}"
    eng = create_engine(url)
    migrate(eng, "0001_archive")
    at = dt.datetime(2026, 5, 1, 12, 0, 0)
    with eng.begin() as c:
        c.execute(
            text(
                "INSERT INTO archive_sessions (id, name, created, rig_config, calibration, structure, "
                "probe_calibrations, camera_presets, notes, tags) VALUES "
                "(1, 'S', :at, '{}', '{}', '{}', '{}', '{}', '', '[]')"
            ),
            {"at": at},
        )
        for rid in (1, 2):
            c.execute(
                text(
                    "INSERT INTO archive_runs (id, session_id, role, factors, plan, waveform, camera_settings,"
                    " operator, mode, fps, duration_s, state, reason, frames_planned, frames_recorded, "
                    "frames_dropped, created, products, directory, owner, tags, notes) VALUES (:id, 1, 'run',"
                    " '{}', '{}', '', '{}', '', 'raw', 100, 1, 'complete', '', 0, 0, 0, :at, '{}', '', '',"
                    " '[]', '')"
                ),
                {"id": rid, "at": at},
            )
        c.execute(
            text(
                "INSERT INTO archive_run_comments (run_id, at, user, text) VALUES "
                "(2, :at, 'sup', 'phase looks off'), (1, :at, 'ann', 'clean')"
            ),
            {"at": at},
        )
    _alembic(eng, "upgrade", "head")
    assert "archive_run_comments" not in inspect(eng).get_table_names()
    with eng.connect() as c:
        rows = c.execute(text("SELECT subject, user, text, at FROM comments ORDER BY id")).all()
    assert [tuple(r[:3]) for r in rows] == [("run/2", "sup", "phase looks off"), ("run/1", "ann", "clean")]
    assert str(rows[0][3]).startswith("2026-05-01 12:00:00")
    with eng.begin() as c:  # a comment on something that is not a run stays behind on downgrade
        c.execute(
            text("INSERT INTO comments (at, user, subject, text) VALUES (:at, 'x', 'session/S', 'n')"), {"at": at}
        )
    _alembic(eng, "downgrade", "0001_archive")
    with eng.connect() as c:
        back = c.execute(text("SELECT run_id, user, text FROM archive_run_comments ORDER BY id")).all()
    assert [tuple(r) for r in back] == [(2, "sup", "phase looks off"), (1, "ann", "clean")]
    eng.dispose()


def test_both_routes_share_one_store_and_the_archive_opens_at_start(tmp_path: Path) -> None:
    data = tmp_path / "data"
    a = Archive(data)
    dead = f"{socket.gethostname()}:999999999"  # a pid that cannot exist: the recording process is gone
    run_id = a.add_run(a.get_or_create_session("S").id, state="recording", owner=dead).id
    a.close()
    app = create_app(make_config(data))
    for role in ("technician", "supervisor"):
        add_user(app.state.station.db, role, role, PASSWORD)
    with TestClient(app) as tech:
        assert app.state.archive_recovered == [run_id]  # recovered at start, no archive request yet
        sup = TestClient(app)
        login(tech, "technician")
        login(sup, "supervisor")
        assert sup.post(f"/api/runs/{run_id}/comments", json={"text": "wave looks clean"}).status_code == 201
        assert sup.post("/api/comments", json={"subject": f"run/{run_id}", "text": "and phase"}).status_code == 201
        assert sup.post("/api/runs/999/comments", json={"text": "x"}).status_code == 404
        via_run = tech.get(f"/api/runs/{run_id}/comments").json()["comments"]
        via_station = tech.get("/api/comments", params={"subject": f"run/{run_id}"}).json()["comments"]
        assert [c["text"] for c in via_run] == ["wave looks clean", "and phase"]
        assert [(c["id"], c["text"], c["user"]) for c in via_run] == [
            (c["id"], c["text"], c["user"]) for c in via_station
        ]
        assert tech.get(f"/api/runs/{run_id}").json()["state"] == "interrupted"
    from sqlalchemy import select
    from tankside.server.db import AuditEntry

    with app.state.station.db.session() as s:
        targets = s.scalars(select(AuditEntry.target).where(AuditEntry.action == "comment.add")).all()
    assert targets == [f"run/{run_id}", f"run/{run_id}"]
