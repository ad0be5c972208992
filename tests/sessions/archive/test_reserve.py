"""sessions/archive/reserve.py directly: the reserve is really allocated (not sparse), given back on release, and
refused without a partial file when the disk has no room (a real 4 MB tmpfs, filled)."""

from __future__ import annotations

import os
from pathlib import Path

from tankside.sessions.archive import run_files as rf
from tankside.sessions.archive.reserve import RESERVE_BYTES, keep, release


def test_the_reserve_is_allocated_and_given_back(tmp_path: Path) -> None:
    path = tmp_path / rf.RESERVE
    assert keep(path)
    st = path.stat()
    assert st.st_size == RESERVE_BYTES == 1 << 20
    assert st.st_blocks * 512 >= RESERVE_BYTES  # written blocks, not a hole
    assert path.read_bytes() == bytes(RESERVE_BYTES)
    release(path)
    assert not path.exists()
    release(path)  # nothing to give back: no error


def test_an_odd_size_is_written_exactly(tmp_path: Path) -> None:
    assert keep(tmp_path / "r", 100_001)
    assert (tmp_path / "r").stat().st_size == 100_001


def test_a_full_disk_refuses_the_reserve_and_leaves_no_partial_file(small_fs: Path) -> None:
    filler = small_fs / "filler"
    filler.write_bytes(bytes(max(_free_bytes(small_fs) - (512 << 10), 0)))  # fill the 4 MB tmpfs but ~0.5 MB
    assert _free_bytes(small_fs) < RESERVE_BYTES
    path = small_fs / rf.RESERVE
    assert not keep(path)
    assert not path.exists()
    filler.unlink()
    assert keep(path)  # room again: the reserve is kept


def test_a_missing_folder_is_refused(tmp_path: Path) -> None:
    assert not keep(tmp_path / "no-such-run" / rf.RESERVE)


def _free_bytes(folder: Path) -> int:
    s = os.statvfs(folder)
    return s.f_bavail * s.f_frsize
