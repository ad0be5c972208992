"""Benchmark (not a test): live preview fps and glass-to-browser latency, both cameras, headless Chromium.

Run: ``.venv/bin/python tests/web/bench_setup_preview.py [seconds]``.  Latency = browser receive time −
exposure start (both on this host's clock, loopback).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: live_server
sys.path.insert(0, str(Path(__file__).resolve().parent))
from browser_driver import Browser, require_chromium
from live_server import LiveServer, free_port
from tankside.server.app import create_app
from tankside.server.config import parse_config
from tankside.server.security.accounts import add_user
from test_browser import sign_in


def main(seconds: float = 10.0) -> None:
    port = free_port()
    cfg = parse_config({"station": {"data_dir": tempfile.mkdtemp(), "viser": False, "port": port}}, "bench")
    app = create_app(cfg)
    add_user(app.state.station.db, "technician", "technician", "correct horse battery")
    live = LiveServer(app, port)
    live.start()
    b = Browser.launch(require_chromium())
    try:
        page = b.new_page()
        sign_in(page, f"http://127.0.0.1:{port}", "technician")
        page.wait_for("(window.tankside.cameras.cam1||{}).frames > 20", timeout=60)
        page.eval(
            "window.lat = {cam0: [], cam1: []}; for (const n of ['cam0','cam1']) {"
            " const c = window.tankside.cameras[n]; c.img.addEventListener('load',"
            " () => window.lat[n].push(Date.now() - c.meta.t_capture_unix * 1000)); }"
        )
        f0 = page.eval("[window.tankside.cameras.cam0.frames, window.tankside.cameras.cam1.frames]")
        time.sleep(seconds)
        f1 = page.eval("[window.tankside.cameras.cam0.frames, window.tankside.cameras.cam1.frames]")
        lat = page.eval("window.lat")
        for i, n in enumerate(("cam0", "cam1")):
            v = sorted(lat[n])
            print(
                f"{n}: {(f1[i] - f0[i]) / seconds:.1f} fps displayed, latency (exposure start → image decoded) "
                f"median {v[len(v) // 2]:.0f} ms, p95 {v[int(len(v) * 0.95)]:.0f} ms, peaking on, 1024×768"
            )
    finally:
        b.close()
        live.stop()


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 10.0)
