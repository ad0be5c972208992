"""A small Chrome DevTools Protocol driver for Debian's headless ``chromium`` (no browser download).

``Browser.launch()`` starts chromium with a fresh, empty profile and remote debugging on a free
port; ``browser.new_page()`` gives a :class:`Page` with ``goto``, ``eval``, ``wait_for``, ``click``,
``type_into`` and ``screenshot``.
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

from websockets.sync.client import ClientConnection, connect

FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=1366,900",
]


def chromium_path() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


class CDPError(RuntimeError):
    pass


class _Session:
    def __init__(self, url: str) -> None:
        self.ws: ClientConnection = connect(url, max_size=None, open_timeout=20)
        self._id = 0
        self.events: list[dict[str, Any]] = []

    def call(self, method: str, timeout: float = 30.0, **params: Any) -> dict[str, Any]:
        self._id += 1
        mid = self._id
        self.ws.send(json.dumps({"id": mid, "method": method, "params": params}))
        end = time.monotonic() + timeout
        while True:
            msg = json.loads(self.ws.recv(timeout=max(0.01, end - time.monotonic())))
            if msg.get("id") == mid:
                if "error" in msg:
                    raise CDPError(f"{method}: {msg['error']}")
                return dict(msg.get("result", {}))
            self.events.append(msg)

    def close(self) -> None:
        self.ws.close()


class Page:
    def __init__(self, session: _Session) -> None:
        self.s = session
        self.s.call("Page.enable")
        self.s.call("Runtime.enable")

    def goto(self, url: str) -> None:
        self.s.call("Page.navigate", url=url)

    def eval(self, expr: str, timeout: float = 30.0) -> Any:
        r = self.s.call("Runtime.evaluate", timeout=timeout, expression=expr, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in r:
            raise CDPError(f"{expr!r}: {r['exceptionDetails'].get('exception', {}).get('description')}")
        return r.get("result", {}).get("value")

    def wait_for(self, expr: str, timeout: float = 15.0, what: str | None = None) -> Any:
        """Poll ``expr`` until it is truthy; fails after ``timeout`` seconds."""
        end = time.monotonic() + timeout
        last: Any = None
        while time.monotonic() < end:
            try:
                last = self.eval(expr)
            except CDPError:
                last = None
            if last:
                return last
            time.sleep(0.1)
        raise AssertionError(f"timed out after {timeout} s waiting for {what or expr} (last: {last!r})")

    def click(self, selector: str) -> None:
        self.eval(f"document.querySelector({json.dumps(selector)}).click()")

    def type_into(self, selector: str, text: str) -> None:
        self.eval(f"document.querySelector({json.dumps(selector)}).focus()")
        self.eval(f"document.querySelector({json.dumps(selector)}).value = ''")
        self.s.call("Input.insertText", text=text)

    def screenshot_png(self, timeout: float = 120.0) -> bytes:
        """The page as PNG bytes (software WebGL on a loaded machine can take tens of seconds to hand a frame)."""
        return base64.b64decode(self.s.call("Page.captureScreenshot", timeout=timeout, format="png")["data"])

    def screenshot(self, path: Path) -> Path:
        data = self.screenshot_png()
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        return path


class Browser:
    def __init__(self, proc: subprocess.Popen[bytes], profile: str, port: int, browser_path: str) -> None:
        self.proc, self.profile, self.port = proc, profile, port
        self.root = _Session(f"ws://127.0.0.1:{port}{browser_path}")
        self._sessions: list[_Session] = []

    @classmethod
    def launch(cls, exe: str) -> Browser:
        profile = tempfile.mkdtemp(prefix="tankside-chromium-")
        args = [exe, *FLAGS, f"--user-data-dir={profile}", "--remote-debugging-port=0", "about:blank"]
        proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        marker = Path(profile) / "DevToolsActivePort"
        end = time.monotonic() + 30
        while not (marker.exists() and len(marker.read_text().splitlines()) >= 2):
            if proc.poll() is not None or time.monotonic() > end:
                proc.kill()
                raise CDPError(f"chromium did not start (exit {proc.poll()})")
            time.sleep(0.05)
        port_s, path = marker.read_text().splitlines()[:2]
        return cls(proc, profile, int(port_s), path)

    def new_page(self) -> Page:
        tid = self.root.call("Target.createTarget", url="about:blank")["targetId"]
        s = _Session(f"ws://127.0.0.1:{self.port}/devtools/page/{tid}")
        self._sessions.append(s)
        return Page(s)

    def close(self) -> None:
        for s in self._sessions:
            s.close()
        self.root.close()
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)
        shutil.rmtree(self.profile, ignore_errors=True)


def require_chromium() -> str:
    """The chromium executable; missing → skip locally, fail when ``CI=true``."""
    import pytest

    exe = chromium_path()
    if exe is None:
        msg = "Debian's chromium is not installed (run docker/system-deps.sh)"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    return exe
