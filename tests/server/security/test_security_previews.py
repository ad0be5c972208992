"""Issue 16, item 7: camera previews stop their work when nobody watches, and start again when asked."""

from __future__ import annotations

import asyncio
import time

import pytest
from tankside.server.live import cameras as camera_live
from tankside.server.live.cameras import LiveCameras


def _cpu_s() -> float:
    return time.process_time()


def test_previews_idle_without_viewers_and_wake_on_request(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(camera_live, "IDLE_AFTER_S", 1.0, raising=False)
    live = LiveCameras(["cam0", "cam1"])
    try:
        p = live.previews["cam0"]
        end = time.monotonic() + 20
        while p.seq < 3:  # working at first (the page that created it is about to watch)
            assert time.monotonic() < end, "no preview frames"
            time.sleep(0.05)
        end = time.monotonic() + 20
        while not all(getattr(q, "idle", False) for q in live.previews.values()):
            assert time.monotonic() < end, f"previews never went idle without viewers ({p.seq} frames published)"
            time.sleep(0.1)
        assert not any(q.camera.acquiring for q in live.previews.values())  # the cameras stopped rendering too
        seq, cpu0, t0 = p.seq, _cpu_s(), time.monotonic()
        time.sleep(2.0)
        assert p.seq == seq  # nothing analysed, encoded or published
        busy = (_cpu_s() - cpu0) / (time.monotonic() - t0)
        assert busy < 0.10, f"idle previews used {100 * busy:.0f} % of a CPU"

        async def watch() -> int:
            got, _, _ = await p.next_frame(seq, 5.0)
            return got

        t1 = time.monotonic()
        got = asyncio.run(watch())
        assert got > seq and time.monotonic() - t1 < 5.0  # a viewer wakes it
        assert p.camera.acquiring and not p.idle
    finally:
        live.close()
    assert not live.threads()
