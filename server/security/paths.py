"""Safe paths inside the data directory: no request can name a file outside its root."""

from __future__ import annotations

from pathlib import Path

from tankside.server.errors import ServerError


class PathEscape(ServerError):
    """A relative path from a request points outside its root (or is otherwise not allowed)."""


def safe_join(root: Path, relative: str) -> Path:
    """``root / relative`` resolved, or :class:`PathEscape` if it leaves ``root``.

    Rejects absolute paths, ``..`` segments, backslashes and NUL bytes before resolving, then
    checks the resolved path (symlinks followed) is still inside the resolved root.
    """
    if "\x00" in relative or "\\" in relative:
        raise PathEscape(f"path {relative!r} contains a NUL byte or backslash")
    parts = [p for p in relative.split("/") if p not in ("", ".")]
    if relative.startswith("/") or any(p == ".." for p in parts):
        raise PathEscape(f"path {relative!r} leaves the data directory")
    base = root.resolve()
    target = base.joinpath(*parts).resolve()
    if target != base and base not in target.parents:
        raise PathEscape(f"path {relative!r} leaves the data directory")
    return target
