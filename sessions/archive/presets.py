"""Camera presets of a session (``SessionRow.camera_presets``): what the Setup page saves, what a run re-applies.

Layout: ``{"cameras": {"cam0": {"exposure_us": µs, "gain_db": dB, "frame_rate_hz": Hz, "pixel_format": str,
"focus_mm": mm or None}, ...}, "saved_by": user, "saved_at": ISO UTC}``, each camera's values as read back
from it.  Older archives hold flat ``{"exposure_us": ..., "gain_db": ...}`` meaning every camera; per-camera
values win over flat ones.
"""

from __future__ import annotations

import datetime as dt
import json
from typing import TYPE_CHECKING, Any

from sqlalchemy import select
from tankside.sessions.errors import ArchiveError

if TYPE_CHECKING:
    from tankside.sessions.archive.index import Archive, SessionRow

PRESET_KEYS = ("exposure_us", "gain_db", "frame_rate_hz", "pixel_format", "focus_mm")


def camera_preset(presets: dict[str, Any] | None, camera: str) -> dict[str, Any]:
    """The preset values of ``camera`` (only :data:`PRESET_KEYS`, ``None`` values left out)."""
    presets = presets or {}
    out = {k: presets[k] for k in PRESET_KEYS if presets.get(k) is not None}
    per = (presets.get("cameras") or {}).get(camera) or {}
    out.update({k: per[k] for k in PRESET_KEYS if per.get(k) is not None})
    return out


def preset_from_settings(settings: dict[str, dict[str, Any]], user: str) -> dict[str, Any]:
    """A preset document from each camera's read-back settings (``CameraSettings.as_dict()`` per camera)."""
    cams = {name: {k: s.get(k) for k in PRESET_KEYS} for name, s in settings.items()}
    return {
        "cameras": cams,
        "saved_by": user,
        "saved_at": dt.datetime.now(dt.UTC).replace(microsecond=0).isoformat().replace("+00:00", "Z"),
    }


def save_camera_presets(archive: Archive, name: str, presets: dict[str, Any]) -> SessionRow:
    """Replace the camera presets of the archive's session ``name`` (must exist; ``presets`` JSON-able)."""
    from tankside.sessions.archive.index import SessionRow

    try:
        json.dumps(presets)
    except (TypeError, ValueError) as exc:
        raise ArchiveError(f"camera presets for session {name!r} are not JSON: {exc}") from None
    with archive.session() as s:
        row = s.scalar(select(SessionRow).where(SessionRow.name == name))
        if row is None:
            raise ArchiveError(f"no session named {name!r}")
        row.camera_presets = dict(presets)
        return row
