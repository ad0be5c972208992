"""Storage that fills up under a recording child process (the disk-full fault tests; fixture in conftest).

:class:`LimitedDisk`: the tmpfs when it can be mounted, else (or with ``force="rlimit"``) a file-size limit
(``RLIMIT_FSIZE``, set on the running child with ``prlimit``, no privilege needed): every write past the limit
then fails with EFBIG just as a full disk fails with ENOSPC.  The index lives outside the limited storage in
both (the system disk for tmpfs; memory for the rlimit child, whose every file is limited).  With ``CI=true``
a test that gets neither fails instead of skipping.
"""

from __future__ import annotations

import os
import resource
import subprocess
from pathlib import Path

import pytest


def unavailable(msg: str) -> None:
    if os.environ.get("CI") == "true":
        pytest.fail(msg)
    pytest.skip(msg)


def try_mount(path: Path, size_mb: int) -> str:
    """Mount a tmpfs of ``size_mb`` at ``path``; returns '' on success, else why not."""
    path.mkdir(parents=True, exist_ok=True)
    p = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size_mb}m", "tmpfs", str(path)], capture_output=True, text=True
    )
    if p.returncode != 0:
        return f"cannot mount a {size_mb} MB tmpfs at {path}: {p.stderr.strip()} (needs root / CAP_SYS_ADMIN)"
    return ""


class LimitedDisk:
    """Where a recording child writes, and how to make that storage full while it runs."""

    RLIMIT_BYTES = 16 * 1024  # below one compressed 320×240 frame chunk (≈ 52 kB) and the journal at 40 frames

    def __init__(self, root: Path, force: str = "") -> None:
        self.root, self.force = root, force
        self.kind = ""
        self.data = root / "data"
        self.db_url = f"sqlite:///{root / 'index.sqlite'}"  # the index on the system disk

    def prepare(self, tmpfs_mb: int) -> None:
        why = "rlimit forced" if self.force == "rlimit" else try_mount(self.root / "fs", tmpfs_mb)
        if not why:
            self.kind, self.data = "tmpfs", self.root / "fs"
            return
        if not hasattr(resource, "prlimit"):
            unavailable(f"{why}; and no prlimit on this platform for the RLIMIT_FSIZE fallback")
        self.kind, self.db_url = "rlimit", "sqlite://"  # every file of the child is limited: index in memory

    def fill(self, proc: subprocess.Popen[str]) -> None:
        """Make the storage full now (another writer fills the tmpfs; or the child's file-size limit drops)."""
        if self.kind == "tmpfs":
            with open(self.data / "filler.bin", "wb") as fh:
                try:
                    while True:
                        fh.write(b"\0" * (1 << 20))
                except OSError:
                    pass
        else:
            _soft, hard = resource.prlimit(proc.pid, resource.RLIMIT_FSIZE)
            resource.prlimit(proc.pid, resource.RLIMIT_FSIZE, (self.RLIMIT_BYTES, hard))

    def release(self) -> None:
        if self.kind == "tmpfs":
            (self.data / "filler.bin").unlink()

    def cleanup(self) -> None:
        if self.kind == "tmpfs":
            subprocess.run(["umount", "-l", str(self.data)], capture_output=True)
