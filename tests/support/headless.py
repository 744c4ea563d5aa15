"""Open a page in headless Chromium and report JavaScript errors, requests and a screenshot.

Used by the viewer tests and to make the screenshots of ``docs/viewing.md``. It talks
to Chromium over the DevTools protocol through a minimal websocket client written on the
standard library (no extra dependency).

For each page, :meth:`HeadlessChromium.open` records

- errors: uncaught exceptions (``Runtime.exceptionThrown``), ``console.error`` and
  ``console.assert`` calls (``Runtime.consoleAPICalled``) and browser log entries of
  level "error" (``Log.entryAdded``: failed loads, blocked requests, ...);
- requests: every URL the page asked for (``Network.requestWillBeSent``), so a test can
  check that nothing left the machine;
- a PNG screenshot (``Page.captureScreenshot``) and the values of given expressions.

Chromium is started with ``--headless --no-sandbox --disable-gpu`` (software WebGL,
``--enable-unsafe-swiftshader``), no background networking and a fresh profile folder
that is removed on close.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import shutil
import signal
import socket
import struct
import subprocess
import tempfile
import time
import urllib.request
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

from vsc_force.exceptions import VscForceError

CHROMIUM = "/usr/bin/chromium"
"""Default Chromium executable (Debian's ``chromium`` package)."""

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--enable-unsafe-swiftshader", "--hide-scrollbars", "--mute-audio",
         "--remote-debugging-port=0")
"""Command-line flags Chromium is started with (plus the window size and profile)."""


class BrowserError(VscForceError, RuntimeError):
    """Headless Chromium could not be started or did not answer in time."""


@dataclass
class PageReport:
    """What a page did in the browser.

    Attributes:
        url: The page's URL.
        errors: JavaScript exceptions, console errors and error log entries.
        warnings: Console warnings (for information).
        requests: URLs the page requested (the page itself included).
        screenshot: PNG of the viewport.
        values: Results of the expressions given to :meth:`HeadlessChromium.open`.
    """

    url: str
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)
    screenshot: bytes = b""
    values: dict[str, Any] = field(default_factory=dict)

    def external_requests(self) -> list[str]:
        """Requested URLs that are not ``file:``, ``data:``, ``blob:`` or ``about:``."""
        local = ("file:", "data:", "blob:", "about:")
        return [u for u in self.requests if not u.startswith(local)]


