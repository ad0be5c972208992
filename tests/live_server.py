"""The station (any ASGI app) under a real uvicorn server in a thread, on a free loopback port."""

from __future__ import annotations

import socket
import threading
import time
from typing import Any

import uvicorn
from tankside.server.security.client_address import uvicorn_config


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class LiveServer:
    """``app`` under uvicorn at ``base``; ``stop()``/``start()`` also simulate a dropped link."""

    def __init__(self, app: Any, port: int | None = None, log_level: str = "warning") -> None:
        self.app, self.port, self.log_level = app, port or free_port(), log_level
        self.server: uvicorn.Server | None = None
        self.thread: threading.Thread | None = None

    @property
    def base(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self) -> None:
        # the options `tankside serve` runs with (no uvicorn proxy-header handling, no Server header)
        cfg = uvicorn_config(self.app, "127.0.0.1", self.port, log_level=self.log_level, lifespan="on")
        self.server = uvicorn.Server(cfg)
        self.thread = threading.Thread(target=self.server.run, daemon=True)
        self.thread.start()
        end = time.monotonic() + 20
        while not self.server.started:
            assert self.thread.is_alive() and time.monotonic() < end, "uvicorn did not start"
            time.sleep(0.05)

    def stop(self) -> None:
        assert self.server is not None and self.thread is not None
        self.server.should_exit = True
        self.thread.join(20)
