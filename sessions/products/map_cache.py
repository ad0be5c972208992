"""Review map figures cached in the run's folder, so a map is drawn once and then served as a file read.

A figure is stored as ``<run dir>/maps/<kind>-<key>.png`` where ``key`` is a digest of the files it is drawn
from (name, size and modification time of ``PRODUCTS.nc`` and, for the RAO, the reference run's): a new
analysis or a new reference gives a new key, so a stale figure is never served, and the key doubles as the
HTTP ``ETag``.  Writes are atomic (temporary name, then rename); figures of older keys are removed.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

MAPS_DIR = "maps"


def map_key(kind: str, sources: Sequence[Path]) -> str:
    """Digest (16 hex digits) of ``kind`` and each source file's name, size and mtime (ns); missing files count
    as absent."""
    h = hashlib.sha1(kind.encode())
    for p in sources:
        try:
            st = os.stat(p)
            h.update(f"|{Path(p).name}:{st.st_size}:{st.st_mtime_ns}".encode())
        except FileNotFoundError:
            h.update(f"|{Path(p).name}:absent".encode())
    return h.hexdigest()[:16]


def cached_map(run_dir: Path, kind: str, key: str) -> bytes | None:
    """The cached PNG of ``kind`` for ``key``, or None."""
    try:
        return (Path(run_dir) / MAPS_DIR / f"{kind}-{key}.png").read_bytes()
    except (FileNotFoundError, NotADirectoryError):
        return None


def store_map(run_dir: Path, kind: str, key: str, png: bytes) -> None:
    """Store ``png`` as the figure of ``kind`` for ``key`` (atomically) and drop the kind's older figures.

    A run folder that cannot be written (a read-only archive) only loses the cache."""
    d = Path(run_dir) / MAPS_DIR
    try:
        d.mkdir(exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{kind}-", suffix=".tmp", dir=d)
        with os.fdopen(fd, "wb") as f:
            f.write(png)
        os.replace(tmp, d / f"{kind}-{key}.png")
        for old in d.glob(f"{kind}-*.png"):
            if old.name != f"{kind}-{key}.png":
                old.unlink(missing_ok=True)
    except OSError:
        return


__all__ = ["MAPS_DIR", "cached_map", "map_key", "store_map"]
