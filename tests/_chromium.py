"""Headless Chromium driven over the DevTools protocol, for the HTML report tests.

Why this way: Chromium speaks the DevTools protocol (CDP) over a pair of pipes
(``--remote-debugging-pipe``: JSON messages separated by NUL bytes on file
descriptors 3 and 4).  That needs no WebDriver binary (Selenium would need
Debian's ``chromium-driver`` too), no browser download (Playwright and
pyppeteer fetch their own builds, which this project cannot do), no TCP port
(parallel test runs cannot collide) and no third-party Python package: the
protocol's few commands used here are plain JSON.

:func:`find_or_install_chromium` is the test set-up: it returns Debian's
``chromium``, installing it with apt-get when missing and allowed (root), or
None with the reason it cannot be had.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import queue
import shutil
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--no-default-browser-check",
    "--disable-extensions",
    "--remote-debugging-pipe",
)

_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def _which() -> str | None:
    for name in _NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def find_or_install_chromium() -> tuple[str | None, str]:
    """Path of a Chromium binary (installing Debian's ``chromium`` if needed), or None and why not."""
    exe = _which()
    if exe:
        return exe, ""
    if not shutil.which("apt-get"):
        return None, "Chromium is not installed and there is no apt-get to install Debian's chromium package"
    if os.geteuid() != 0:
        return None, "Chromium is not installed; installing Debian's chromium package needs root (apt-get)"
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    cmd = ["apt-get", "install", "-y", "--no-install-recommends", "chromium"]
    log = ""
    for attempt in range(2):
        if attempt:  # package lists may be missing or stale on a fresh machine
            subprocess.run(["apt-get", "update"], env=env, capture_output=True, timeout=600, check=False)
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1200, check=False)
        lines = (done.stdout + done.stderr).strip().splitlines()
        log = lines[-1] if lines else f"exit code {done.returncode}"
        exe = _which()
        if done.returncode == 0 and exe:
            return exe, ""
    return None, f"apt-get could not install Debian's chromium package: {log}"


@dataclass
class PageCheck:
    """What a page showed: console errors, images, tables, layout width, the visible text."""

    errors: list[str] = field(default_factory=list)
    images: list[dict] = field(default_factory=list)
    tables: dict[str, list[list[str]]] = field(default_factory=dict)
    scroll_width: int = 0
    client_width: int = 0
    title: str = ""
    text: str = ""
    #: Text of the paragraphs, headings and list items that start within the first viewport (no scrolling).
    first_screen: str = ""