class _WebSocket:
    """A minimal client-side websocket (RFC 6455): text frames, ping, close."""

    def __init__(self, url: str, timeout: float):
        parts = urlparse(url)
        self.sock = socket.create_connection((parts.hostname, parts.port), timeout=timeout)
        key = base64.b64encode(os.urandom(16)).decode()
        request = (f"GET {parts.path} HTTP/1.1\r\nHost: {parts.hostname}:{parts.port}\r\n"
                   "Upgrade: websocket\r\nConnection: Upgrade\r\n"
                   f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n")
        self.sock.sendall(request.encode())
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(4096)
            if not chunk:
                raise BrowserError("the DevTools websocket closed during the handshake")
            head += chunk
        status, _, rest = head.partition(b"\r\n\r\n")
        if b" 101 " not in status.split(b"\r\n")[0]:
            raise BrowserError(f"DevTools websocket refused: {status.splitlines()[0]!r}")
        self.buffer = rest

    def _read(self, n: int) -> bytes:
        while len(self.buffer) < n:
            chunk = self.sock.recv(max(65536, n - len(self.buffer)))
            if not chunk:
                raise BrowserError("the DevTools websocket closed")
            self.buffer += chunk
        out, self.buffer = self.buffer[:n], self.buffer[n:]
        return out

    def _send_frame(self, opcode: int, payload: bytes) -> None:
        header = bytes([0x80 | opcode])
        n = len(payload)
        if n < 126:
            header += bytes([0x80 | n])
        elif n < 1 << 16:
            header += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            header += bytes([0x80 | 127]) + struct.pack(">Q", n)
        mask = os.urandom(4)
        masked = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
        self.sock.sendall(header + mask + masked)

    def send(self, text: str) -> None:
        self._send_frame(0x1, text.encode())

    def recv(self) -> str:
        message = b""
        while True:
            first, second = self._read(2)
            opcode, length = first & 0x0F, second & 0x7F
            if length == 126:
                (length,) = struct.unpack(">H", self._read(2))
            elif length == 127:
                (length,) = struct.unpack(">Q", self._read(8))
            mask = self._read(4) if second & 0x80 else None
            payload = self._read(length)
            if mask:
                payload = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
            if opcode == 0x8:
                raise BrowserError("the DevTools websocket was closed by the browser")
            if opcode == 0x9:
                self._send_frame(0xA, payload)
                continue
            if opcode in (0x0, 0x1, 0x2):
                message += payload
                if first & 0x80:
                    return message.decode()

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self._send_frame(0x8, b"")
        self.sock.close()


class HeadlessChromium:
    """A headless Chromium driven over the DevTools protocol; a context manager.

    Args:
        executable: Chromium binary.
        width: Viewport width [px].
        height: Viewport height [px].
        timeout: Seconds allowed for start-up and for each page step.

    Raises:
        BrowserError: Chromium is missing or did not start.
    """

    def __init__(self, executable: str = CHROMIUM, width: int = 1200, height: int = 800,
                 timeout: float = 60.0):
        if not Path(executable).is_file():
            raise BrowserError(f"Chromium not found at {executable}")
        self.timeout = timeout
        self.profile = tempfile.mkdtemp(prefix="vsc-force-chromium-")
        self.process = subprocess.Popen(
            [executable, *FLAGS, f"--window-size={width},{height}",
             f"--user-data-dir={self.profile}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            port = self._devtools_port()
            targets = json.loads(urllib.request.urlopen(
                f"http://127.0.0.1:{port}/json/list", timeout=timeout).read())
            page = next(t for t in targets if t.get("type") == "page")
            self.ws = _WebSocket(page["webSocketDebuggerUrl"], timeout)
            self._id = 0
            self._events: list[dict] = []
            for domain in ("Page", "Runtime", "Log", "Network"):
                self.call(f"{domain}.enable")
            self.call("Emulation.setDeviceMetricsOverride",
                      {"width": width, "height": height, "deviceScaleFactor": 1,
                       "mobile": False})
        except Exception:
            self.close()
            raise

    def _devtools_port(self) -> int:
        marker = Path(self.profile) / "DevToolsActivePort"
        deadline = time.monotonic() + self.timeout
        while time.monotonic() < deadline:
            if marker.is_file():
                lines = marker.read_text().split()
                if lines:
                    return int(lines[0])
            if self.process.poll() is not None:
                raise BrowserError(f"Chromium exited with code {self.process.returncode}")
            time.sleep(0.05)
        raise BrowserError("Chromium did not open its DevTools port in time")

    # ------------------------------------------------------------------ protocol
    def call(self, method: str, params: Mapping[str, Any] | None = None) -> dict:
        """Send one DevTools command and return its result (events are kept)."""
        self._id += 1
        ident = self._id
        self.ws.send(json.dumps({"id": ident, "method": method, "params": dict(params or {})}))
        while True:
            message = json.loads(self.ws.recv())
            if message.get("id") == ident:
                if "error" in message:
                    raise BrowserError(f"{method} failed: {message['error']}")
                return message.get("result", {})
            if "method" in message:
                self._events.append(message)

    def evaluate(self, expression: str, await_promise: bool = False) -> Any:
        """Value of a JavaScript expression in the page (JSON-serialisable values).

        Raises:
            BrowserError: The expression threw.
        """
        result = self.call("Runtime.evaluate", {"expression": expression,
                                                "returnByValue": True,
                                                "awaitPromise": await_promise})
        if "exceptionDetails" in result:
            details = result["exceptionDetails"]
            text = details.get("exception", {}).get("description") or details.get("text")
            raise BrowserError(f"evaluating {expression!r} threw: {text}")
        return result.get("result", {}).get("value")

    def _wait_event(self, method: str) -> dict:
        deadline = time.monotonic() + self.timeout
        seen = 0
        while time.monotonic() < deadline:
            for event in self._events[seen:]:
                if event["method"] == method:
                    return event
            seen = len(self._events)
            message = json.loads(self.ws.recv())
            if "method" in message:
                self._events.append(message)
        raise BrowserError(f"timed out waiting for {method}")

    # ------------------------------------------------------------------ pages
    def open(self, page: str | os.PathLike, *, ready: str = "window.vscReady === true",
             seek: float | None = None, before_screenshot: str | None = None,
             evaluate: Mapping[str, str] | None = None, frames: int = 3) -> PageReport:
        """Load a page, wait until it is ready, and report what it did.

        Args:
            page: An HTML file (or a URL).
            ready: Expression that becomes true when the page has built its scene.
            seek: Pause the meshcat animation at this time [s] before the screenshot.
            before_screenshot: JavaScript run just before the screenshot.
            evaluate: Name to JavaScript expression, evaluated after the screenshot.
            frames: Animation frames to let the page render before the screenshot.

        Returns:
            The page's report.

        Raises:
            BrowserError: The page did not load or get ready in time.
        """
        text = os.fspath(page)
        url = text if "://" in text else Path(text).resolve().as_uri()
        self._events = []
        self.call("Page.navigate", {"url": url})
        self._wait_event("Page.loadEventFired")
        deadline = time.monotonic() + self.timeout
        while not self.evaluate(f"Boolean({ready})"):
            if any(e["method"] == "Runtime.exceptionThrown" for e in self._events):
                break  # the page failed; report what happened
            if time.monotonic() > deadline:
                raise BrowserError(f"{url} did not become ready ({ready})")
            time.sleep(0.05)
        if seek is not None:
            self.evaluate(f"viewer.animator.pause(); viewer.animator.seek({float(seek)});"
                          f"viewer.animator.display_progress({float(seek)}); true")
        if before_screenshot:
            self.evaluate(before_screenshot)
        self.evaluate("new Promise(done => { let n = 0; const step = () => "
                      f"(++n >= {int(frames)} ? done(true) : requestAnimationFrame(step)); "
                      "requestAnimationFrame(step); })", await_promise=True)
        shot = self.call("Page.captureScreenshot", {"format": "png"})
        report = PageReport(url=url, screenshot=base64.b64decode(shot["data"]))
        report.values = {name: self.evaluate(expr) for name, expr in (evaluate or {}).items()}
        self.call("Runtime.evaluate", {"expression": "0"})  # flush pending events
        for event in self._events:
            _classify(event, report)
        return report

    def close(self) -> None:
        """Stop Chromium and remove its profile folder."""
        ws = getattr(self, "ws", None)
        if ws is not None:
            ws.close()
        if self.process.poll() is None:
            try:
                os.killpg(self.process.pid, signal.SIGTERM)
                self.process.wait(timeout=10)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()
        shutil.rmtree(self.profile, ignore_errors=True)

    def __enter__(self) -> HeadlessChromium:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _classify(event: dict, report: PageReport) -> None:
    method, params = event["method"], event.get("params", {})
    if method == "Runtime.exceptionThrown":
        details = params.get("exceptionDetails", {})
        text = details.get("exception", {}).get("description") or details.get("text", "")
        report.errors.append(f"exception: {text}")
    elif method == "Runtime.consoleAPICalled":
        args = " ".join(str(a.get("value", a.get("description", "")))
                        for a in params.get("args", []))
        if params.get("type") in ("error", "assert"):
            report.errors.append(f"console.{params['type']}: {args}")
        elif params.get("type") == "warning":
            report.warnings.append(f"console.warn: {args}")
    elif method == "Log.entryAdded":
        entry = params.get("entry", {})
        where = f" [{entry['url']}]" if entry.get("url") else ""
        text = f"log ({entry.get('source')}): {entry.get('text')}{where}"
        if entry.get("level") == "error":
            report.errors.append(text)
        elif entry.get("level") == "warning":
            report.warnings.append(text)
    elif method == "Network.requestWillBeSent":
        report.requests.append(params.get("request", {}).get("url", ""))
