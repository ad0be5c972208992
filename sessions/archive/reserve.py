"""Space kept back in a run directory so that a run can still end properly when its disk fills up.

A recording writes ``RESERVE_BYTES`` of zeros to :data:`run_files.RESERVE` when it starts; when it ends
(for any reason, a full disk included) it deletes that file first, so the journal's ``stop`` line and the
index's update of the run row (SQLite's write-ahead log on the same disk) find the room they need.  A run
interrupted by a crash leaves the file; recovery at restart deletes it.
"""

from __future__ import annotations

from pathlib import Path

RESERVE_BYTES = 1 << 20  # 1 MiB: the stop line (~0.3 kB) and a few 4 kB WAL pages with a wide margin
_CHUNK = 64 * 1024


def keep(path: Path, nbytes: int = RESERVE_BYTES) -> bool:
    """Write ``nbytes`` of zeros to ``path`` (really allocated: written, not sparse); ``False`` when the
    disk has no room for it (the partial file is removed)."""
    try:
        with open(path, "wb") as fh:
            left = nbytes
            while left > 0:
                n = min(_CHUNK, left)
                fh.write(b"\0" * n)
                left -= n
            fh.flush()
        return True
    except OSError:
        release(path)
        return False


def release(path: Path) -> None:
    """Give the reserved space back (nothing when there is no reserve)."""
    try:
        path.unlink(missing_ok=True)
    except OSError:
        pass
