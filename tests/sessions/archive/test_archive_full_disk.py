"""A run row update the index refuses because its disk is full is held, shown by every read, and written
once the disk has room again (real SQLite on a real full tmpfs)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from tankside.sessions.archive import index
from tankside.sessions.archive.index import Archive


def _fill(fs: Path) -> Path:
    filler = fs / "filler.bin"
    with open(filler, "wb") as fh:
        try:
            while True:
                fh.write(b"\0" * 65536)
                fh.flush()
        except OSError:
            pass
    return filler


def test_refused_update_is_held_shown_and_written_later(
    mount_fs: Callable[[int], Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    fs = mount_fs(4)
    a = Archive(fs)
    try:
        sess = a.get_or_create_session("S")
        run = a.add_run(sess.id)
        a.update_run(run.id, state="recording", frames_recorded=0)
        filler = _fill(fs)
        for i in range(200):  # the WAL has a few free pages left: write until SQLite says the disk is full
            row = a.update_run(run.id, reason="x" * 4000 + str(i), frames_recorded=i)
            if a.held:
                break
        assert a.held, "SQLite never refused a write on the full tmpfs"
        row = a.update_run(run.id, state="aborted", reason="disk full after 41 frames", frames_recorded=41)
        assert (row.state, row.frames_recorded) == ("aborted", 41)
        assert a.held[run.id]["state"] == "aborted"
        got = a.get_run(run.id)
        assert (got.state, got.reason, got.frames_recorded) == ("aborted", "disk full after 41 frames", 41)
        assert [r.state for r, _ in a.runs()] == ["aborted"]
        assert a.runs(state="recording") == []
        fresh = Archive(fs, recover=False)  # what the database itself holds meanwhile
        try:
            assert fresh.get_run(run.id).state == "recording"
        finally:
            fresh.close()
        filler.unlink()
        monkeypatch.setattr(index, "HELD_RETRY_S", 0.0)
        assert a.get_run(run.id).state == "aborted"  # a read retries the held write, which now succeeds
        assert a.held == {}
    finally:
        a.close()
    again = Archive(fs, recover=False)
    try:
        row = again.get_run(run.id)
        assert (row.state, row.reason, row.frames_recorded) == ("aborted", "disk full after 41 frames", 41)
    finally:
        again.close()
