"""Debian's headless ``chromium`` for the browser tests, driven by Playwright's sync API (no browser download).

``Browser.launch(exe)`` starts that chromium (``executable_path``) with one fresh, empty browser context: every
page of one ``Browser`` shares its cookies, as tabs of one profile do (``sign_in`` clears them first).
``browser.new_page()`` gives a :class:`Page` with ``goto``, ``eval``, ``wait_for``, ``click``, ``type_into`` and
``screenshot``; ``page.pw`` is the Playwright page itself, for the mouse and the keyboard.

Playwright's sync API belongs to the thread that started it: a page is only used from the test's own thread.
The chromium processes are Playwright's children (their own process group): ``close()`` ends them, and so
does the Playwright driver when this process ends without closing (its pipe closes).
"""

from __future__ import annotations

import json
import os
import shutil
import threading
import time
from pathlib import Path
from typing import Any, ClassVar

from playwright.sync_api import Browser as PlaywrightBrowser
from playwright.sync_api import BrowserContext, Playwright, ViewportSize, sync_playwright
from playwright.sync_api import Error as PlaywrightError
from playwright.sync_api import Page as PlaywrightPage

# besides Playwright's own (headless, no sandbox, no background networking or component updates, ...)
FLAGS = ["--disable-gpu", "--disable-quic", "--no-first-run", "--disable-sync", "--window-size=1366,900"]
#: Playwright hides scrollbars in headless mode; the pages are laid out (and tested) with them, as users see them
SHOWN_DEFAULTS = ["--hide-scrollbars"]
EVAL_TIMEOUT_S = 30.0
ACTION_TIMEOUT_S = 60.0  # navigation and the like, on a loaded machine (2 cores)
SCREENSHOT_TIMEOUT_S = 120.0  # software WebGL on a loaded machine can take tens of seconds to hand a frame

# The expression runs as the DevTools console runs it (global scope, its completion value, a promise awaited
# but for at most ``ms``: one that never settles fails instead of hanging the test) and comes back as JSON
# (NaN and Infinity as null, a DOM node as {}, undefined as None).
_EVAL = """([expr, ms]) => {
  const json = (v) => (v === undefined ? undefined : JSON.stringify(v));
  const v = (0, eval)(expr);
  if (!v || typeof v.then !== 'function') return json(v);
  return new Promise((resolve, reject) => {
    const t = setTimeout(() => reject(new Error(`no answer after ${ms / 1000} s`)), ms);
    v.then((r) => { clearTimeout(t); resolve(json(r)); }, (e) => { clearTimeout(t); reject(e); });
  });
}"""


def chromium_path() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


class BrowserError(RuntimeError):
    """A script in the page failed (its message), or chromium did not start."""


class _Driver:
    """One Playwright driver for this process, shared by every open ``Browser`` (a second sync Playwright cannot
    start in a thread that runs one), stopped when the last one closes."""

    pw: Playwright | None = None
    users = 0
    thread: int | None = None

    @classmethod
    def acquire(cls) -> Playwright:
        if cls.pw is None:
            cls.pw = sync_playwright().start()
            cls.thread = threading.get_ident()
        check_thread()
        cls.users += 1
        return cls.pw

    @classmethod
    def release(cls) -> None:
        cls.users -= 1
        if cls.users == 0 and cls.pw is not None:
            pw, cls.pw, cls.thread = cls.pw, None, None
            pw.stop()


def check_thread() -> None:
    if _Driver.thread is not None and threading.get_ident() != _Driver.thread:
        raise BrowserError("Playwright's sync API is bound to the thread that started it: use pages from that one")


