"""Focus peaking is each viewer's own (issue 15 item 6): a supervisor watching without the overlay, or turning the
camera's default off, does not take it off the technician's live stream."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import cv2
import numpy as np
from fastapi.testclient import TestClient


def _frame(ws: Any) -> tuple[dict[str, Any], np.ndarray]:
    meta = json.loads(ws.receive_text())
    img = cv2.imdecode(np.frombuffer(ws.receive_bytes(), np.uint8), cv2.IMREAD_COLOR)
    return meta, img


def _red(img: np.ndarray) -> int:
    """Pixels the peaking overlay paints (red on the grey image)."""
    b, g, r = (img[..., k].astype(np.int64) for k in range(3))
    return int(((r - g > 60) & (r - b > 60)).sum())


def test_peaking_is_each_viewers_own(as_role: Callable[[str], TestClient]) -> None:
    tech, sup = as_role("technician"), as_role("supervisor")
    with (
        tech.websocket_connect("/api/cameras/cam0/live?peaking=1") as mine,
        sup.websocket_connect("/api/cameras/cam0/live?peaking=0") as theirs,
    ):
        for _ in range(3):  # past any frame encoded before both sockets were counted
            m_meta, m_img = _frame(mine)
            t_meta, t_img = _frame(theirs)
        assert m_meta["peaking"] is True and t_meta["peaking"] is False
        assert _red(m_img) > 200 and _red(t_img) == 0, (_red(m_img), _red(t_img))
        assert sup.post("/api/cameras/cam0/peaking", json={"on": False}).status_code == 200  # the default, off
        for _ in range(3):
            m_meta, m_img = _frame(mine)
        assert m_meta["peaking"] is True and _red(m_img) > 200  # the technician still sees the overlay
    preview = tech.app.state.station._live_cameras.previews["cam0"]  # type: ignore[attr-defined]
    assert preview.watching == {True: 0, False: 0}  # both sockets gone: counted out
