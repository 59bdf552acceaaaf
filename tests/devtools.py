"""Headless Chromium driven over its DevTools protocol, for tests and benchmarks that wait on
what a page shows (no fixed sleeps: the DOM is polled under one deadline)."""

import asyncio
import base64
import json
import shutil
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

from helpers import free_port

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = [
    "--headless=old",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=1400,900",
]


class Browser:
    """Headless Chromium driven over its DevTools protocol: open a page, poll its DOM."""

    def __init__(self, binary: str | None = CHROMIUM) -> None:
        self.port = free_port()
        self.profile = tempfile.TemporaryDirectory(ignore_cleanup_errors=True)
        self.process = subprocess.Popen(
            [
                binary,
                *FLAGS,
                f"--user-data-dir={self.profile.name}",
                f"--remote-debugging-port={self.port}",
                "about:blank",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        deadline = time.time() + 30
        while time.time() < deadline:
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{self.port}/json/version").read()
                return
            except OSError:
                time.sleep(0.1)
        raise RuntimeError("chromium did not start")

    def seconds_until(self, url: str, marker: str, deadline_s: float = 120.0, then=None) -> float:
        """Seconds from opening ``url`` in a new tab until its DOM holds ``marker`` (nan at the
        deadline). ``then``: optional ``(action, marker)``: once the first marker shows, call
        ``action()`` and wait, in the same page (no reload), for the second marker as well."""
        return self.wait_for(url, marker, deadline_s, then)[0]

    def wait_for(
        self, url: str, marker: str, deadline_s: float = 120.0, then=None, screenshot=None
    ) -> tuple[float, str]:
        """`seconds_until`, and the page's HTML at that moment ("" at the deadline).

        ``screenshot``: a PNG path, written once the marker shows (after a 1 s settle).
        """
        return asyncio.run(self._until(url, marker, deadline_s, then, screenshot))[:2]

    def evaluate_when(self, url: str, marker: str, expression: str, deadline_s: float = 120.0):
        """The value of the JavaScript ``expression`` in ``url``'s page once its DOM holds
        ``marker`` (after a 1 s settle; returned by value, JSON-like), None at the deadline."""
        return asyncio.run(self._until(url, marker, deadline_s, None, None, expression))[2]

    async def _until(
        self, url: str, marker: str, deadline_s: float, then, screenshot=None, expression=None
    ) -> tuple[float, str, object]:
        import websockets

        request = urllib.request.Request(
            f"http://127.0.0.1:{self.port}/json/new?about:blank", method="PUT"
        )
        tab = json.loads(urllib.request.urlopen(request).read())
        async with websockets.connect(tab["webSocketDebuggerUrl"], max_size=None) as ws:
            ids = iter(range(1, 1_000_000))

            async def call(method: str, **params):
                ident = next(ids)
                await ws.send(json.dumps({"id": ident, "method": method, "params": params}))
                while True:
                    reply = json.loads(await ws.recv())
                    if reply.get("id") == ident:
                        return reply.get("result", {})

            async def html() -> str:
                expression = "document.documentElement.outerHTML"
                result = await call("Runtime.evaluate", expression=expression, returnByValue=True)
                return result.get("result", {}).get("value", "")

            viewport = {"width": 1400, "height": 900, "deviceScaleFactor": 1, "mobile": False}
            await call("Emulation.setDeviceMetricsOverride", **viewport)
            start = time.perf_counter()
            await call("Page.navigate", url=url)
            waiting = [marker] if then is None else [marker, then[1]]
            while time.perf_counter() - start < deadline_s:
                page = await html()
                if waiting[0] in page:
                    waiting.pop(0)
                    if not waiting:
                        seconds = time.perf_counter() - start
                        if screenshot is not None or expression is not None:
                            await asyncio.sleep(1.0)  # let the chart finish drawing
                        if screenshot is not None:
                            shot = await call("Page.captureScreenshot", format="png")
                            Path(screenshot).write_bytes(base64.b64decode(shot["data"]))
                        value = None
                        if expression is not None:
                            result = await call(
                                "Runtime.evaluate", expression=expression, returnByValue=True
                            )
                            value = result.get("result", {}).get("value")
                        return seconds, page, value
                    then[0]()
                    continue
                await asyncio.sleep(0.1)
        return float("nan"), "", None

    def close(self) -> None:
        self.process.terminate()
        self.process.wait(timeout=30)
        self.profile.cleanup()