class Page:
    #: every page opened and not closed yet, oldest first (:func:`close_pages_except`)
    open: ClassVar[list[Page]] = []

    def __init__(self, page: PlaywrightPage, browser: Browser) -> None:
        self.pw = page
        self.browser = browser
        self._window: ViewportSize | None = None  # the size before the first viewport()

    def goto(self, url: str) -> None:
        """Navigate; returns once the new document is committed (the callers wait for what they need in it)."""
        check_thread()
        self.pw.goto(url, wait_until="commit")

    def eval(self, expr: str, timeout: float = EVAL_TIMEOUT_S) -> Any:
        """``expr``'s value as JSON (a promise awaited); a script error raises :class:`BrowserError`."""
        check_thread()
        try:
            got = self.pw.evaluate(_EVAL, [expr, int(timeout * 1000)])
        except PlaywrightError as e:
            if self.pw.is_closed():
                raise
            raise BrowserError(f"{expr!r}: {e.message.splitlines()[0]}") from None
        return None if got is None else json.loads(got)

    def wait_for(self, expr: str, timeout: float = 15.0, what: str | None = None) -> Any:
        """Poll ``expr`` (every 0.1 s) until it is truthy, its value; fails after ``timeout`` seconds."""
        end = time.monotonic() + timeout
        last: Any = None
        while time.monotonic() < end:
            try:
                last = self.eval(expr)
            except BrowserError:  # not there yet, or the document is being replaced
                last = None
            if last:
                return last
            self.pw.wait_for_timeout(100)
        raise AssertionError(f"timed out after {timeout} s waiting for {what or expr} (last: {last!r})")

    def click(self, selector: str) -> None:
        """The element's own ``click()`` (no pointer: it works on any element the selector finds)."""
        self.eval(f"document.querySelector({json.dumps(selector)}).click()")

    def type_into(self, selector: str, text: str) -> None:
        """Focus the field, empty it, and insert ``text`` as typed (one input event)."""
        self.eval(f"document.querySelector({json.dumps(selector)}).focus()")
        self.eval(f"document.querySelector({json.dumps(selector)}).value = ''")
        self.pw.keyboard.insert_text(text)

    def viewport(self, width: int | None = None, height: int | None = None) -> None:
        """Lay the page out at ``width`` × ``height`` CSS px (device scale 1); no size: the window's again."""
        if self._window is None:
            self._window = self.eval("({width: innerWidth, height: innerHeight})")
        size: ViewportSize = {"width": width, "height": height} if width and height else self._window
        self.pw.set_viewport_size(size)

    def screenshot_png(self, timeout: float = SCREENSHOT_TIMEOUT_S) -> bytes:
        """The viewport as PNG bytes."""
        check_thread()
        return self.pw.screenshot(type="png", timeout=timeout * 1000, animations="allow", caret="initial")

    def screenshot(self, path: Path) -> Path:
        data = self.screenshot_png()
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        return path

    def close(self) -> None:
        if self in Page.open:
            Page.open.remove(self)
        if not self.pw.is_closed():
            self.pw.close()


class Browser:
    #: every launched Browser not closed yet (:func:`close_all`)
    open: ClassVar[set[Browser]] = set()

    def __init__(self, browser: PlaywrightBrowser, context: BrowserContext) -> None:
        self.pw, self.context = browser, context
        self._closed = False
        Browser.open.add(self)

    @classmethod
    def launch(cls, exe: str) -> Browser:
        pw = _Driver.acquire()
        b: PlaywrightBrowser | None = None
        try:
            b = pw.chromium.launch(
                executable_path=exe,
                args=FLAGS,
                ignore_default_args=SHOWN_DEFAULTS,
                timeout=ACTION_TIMEOUT_S * 1000,
            )
            # no emulated viewport: a page is as large as chromium's headless window (1366×813 inside a
            # 1366×900 window, screen 800×600), as the tests were written for; ``Page.viewport`` sets one
            ctx = b.new_context(no_viewport=True)
            ctx.set_default_timeout(ACTION_TIMEOUT_S * 1000)
        except BaseException as e:
            if b is not None:
                b.close()
            _Driver.release()
            if isinstance(e, PlaywrightError):
                raise BrowserError(f"chromium ({exe}) did not start: {e.message}") from None
            raise
        return cls(b, ctx)

    def new_page(self) -> Page:
        check_thread()
        page = Page(self.context.new_page(), self)
        Page.open.append(page)
        return page

    def clear_cookies(self) -> None:
        """Every page of this browser signed out (one context: one cookie jar)."""
        self.context.clear_cookies()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        Browser.open.discard(self)
        Page.open[:] = [p for p in Page.open if p.browser is not self]
        try:
            self.pw.close()  # its contexts and pages too; the chromium processes end
        finally:
            _Driver.release()


def close_pages_except(kept: list[Page]) -> None:
    """Close every open page but ``kept`` (a test's own pages once it ends: ``kept`` were open before it).

    Playwright keeps every page visible (each its own window), where a tab the old driver opened sent the one
    before it to the background; a page left open keeps its timers, its event socket and a Setup page's camera
    previews running, and the station (in the test process) rendering frames for it, for every later test."""
    for page in [p for p in Page.open if p not in kept]:
        page.close()


def close_all() -> None:
    """Close every Browser still open (one whose fixture failed half-way), so that neither chromium nor the
    Playwright driver outlives the test module (the driver marks its event loop as running in this thread)."""
    for b in list(Browser.open):
        b.close()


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
