"""The archive index: Alembic migrations on open, run records, recovery of runs whose process died."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from rec_helpers import run_cli
from sqlalchemy import create_engine, inspect, text
from tankside.sessions.archive.index import VERSION_TABLE, Archive, migrate
from tankside.sessions.archive.journal import Journal
from tankside.sessions.errors import ArchiveError

CONTRACT = {"id", "session", "state", "frames_recorded", "frames_dropped", "started", "ended", "products"}


def test_open_runs_migrations_to_head(tmp_path: Path) -> None:
    a = Archive(tmp_path)
    insp = inspect(a.engine)
    tables = set(insp.get_table_names())
    assert {"archive_sessions", "archive_runs", "archive_campaigns", "comments", VERSION_TABLE} <= tables
    with a.engine.connect() as c:
        assert c.execute(text(f"SELECT version_num FROM {VERSION_TABLE}")).scalar() == "0002_one_comment_store"
    a.close()


def test_migration_downgrade_and_upgrade_keep_schema(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'x.sqlite'}"
    eng = create_engine(url)
    migrate(eng, "0001_archive")
    from alembic import command
    from alembic.config import Config
    from tankside.sessions.archive.index import MIGRATIONS

    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    with eng.begin() as conn:
        cfg.attributes["connection"] = conn
        command.downgrade(cfg, "base")
    assert "archive_runs" not in inspect(eng).get_table_names()
    eng.dispose()
    a = Archive(tmp_path, url)  # open upgrades again
    assert "archive_runs" in inspect(a.engine).get_table_names()
    a.close()


def test_sits_beside_the_station_database(tmp_path: Path) -> None:
    from tankside.server.db import Database

    db = Database(f"sqlite:///{tmp_path / 'tankside.sqlite'}")
    a = Archive(tmp_path)
    names = set(inspect(a.engine).get_table_names())
    assert {"users", "archive_runs"} <= names
    a.close()
    db.close()


def test_run_state_is_checked(tmp_path: Path) -> None:
    a = Archive(tmp_path)
    s = a.get_or_create_session("S")
    r = a.add_run(s.id)
    with pytest.raises(ArchiveError, match="'finished' is not one of planned"):
        a.update_run(r.id, state="finished")
    assert a.get_run(r.id).state == "planned"
    with pytest.raises(ArchiveError, match="session name"):
        a.get_or_create_session("a/b")
    a.close()


def test_recover_marks_dead_recording_interrupted(tmp_path: Path) -> None:
    a = Archive(tmp_path)
    s = a.get_or_create_session("S")
    p = subprocess.Popen(["true"])
    p.wait()
    import socket

    dead = a.add_run(s.id, state="recording", owner=f"{socket.gethostname()}:{p.pid}")
    alive = a.add_run(s.id, state="recording", owner=f"{socket.gethostname()}:{__import__('os').getpid()}")
    j = Journal(a.run_dir(dead) / "journal.jsonl")
    for i in range(7):
        j.write("frame", id=i, t=i / 100)
    j.close()
    with open(a.run_dir(dead) / "journal.jsonl", "ab") as fh:
        fh.write(b'deadbeef {"k":"frame","id":7')  # torn tail of a killed writer
    a.close()
    b = Archive(tmp_path)
    d = b.get_run(dead.id)
    assert d.state == "interrupted" and d.frames_recorded == 7 and "7 frames" in d.reason
    assert b.get_run(alive.id).state == "recording"
    b.close()


def test_runs_list_json_contract(tmp_path: Path) -> None:
    a = Archive(tmp_path)
    s = a.get_or_create_session("Wedge")
    a.add_run(s.id, state="complete", frames_recorded=12, products={"surface": "surface.nc"})
    a.add_run(a.get_or_create_session("Other").id)
    a.close()
    out = json.loads(run_cli("runs", "list", "--json", "--data-dir", str(tmp_path)).stdout)
    assert len(out) == 2 and all(CONTRACT <= set(r) for r in out)
    only = json.loads(run_cli("runs", "list", "--session", "Wedge", "--json", "--data-dir", str(tmp_path)).stdout)
    assert [(r["session"], r["state"], r["frames_recorded"], r["products"]) for r in only] == [
        ("Wedge", "complete", 12, {"surface": "surface.nc"})
    ]
