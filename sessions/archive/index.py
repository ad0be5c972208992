"""The run archive index (SQLAlchemy 2): sessions, campaigns and runs.

SQLite file ``tankside.sqlite`` in the data directory by default (the station's own database file,
tables side by side), PostgreSQL or any SQLAlchemy URL otherwise.  The schema is owned by the Alembic
migrations in ``sessions/migrations/`` (version table ``archive_alembic_version``), run on every open,
so an older archive is upgraded in place.  Times are UTC, timezone-naive (SQLite has no zones).

Comments on runs live in the station's one comment store (the ``comments`` table of ``server/db.py``, same
database) under the subject :func:`run_subject` — ``run/<id>``; migration ``0002`` moved the archive's former
``archive_run_comments`` there.

Run states: ``planned → recording → complete | aborted``; a run left ``recording`` by a process that is
gone is set from its journal by :meth:`Archive.recover` (called on open): the journal's ``stop`` line when it
has one (the run ended but its row could not be written), else ``interrupted``.

A full disk (or a read-only index) must not make the station lie about a run: an update of a run row that the
database refuses for want of space is **held** in memory, shown by every read of this archive (``get_run``,
``runs``), written as soon as the database accepts writes again, and listed by :attr:`Archive.held`.
"""

from __future__ import annotations

import datetime as dt
import logging
import os
import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from sqlalchemy import JSON, ForeignKey, Integer, String, Text, create_engine, event, select
from sqlalchemy.engine import Engine
from sqlalchemy.exc import OperationalError
from sqlalchemy.orm import DeclarativeBase, Mapped, Session, mapped_column, sessionmaker
from tankside.sessions.archive import run_files as rf
from tankside.sessions.errors import ArchiveError, NotFoundError

STATES = ("planned", "recording", "complete", "aborted", "interrupted")
MIGRATIONS = Path(__file__).resolve().parents[1] / "migrations"
VERSION_TABLE = "archive_alembic_version"
HELD_RETRY_S = 2.0  # how often reads retry writing held run updates
# what SQLite and PostgreSQL say when the disk (or the database file) cannot take a write
_STORAGE_WORDS = ("full", "disk i/o", "no space", "readonly", "read-only", "could not extend")
log = logging.getLogger(__name__)


def storage_refused(exc: BaseException) -> bool:
    """Whether ``exc`` is the database refusing a write for want of space (or a read-only file)."""
    return isinstance(exc, OperationalError) and any(w in str(exc).lower() for w in _STORAGE_WORDS)


def utcnow() -> dt.datetime:
    return dt.datetime.now(dt.UTC).replace(tzinfo=None)


class ArchiveBase(DeclarativeBase):
    """Declarative base of the archive's tables (separate from the station's accounts)."""


class SessionRow(ArchiveBase):
    """One measurement session: rig configuration, calibration, depth, structure, probe calibrations."""

    __tablename__ = "archive_sessions"
    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(128), unique=True, index=True)
    created: Mapped[dt.datetime] = mapped_column(default=utcnow)
    rig_config: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    calibration: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    water_depth_mm: Mapped[float | None] = mapped_column(default=None)
    structure: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)  # description, outline_mm [[x,y],...]
    probe_calibrations: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    camera_presets: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    notes: Mapped[str] = mapped_column(Text, default="")
    tags: Mapped[list[str]] = mapped_column(JSON, default=list)


