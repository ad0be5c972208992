"""Journaled, atomic writes: what a run has flushed survives a crash, and nothing looks complete that is not.

* :func:`atomic_write_bytes` / :func:`atomic_write_json`: write a temporary file in the same folder, fsync,
  rename over the target, fsync the folder — readers see the old file or the new one, never half of one.
* :class:`Journal`: the append-only record of a run (``journal.jsonl``).  One line per record,
  ``CRC32(hex) SP JSON``; a record is written only after the data it describes (a frame's Zarr chunks, a
  batch of probe samples) is on disk, so after ``kill -9`` every journaled frame is readable.  Lines are
  flushed to the OS on every write (enough for a killed process) and fsynced about every ``fsync_s``
  seconds and on close (for a power cut).  The periodic fsync runs on its own thread, outside the writers'
  lock: on ext4 it also waits for the data of every file written since the last commit (a dots run writes
  ~50 MB/s of frames), which took 0.9 s here and, under the lock, stalled every writer and overflowed the
  camera ring.  A torn last line fails its CRC and is ignored on reading.
* :func:`complete_frames` / :func:`probe_table`: what a run directory's journal says was stored (the frames
  every reader of a run uses, the probe samples).

Record kinds: ``start``, ``frame`` (id, t_s), ``drop`` (id), ``probe`` (t_s list, mm list), ``event``
(name, t_s, detail), ``stop`` (state, reason).  Times are seconds on the run's monotonic clock.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import threading
import time
import uuid
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tankside.sessions.archive import run_files as rf


def unique_tmp(path: Path) -> Path:
    """A temporary name beside ``path`` that no other writer — thread or process — uses at the same time."""
    return path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.{uuid.uuid4().hex[:8]}.tmp")


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary name, fsync, rename, fsync folder)."""
    path = Path(path)
    tmp = unique_tmp(path)
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)
    return path


def atomic_write_json(path: str | Path, obj: Any) -> Path:
    return atomic_write_bytes(path, (json.dumps(obj, indent=1, sort_keys=True, default=str) + "\n").encode())


def _line(rec: dict[str, Any]) -> bytes:
    body = json.dumps(rec, separators=(",", ":"), default=str).encode()
    return b"%08x %s\n" % (zlib.crc32(body), body)


@dataclass
class JournalSummary:
    frames: int = 0  # distinct frame ids journaled
    last_frame: int = -1
    dropped: int = 0
    probe_samples: int = 0
    state: str | None = None  # from a ``stop`` record, if any
    reason: str = ""
    last_time: dt.datetime | None = None
    torn_lines: int = 0


class Journal:
    """Append-only journal of one run (thread-safe)."""

    def __init__(self, path: str | Path, fsync_s: float = 1.0) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "ab")
        self._lock = threading.Lock()
        self.fsync_s = fsync_s
        self._synced = time.monotonic()
        self._syncer: threading.Thread | None = None  # the periodic fsync in flight, if any

    def write(self, kind: str, **data: Any) -> None:
        rec = {"k": kind, "at": dt.datetime.now(dt.UTC).replace(tzinfo=None).isoformat(), **data}
        line = _line(rec)
        with self._lock:
            self._fh.write(line)
            self._fh.flush()
            now = time.monotonic()
            if now - self._synced >= self.fsync_s and (self._syncer is None or not self._syncer.is_alive()):
                self._synced = now
                self._syncer = threading.Thread(target=self._sync, args=(self._fh.fileno(),), daemon=True)
                self._syncer.start()

    @staticmethod
    def _sync(fd: int) -> None:
        try:
            os.fsync(fd)
        except OSError:  # closed meanwhile (close() syncs itself) or the disk failed: the next write says so
            pass

    def close(self) -> None:
        with self._lock:
            if self._syncer is not None:
                self._syncer.join()  # before the descriptor goes: it must not be reused under the syncer
            if not self._fh.closed:
                self._fh.flush()
                os.fsync(self._fh.fileno())
                self._fh.close()

    @staticmethod
    def read(path: str | Path) -> Iterator[dict[str, Any]]:
        """Good records in order; stops at the first line whose CRC or JSON is bad (a torn tail)."""
        for rec in Journal._scan(Path(path)):
            if rec is None:
                return
            yield rec

    @staticmethod
    def _scan(path: Path) -> Iterator[dict[str, Any] | None]:
        if not path.exists():
            return
        with open(path, "rb") as fh:
            for raw in fh:
                crc, _, body = raw.rstrip(b"\n").partition(b" ")
                try:
                    ok = raw.endswith(b"\n") and int(crc, 16) == zlib.crc32(body)
                    rec = json.loads(body) if ok else None
                except ValueError:
                    rec = None
                yield rec
                if rec is None:
                    return

    @staticmethod
    def summarize(path: str | Path) -> JournalSummary:
        s = JournalSummary()
        ids: set[int] = set()
        for rec in Journal._scan(Path(path)):
            if rec is None:
                s.torn_lines += 1
                break
            k = rec.get("k")
            if k == "frame":
                ids.add(int(rec["id"]))
                s.last_frame = max(s.last_frame, int(rec["id"]))
            elif k == "drop":
                s.dropped += int(rec.get("n", 1))
            elif k == "probe":
                s.probe_samples += len(rec.get("t", []))
            elif k == "stop":
                s.state, s.reason = rec.get("state"), rec.get("reason", "")
            if "at" in rec:
                s.last_time = dt.datetime.fromisoformat(rec["at"])
        s.frames = len(ids)
        return s


def complete_frames(run_dir: Path) -> list[int]:
    """Frame ids the journal says were stored completely, in order."""
    return sorted({int(r["id"]) for r in Journal.read(run_dir / rf.JOURNAL) if r.get("k") == "frame"})


def probe_table(run_dir: Path) -> tuple[list[str], np.ndarray]:
    """Probe names and samples (N, 1 + n_probes): t s, η mm per probe, from the journal."""
    names: list[str] = []
    rows: list[list[float]] = []
    for r in Journal.read(run_dir / rf.JOURNAL):
        if r.get("k") == "probe":
            names = r.get("names", names)
            rows.extend([t, *v] for t, v in zip(r["t"], r["mm"], strict=True))
    return names, np.asarray(rows, dtype=np.float64).reshape(-1, 1 + len(names))