class Chromium:
    """One headless Chromium process; :meth:`open` loads a page in a fresh tab.

    Parameters
    ----------
    exe : str
        The browser binary.
    """

    def __init__(self, exe: str):
        self.profile = tempfile.mkdtemp(prefix="ehatrack-chromium-")
        cmd_r, self._cmd_w = os.pipe()
        self._res_r, res_w = os.pipe()

        def wire():  # the child reads commands on fd 3 and writes replies on fd 4
            os.dup2(cmd_r, 3)
            os.dup2(res_w, 4)

        self.proc = subprocess.Popen(
            [exe, *FLAGS, f"--user-data-dir={self.profile}", "about:blank"],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            pass_fds=(3, 4),
            preexec_fn=wire,
        )
        os.close(cmd_r)
        os.close(res_w)
        self._next = 0
        self._replies: dict[int, dict] = {}
        self._events: queue.Queue = queue.Queue()
        self._cond = threading.Condition()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self.call("Browser.getVersion", timeout=30)

    def _read(self) -> None:
        buf = b""
        with os.fdopen(self._res_r, "rb", buffering=0) as f:
            while True:
                chunk = f.read(1 << 16)
                if not chunk:
                    break
                buf += chunk
                while b"\0" in buf:
                    raw, buf = buf.split(b"\0", 1)
                    msg = json.loads(raw)
                    if "id" in msg:
                        with self._cond:
                            self._replies[msg["id"]] = msg
                            self._cond.notify_all()
                    else:
                        self._events.put(msg)
        with self._cond:
            self._cond.notify_all()

    def call(self, method: str, params: dict | None = None, session: str | None = None, timeout: float = 60) -> dict:
        """Send one CDP command and wait for its result (raises on a protocol error)."""
        self._next += 1
        ident = self._next
        msg: dict = {"id": ident, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._cmd_w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout
        with self._cond:
            while ident not in self._replies:
                left = deadline - time.monotonic()
                if left <= 0 or self.proc.poll() is not None:
                    raise RuntimeError(f"Chromium did not answer {method} (exit code {self.proc.poll()})")
                self._cond.wait(min(left, 0.5))
            reply = self._replies.pop(ident)
        if "error" in reply:
            raise RuntimeError(f"{method}: {reply['error']}")
        return reply.get("result", {})

    def _wait_event(self, session: str, method: str, timeout: float, sink: list) -> None:
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise RuntimeError(f"no {method} within {timeout} s")
            try:
                ev = self._events.get(timeout=left)
            except queue.Empty:
                continue
            sink.append(ev)
            if ev.get("sessionId") == session and ev.get("method") == method:
                return

    def open(
        self,
        path: Path,
        width: int = 1200,
        height: int = 900,
        mobile: bool = False,
        screenshot: Path | None = None,
        pdf: Path | None = None,
    ) -> PageCheck:
        """Load ``path`` in a new tab of ``width`` x ``height`` CSS pixels and inspect it.

        Parameters
        ----------
        path : Path
            The HTML file.
        width, height : int
            Viewport, CSS pixels.
        mobile : bool
            Emulate a phone (viewport meta honoured, device scale 2).
        screenshot : Path, optional
            Write a full-page PNG screenshot there.
        pdf : Path, optional
            Print the page to PDF there (the print style sheet applies).
        """
        target = self.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = self.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        events: list = []
        try:
            for domain in ("Page", "Runtime", "Log"):
                self.call(f"{domain}.enable", session=session)
            self.call(
                "Emulation.setDeviceMetricsOverride",
                {"width": width, "height": height, "deviceScaleFactor": 2 if mobile else 1, "mobile": mobile},
                session=session,
            )
            self.call("Page.navigate", {"url": Path(path).resolve().as_uri()}, session=session)
            self._wait_event(session, "Page.loadEventFired", 60, events)
            probe = """(() => {
                const tables = {};
                for (const t of document.querySelectorAll('table[id]')) {
                    tables[t.id] = Array.from(t.rows).map(r => Array.from(r.cells).map(c => c.innerText.trim()));
                }
                return {
                    title: document.title,
                    text: document.body.innerText,
                    firstScreen: Array.from(document.querySelectorAll('h1, h2, h3, p, li'))
                        .filter(e => e.getBoundingClientRect().top < window.innerHeight)
                        .map(e => e.innerText).join(' | '),
                    images: Array.from(document.images).map(i => ({alt: i.alt, complete: i.complete,
                        width: i.naturalWidth, height: i.naturalHeight, shown: i.getBoundingClientRect().width})),
                    tables: tables,
                    scrollWidth: document.documentElement.scrollWidth,
                    clientWidth: document.documentElement.clientWidth,
                };
            })()"""
            value = self.call(
                "Runtime.evaluate", {"expression": probe, "returnByValue": True, "awaitPromise": True}, session=session
            )["result"]["value"]
            if screenshot is not None:
                size = self.call("Page.getLayoutMetrics", session=session)["cssContentSize"]
                shot = self.call(
                    "Page.captureScreenshot",
                    {
                        "format": "png",
                        "captureBeyondViewport": True,
                        "clip": {"x": 0, "y": 0, "width": width, "height": min(size["height"], 16000), "scale": 1},
                    },
                    session=session,
                )
                Path(screenshot).write_bytes(base64.b64decode(shot["data"]))
            if pdf is not None:
                printed = self.call("Page.printToPDF", {"printBackground": False}, session=session)
                Path(pdf).write_bytes(base64.b64decode(printed["data"]))
            time.sleep(0.2)  # late console messages
            while True:
                try:
                    events.append(self._events.get_nowait())
                except queue.Empty:
                    break
        finally:
            self.call("Target.closeTarget", {"targetId": target})
        check = PageCheck(
            images=value["images"],
            tables=value["tables"],
            scroll_width=value["scrollWidth"],
            client_width=value["clientWidth"],
            title=value["title"],
            text=value["text"],
            first_screen=value["firstScreen"],
        )
        for ev in events:
            if ev.get("sessionId") != session:
                continue
            m, p = ev.get("method"), ev.get("params", {})
            if m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                check.errors.append(
                    "console: " + " ".join(str(a.get("value", a.get("description"))) for a in p["args"])
                )
            elif m == "Runtime.exceptionThrown":
                det = p["exceptionDetails"]
                check.errors.append(f"exception: {det.get('exception', {}).get('description') or det.get('text', '')}")
            elif m == "Log.entryAdded" and p["entry"].get("level") == "error":
                check.errors.append(f"log: {p['entry'].get('text')} {p['entry'].get('url', '')}")
        return check

    def close(self) -> None:
        """End the browser and remove its profile."""
        with contextlib.suppress(RuntimeError):
            self.call("Browser.close", timeout=10)
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._cmd_w)
        shutil.rmtree(self.profile, ignore_errors=True)