class CampaignRow(ArchiveBase):
    """A test matrix (factors × levels × repeats) of a session; its checklist items are planned runs."""

    __tablename__ = "archive_campaigns"
    id: Mapped[int] = mapped_column(primary_key=True)
    session_id: Mapped[int] = mapped_column(ForeignKey("archive_sessions.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(128))
    created: Mapped[dt.datetime] = mapped_column(default=utcnow)
    matrix: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)


class RunRow(ArchiveBase):
    """One run: plan, camera settings read back, operator, times, state, counters, products."""

    __tablename__ = "archive_runs"
    id: Mapped[int] = mapped_column(primary_key=True)
    session_id: Mapped[int] = mapped_column(ForeignKey("archive_sessions.id", ondelete="CASCADE"), index=True)
    campaign_id: Mapped[int | None] = mapped_column(ForeignKey("archive_campaigns.id"), default=None, index=True)
    campaign_index: Mapped[int | None] = mapped_column(Integer, default=None)
    reference_run_id: Mapped[int | None] = mapped_column(ForeignKey("archive_runs.id"), default=None)
    role: Mapped[str] = mapped_column(String(16), default="run")  # run | structure | reference
    factors: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    plan: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)  # PLAN.csv header + path
    waveform: Mapped[str] = mapped_column(String(64), default="", index=True)
    camera_settings: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    operator: Mapped[str] = mapped_column(String(64), default="")
    mode: Mapped[str] = mapped_column(String(8), default="raw")  # raw | dots
    fps: Mapped[float] = mapped_column(default=100.0)
    duration_s: Mapped[float] = mapped_column(default=0.0)
    state: Mapped[str] = mapped_column(String(16), default="planned", index=True)
    reason: Mapped[str] = mapped_column(Text, default="")
    frames_planned: Mapped[int] = mapped_column(default=0)
    frames_recorded: Mapped[int] = mapped_column(default=0)
    frames_dropped: Mapped[int] = mapped_column(default=0)
    created: Mapped[dt.datetime] = mapped_column(default=utcnow)
    started: Mapped[dt.datetime | None] = mapped_column(default=None, index=True)
    ended: Mapped[dt.datetime | None] = mapped_column(default=None)
    products: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)  # name → path relative to the run dir
    directory: Mapped[str] = mapped_column(String(1024), default="")  # relative to the data dir
    owner: Mapped[str] = mapped_column(String(128), default="")  # host:pid of the recording process
    tags: Mapped[list[str]] = mapped_column(JSON, default=list)
    notes: Mapped[str] = mapped_column(Text, default="")


def run_subject(run_id: int) -> str:
    """The comment subject of a run in the station's comment store (``run/<id>``)."""
    return f"run/{run_id}"


def owner_tag() -> str:
    """``host:pid`` of this process (stored with a recording run, checked by :meth:`Archive.recover`)."""
    return f"{socket.gethostname()}:{os.getpid()}"


def _owner_alive(owner: str) -> bool:
    host, _, pid = owner.rpartition(":")
    if host != socket.gethostname() or not pid.isdigit():
        return True  # another machine's run: not ours to judge
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return _not_zombie(int(pid))


