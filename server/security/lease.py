"""The control lease: one technician holds control of the rig at a time.

Others see everything read-only.  Taking control from another holder needs an explicit hand-over
(``handover=True``), which is logged with both names.  The emergency stop does not need the lease.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any


class LeaseConflict(Exception):
    """Control is held by someone else (and no hand-over was asked for)."""


@dataclass(frozen=True)
class Holder:
    name: str
    since: float  # Unix time, s


class ControlLease:
    """Thread-safe holder of the rig's control."""

    def __init__(self) -> None:
        self._holder: Holder | None = None
        self._lock = threading.Lock()

    @property
    def holder(self) -> Holder | None:
        return self._holder

    def held_by(self, name: str) -> bool:
        h = self._holder
        return h is not None and h.name == name

    def take(self, name: str, handover: bool = False) -> str | None:
        """Give control to ``name``; returns the previous holder's name when it was a hand-over.

        Raises :class:`LeaseConflict` if another user holds control and ``handover`` is False.
        """
        with self._lock:
            prev = self._holder
            if prev is not None and prev.name != name and not handover:
                raise LeaseConflict(f"control is held by {prev.name}; ask for a hand-over to take it")
            if prev is not None and prev.name == name:
                return None
            self._holder = Holder(name, time.time())
            return prev.name if prev is not None else None

    def release(self, name: str) -> bool:
        """Release control if ``name`` holds it; returns whether it did."""
        with self._lock:
            if self._holder is not None and self._holder.name == name:
                self._holder = None
                return True
            return False

    def snapshot(self) -> dict[str, Any]:
        h = self._holder
        return {"holder": h.name if h else None, "since": h.since if h else None}
