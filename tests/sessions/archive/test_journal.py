"""The run journal: its periodic fsync never holds up the threads that write records."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest
from tankside.sessions.archive import journal as journal_mod
from tankside.sessions.archive.journal import Journal


def test_a_slow_fsync_does_not_hold_up_other_writers(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """On ext4 the periodic fsync waits for every file written since the last commit (0.9 s in a 125 fps dots run,
    which overflowed the camera ring when it was done under the writers' lock).  Here fsync blocks until released:
    records written meanwhile, from other threads, must go through, and close() still syncs after it."""
    release, entered = threading.Event(), threading.Event()
    calls: list[int] = []
    real_fsync = os.fsync

    def slow_fsync(fd: int) -> None:
        calls.append(fd)
        entered.set()
        release.wait(60)  # the disk, busy (released below, or after 60 s whatever happens)
        real_fsync(fd)

    monkeypatch.setattr(journal_mod.os, "fsync", slow_fsync)
    j = Journal(tmp_path / "journal.jsonl", fsync_s=0.0)  # every write is due a sync
    j.write("start", fps=125.0)
    assert entered.wait(30), "the periodic fsync never started"
    done = threading.Event()

    def writer() -> None:
        for i in range(50):
            j.write("frame", id=i, t=i / 125)
        done.set()

    t = threading.Thread(target=writer, daemon=True)
    t.start()
    finished = done.wait(30)
    release.set()
    t.join(30)
    assert finished, "records waited for the fsync in flight"
    assert len(calls) == 1  # one sync in flight at a time: the 50 writes did not each start one
    j.close()
    assert len(calls) == 2  # close() syncs what the periodic one may have missed
    assert [r["id"] for r in Journal.read(tmp_path / "journal.jsonl") if r["k"] == "frame"] == list(range(50))
