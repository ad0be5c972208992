"""What every ``tankside`` command shares: the error exit, the data directory and the ``--window`` option.

Commands are thin wrappers (parse, call the library, print); a library error reaches the shell as
``error: MESSAGE`` on stderr and exit code 2 (1 for hardware faults), through :func:`fail` only.
"""

from __future__ import annotations

import os
from pathlib import Path

import typer

from ..values import parse_window

DATA_HELP = "Data directory (transfer table, probe calibrations); env TANKSIDE_DATA, default ./data."


def fail(message: object, code: int = 2) -> typer.Exit:
    """Print ``error: message`` to stderr and return the exit to raise (``raise fail(exc) from exc``)."""
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(code)


def data_dir(value: str | None) -> Path:
    """``--data-dir``, else ``$TANKSIDE_DATA``, else ``./data``."""
    return Path(value or os.environ.get("TANKSIDE_DATA") or "data")


def window_option(text: str | None, name: str = "--window") -> tuple[float, float] | None:
    """A ``t0:t1`` (s) option, or None; a bad one exits 2 naming the option."""
    try:
        return parse_window(text, name)
    except ValueError as exc:
        raise fail(exc) from None
