"""Values typed by users (command line, query strings) parsed in one place; errors name the value and the form."""

from __future__ import annotations

import math


def parse_window(text: str | None, name: str = "window") -> tuple[float, float] | None:
    """``"t0:t1"`` (s) → (t0, t1), both finite with t0 < t1; None or empty → None (the whole record).
    ValueError names ``name`` and the form."""
    if not text:
        return None
    try:
        a, b = (float(v) for v in text.split(":"))
    except ValueError:
        raise ValueError(f"{name} {text!r} must read t0:t1 in seconds, e.g. 1.5:4.0") from None
    if not (math.isfinite(a) and math.isfinite(b) and a < b):
        raise ValueError(f"{name} {text!r} s must be finite with t0 < t1")
    return a, b