def _not_zombie(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(") ")[1][0] != "Z"
    except (OSError, IndexError):
        return True


def migrate(engine: Engine, revision: str = "head") -> None:
    """Run the archive's Alembic migrations on ``engine`` up to ``revision``."""
    from alembic import command
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    with engine.begin() as conn:
        cfg.attributes["connection"] = conn
        command.upgrade(cfg, revision)


class Archive:
    """The archive index plus its data directory (run files live under ``<data>/runs/``)."""

    def __init__(self, data_dir: str | Path, url: str | None = None, recover: bool = True) -> None:
        self.data_dir = Path(data_dir).resolve()
        self.data_dir.mkdir(parents=True, exist_ok=True)
        self.url = url or f"sqlite:///{self.data_dir / 'tankside.sqlite'}"
        kw: dict[str, Any] = {}
        if self.url.startswith("sqlite"):
            kw["connect_args"] = {"check_same_thread": False, "timeout": 30}
        self.engine = create_engine(self.url, **kw)
        if self.url.startswith("sqlite"):
            event.listen(self.engine, "connect", _sqlite_pragmas)
        migrate(self.engine)
        self._factory = sessionmaker(self.engine, expire_on_commit=False)
        self._held: dict[int, dict[str, Any]] = {}  # run id -> fields the database refused (disk full)
        self._held_lock = threading.Lock()
        self._held_tried = 0.0
        if recover:
            self.recover()

    @property
    def runs_dir(self) -> Path:
        return self.data_dir / "runs"

    @contextmanager
    def session(self) -> Iterator[Session]:
        with self._factory() as s, s.begin():
            yield s

    def close(self) -> None:
        self.engine.dispose()

    # --- sessions ------------------------------------------------------------------------------
    def get_or_create_session(self, name: str, **fields: Any) -> SessionRow:
        if not name or len(name) > 128 or "/" in name:
            raise ArchiveError(f"session name {name!r} must be 1-128 characters without '/'")
        with self.session() as s:
            row = s.scalar(select(SessionRow).where(SessionRow.name == name))
            if row is None:
                row = SessionRow(name=name, **fields)
                s.add(row)
                s.flush()
            return row

    def update_session(self, name: str, **fields: Any) -> SessionRow:
        """Set ``fields`` of session ``name`` (``rig_config`` is merged key by key, not replaced)."""
        with self.session() as s:
            row = s.scalar(select(SessionRow).where(SessionRow.name == name))
            if row is None:
                raise NotFoundError(f"no session named {name!r}")
            if "rig_config" in fields:
                fields["rig_config"] = {**(row.rig_config or {}), **fields["rig_config"]}
            for k, v in fields.items():
                setattr(row, k, v)
            return row

    def find_session(self, name: str) -> SessionRow:
        with self.session() as s:
            row = s.scalar(select(SessionRow).where(SessionRow.name == name))
        if row is None:
            raise NotFoundError(f"no session named {name!r}")
        return row

    # --- runs ----------------------------------------------------------------------------------
    def add_run(self, session_id: int, **fields: Any) -> RunRow:
        with self.session() as s:
            run = RunRow(session_id=session_id, **fields)
            s.add(run)
            s.flush()
            if not run.directory:
                run.directory = f"runs/{session_id:04d}/{run.id:06d}"
            return run

    def get_run(self, run_id: int) -> RunRow:
        self._retry_held()
        with self.session() as s:
            run = s.get(RunRow, run_id)
        if run is None:
            raise NotFoundError(f"no run with id {run_id}")
        return self._overlay(run)

    def update_run(self, run_id: int, **fields: Any) -> RunRow:
        """Set ``fields`` of run ``run_id``; when the database refuses the write for want of space the update
        is held (see the module docstring) and the returned row shows it."""
        bad = fields.get("state")
        if bad is not None and bad not in STATES:
            raise ArchiveError(f"run state {bad!r} is not one of {', '.join(STATES)}")
        with self._held_lock:
            fields = {**self._held.get(run_id, {}), **fields}
        try:
            run = self._write_run(run_id, fields)
        except OperationalError as exc:
            if not storage_refused(exc):
                raise
            with self._held_lock:
                first = run_id not in self._held
                self._held[run_id] = fields
            if first:
                log.warning(
                    "run %d: the index refused the update (%s); held in memory until it accepts writes",
                    run_id,
                    str(exc).splitlines()[0],
                )
            with self.session() as s:
                row = s.get(RunRow, run_id)
            if row is None:
                raise NotFoundError(f"no run with id {run_id}") from None
            return self._overlay(row)
        with self._held_lock:
            if self._held.get(run_id) == fields:
                del self._held[run_id]
        return run

    def _write_run(self, run_id: int, fields: dict[str, Any]) -> RunRow:
        with self.session() as s:
            run = s.get(RunRow, run_id)
            if run is None:
                raise NotFoundError(f"no run with id {run_id}")
            for k, v in fields.items():
                setattr(run, k, v)
            return run

    @property
    def held(self) -> dict[int, dict[str, Any]]:
        """Run updates the database refused for want of space, by run id (a copy)."""
        with self._held_lock:
            return {k: dict(v) for k, v in self._held.items()}

    def _overlay(self, run: RunRow) -> RunRow:
        """``run`` (a detached row) with its held fields set on it (never written from here)."""
        with self._held_lock:
            held = self._held.get(run.id)
        for k, v in (held or {}).items():
            setattr(run, k, v)
        return run

    def _retry_held(self) -> None:
        """Write held updates again, at most every :data:`HELD_RETRY_S` (reads call this)."""
        if not self._held or time.monotonic() - self._held_tried < HELD_RETRY_S:
            return
        self._held_tried = time.monotonic()
        for run_id, fields in self.held.items():
            try:
                self.update_run(run_id, **fields)
            except (OperationalError, ArchiveError):
                return

    def run_dir(self, run: RunRow) -> Path:
        return self.data_dir / run.directory

    def runs(self, session: str | None = None, state: str | None = None) -> list[tuple[RunRow, str]]:
        """Runs (with their session name), oldest first, optionally filtered (held updates shown; a run whose
        held state differs from ``state`` is left out)."""
        self._retry_held()
        with self.session() as s:
            q = select(RunRow, SessionRow.name).join(SessionRow, RunRow.session_id == SessionRow.id)
            if session is not None:
                q = q.where(SessionRow.name == session)
            if state is not None:
                q = q.where(RunRow.state == state)
            rows = [(r, n) for r, n in s.execute(q.order_by(RunRow.id)).all()]
        rows = [(self._overlay(r), n) for r, n in rows]  # detached first: the overlay is never written from here
        return [(r, n) for r, n in rows if state is None or r.state == state]

    def recover(self) -> list[int]:
        """Set runs left ``recording`` by a dead process from their journal (its stop line, else
        ``interrupted``), frames counted from it; their space reserve is deleted."""
        from tankside.sessions.archive import reserve
        from tankside.sessions.archive.journal import Journal

        fixed = []
        with self.session() as s:
            for run in s.scalars(select(RunRow).where(RunRow.state == "recording")).all():
                if _owner_alive(run.owner):
                    continue
                summary = Journal.summarize(self.data_dir / run.directory / rf.JOURNAL)
                run.frames_recorded = summary.frames
                run.frames_dropped = max(run.frames_dropped, summary.dropped)
                run.ended = summary.last_time or utcnow()
                if summary.state in STATES and summary.state not in ("planned", "recording"):
                    run.state = summary.state  # it ended (journal stop line) but its row could not be written
                    run.reason = summary.reason or ""
                else:
                    run.state = "interrupted"
                    run.reason = (
                        f"recording process {run.owner} ended without closing the run; "
                        f"{summary.frames} frames flushed before it are kept"
                    )
                reserve.release(self.data_dir / run.directory / rf.RESERVE)
                fixed.append(run.id)
        return fixed


def run_record(run: RunRow, session: str) -> dict[str, Any]:
    """The contract's per-run JSON (``runs list --json``) plus a few useful extras."""

    def iso(t: dt.datetime | None) -> str | None:
        return None if t is None else t.isoformat() + "Z"

    return {
        "id": run.id,
        "session": session,
        "state": run.state,
        "frames_recorded": run.frames_recorded,
        "frames_dropped": run.frames_dropped,
        "started": iso(run.started),
        "ended": iso(run.ended),
        "products": run.products,
        "mode": run.mode,
        "fps": run.fps,
        "duration_s": run.duration_s,
        "waveform": run.waveform,
        "reason": run.reason,
        "role": run.role,
        "directory": run.directory,
        "reference_run_id": run.reference_run_id,
        "campaign_id": run.campaign_id,
        "tags": run.tags,
        "operator": run.operator,
        "factors": run.factors,
    }


def _sqlite_pragmas(conn: Any, _record: Any) -> None:
    cur = conn.cursor()
    cur.execute("PRAGMA foreign_keys=ON")
    cur.execute("PRAGMA journal_mode=WAL")
    cur.close()
