"""Where the 3D view's labels are drawn in a real browser (headless chromium, software WebGL).

viser draws labels in WebGL (a signed-distance-field glyph atlas, viser 1.x ``LabelRenderer``), not as HTML, so
they are only in the canvas' pixels. We ask the browser for two renders of its own view
(``client.get_render``, lossless PNG), one with every label shown and one with them hidden: the pixels that
differ are the labels, and nothing else changes between the two. Each label's anchor is projected with the
browser's camera (OpenCV axes, vertical field of view) to where its text must lie.

viser rasterizes at most a few glyphs per drawn frame (a 5 ms budget; a label group appears once all of its
glyphs are in), and software WebGL on a loaded machine draws a few frames a second, so the labels arrive tens of
seconds after the canvas. :func:`wait_for_labels` waits for them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

SCREEN_EM_PX = 12.0  # viser's screen-mode label em at fontScreenScale 1 in an 800 px tall view
REFERENCE_VIEWPORT_PX = 800.0
MARGIN_PX = 10.0


@dataclass
class LabelPixels:
    """One render pair's verdict: per in-frame label, the differing pixels inside its expected box."""

    inside: dict[str, int]
    outside_frame: list[str]
    diff_total: int
    diff_in_boxes: int
    render_on: np.ndarray
    diff: np.ndarray

    @property
    def drawn(self) -> bool:
        return (
            bool(self.inside)
            and min(self.inside.values()) >= 15
            and self.diff_in_boxes >= 0.9 * max(self.diff_total, 1)
        )


def label_handles(view: Any) -> dict[str, Any]:
    scene = view.server.scene
    names = [n for n in list(scene._handle_from_node_name) if n.startswith("/labels/")]
    return {n.removeprefix("/labels/"): scene.get_handle_by_name(n) for n in names}


def expected_box(client: Any, handle: Any, width: int, height: int) -> tuple[float, float, float, float] | None:
    """(x0, y0, x1, y1) render px where ``handle``'s text must be; ``None`` when its anchor is out of frame."""
    cam = client.camera
    rot = viser.transforms.SO3(np.asarray(cam.wxyz)).as_matrix()
    p = rot.T @ (np.asarray(handle.position, dtype=float) - np.asarray(cam.position, dtype=float))
    if p[2] <= 0:
        return None
    f = (height / 2) / np.tan(cam.fov / 2)
    u, v = f * p[0] / p[2] + width / 2, f * p[1] / p[2] + height / 2
    if not (0 <= u < width and 0 <= v < height):
        return None
    em = SCREEN_EM_PX * height / REFERENCE_VIEWPORT_PX
    tw, th = 0.8 * em * len(handle.text), 1.8 * em
    vert, horiz = handle.anchor.split("-")
    x0 = {"left": u, "center": u - tw / 2, "right": u - tw}[horiz]
    y0 = {"top": v, "center": v - th / 2, "bottom": v - th}[vert]
    return (x0 - MARGIN_PX, y0 - MARGIN_PX, x0 + tw + MARGIN_PX, y0 + th + MARGIN_PX)


def label_pixels(view: Any, client: Any, width: int = 750, height: int = 500, timeout_s: float = 90) -> LabelPixels:
    """Render the browser's view with the labels shown, then hidden (then shown again), and compare."""
    handles = label_handles(view)
    on = client.get_render(height, width, transport_format="png", timeout=timeout_s)
    for h in handles.values():
        h.visible = False
    try:
        time.sleep(0.5)
        off = client.get_render(height, width, transport_format="png", timeout=timeout_s)
    finally:
        for h in handles.values():
            h.visible = True
    diff = np.abs(on.astype(int) - off.astype(int)).max(axis=-1) > 40
    mask = np.zeros_like(diff)
    inside, out = {}, []
    for name, h in handles.items():
        b = expected_box(client, h, width, height)
        if b is None:
            out.append(name)
            continue
        x0, y0, x1, y1 = (round(max(0.0, c)) for c in b)
        inside[name] = int(diff[y0:y1, x0:x1].sum())
        mask[y0:y1, x0:x1] = True
    return LabelPixels(inside, out, int(diff.sum()), int((diff & mask).sum()), on, diff)


def wait_for_labels(view: Any, client: Any, timeout_s: float = 240) -> tuple[float, LabelPixels]:
    """Seconds until every in-frame label is drawn where it belongs, and that render pair's verdict; fails
    with the last verdict after ``timeout_s``."""
    start = time.monotonic()
    last = None
    while time.monotonic() - start < timeout_s:
        last = label_pixels(view, client)
        if last.drawn:
            return time.monotonic() - start, last
        time.sleep(1.0)
    assert last is not None
    raise AssertionError(
        f"labels not drawn after {timeout_s:.0f} s: differing px per label box {last.inside}, "
        f"{last.diff_in_boxes} of {last.diff_total} inside the boxes; out of frame {last.outside_frame}"
    )
