"""Drive a headless Chromium over the DevTools protocol (CDP) with tornado's websocket client.

``load_page(url, width, height)`` starts ``chromium --headless --remote-debugging-port=0`` with
a throw-away profile, opens ``url`` in a ``width`` x ``height`` viewport, waits for the load
event, and returns a :class:`PageResult`: the value of a JavaScript probe evaluated in the page,
a PNG screenshot of the viewport and every console error, uncaught exception and browser log
error the page produced (``Runtime.consoleAPICalled`` of type error/assert,
``Runtime.exceptionThrown``, ``Log.entryAdded`` of level error: failed loads, bad images).
"""

from __future__ import annotations

import asyncio
import base64
import json
import re
import shutil
import subprocess
import tempfile
import threading
import urllib.request
from dataclasses import dataclass, field
from typing import Any

from tornado.websocket import websocket_connect

BROWSERS = ("chromium", "chromium-browser", "google-chrome")
_LISTENING = re.compile(r"DevTools listening on (ws://\S+)")


def find_chromium() -> str | None:
    """Path of a Chromium binary, or None."""
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    return None


@dataclass
class PageResult:
    value: Any
    screenshot_png: bytes
    errors: list[str] = field(default_factory=list)


class _Session:
    def __init__(self, ws: Any) -> None:
        self.ws, self.next_id, self.events = ws, 0, []  # type: list[dict[str, Any]]

    async def call(self, method: str, **params: Any) -> dict[str, Any]:
        self.next_id += 1
        ident = self.next_id
        await self.ws.write_message(json.dumps({"id": ident, "method": method, "params": params}))
        while True:
            msg = json.loads(await self.ws.read_message())
            if msg.get("id") == ident:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return dict(msg.get("result", {}))
            self.events.append(msg)

    async def wait_event(self, method: str, timeout_s: float) -> None:
        if any(e.get("method") == method for e in self.events):
            return
        async def read() -> None:
            while True:
                msg = json.loads(await self.ws.read_message())
                self.events.append(msg)
                if msg.get("method") == method:
                    return
        await asyncio.wait_for(read(), timeout_s)


def _errors(events: list[dict[str, Any]]) -> list[str]:
    out = []
    for e in events:
        method, p = e.get("method"), e.get("params", {})
        if method == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            out.append("console: " + " ".join(str(a.get("value", a.get("description")))
                                               for a in p.get("args", [])))
        elif method == "Runtime.exceptionThrown":
            out.append("exception: " + str(p.get("exceptionDetails", {}).get("text")))
        elif method == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
            out.append("log: " + str(p["entry"].get("text")) + " " + str(p["entry"].get("url")))
    return out


async def _drive(port: int, url: str, width: int, height: int, probe_js: str,
                 timeout_s: float) -> PageResult:
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=timeout_s) as r:
        pages = [t for t in json.load(r) if t.get("type") == "page"]
    ws = await asyncio.wait_for(websocket_connect(pages[0]["webSocketDebuggerUrl"],
                                                  max_message_size=256 << 20), timeout_s)
    s = _Session(ws)
    for domain in ("Runtime.enable", "Log.enable", "Page.enable"):
        await s.call(domain)
    await s.call("Emulation.setDeviceMetricsOverride", width=width, height=height,
                 deviceScaleFactor=1, mobile=False)
    await s.call("Page.navigate", url=url)
    await s.wait_event("Page.loadEventFired", timeout_s)
    value = await s.call("Runtime.evaluate", expression=probe_js, returnByValue=True,
                         awaitPromise=True)
    if "exceptionDetails" in value:
        raise RuntimeError(f"probe failed: {value['exceptionDetails']}")
    shot = await s.call("Page.captureScreenshot", format="png")
    ws.close()
    return PageResult(value["result"].get("value"), base64.b64decode(shot["data"]),
                      _errors(s.events))


def load_page(url: str, width: int, height: int, probe_js: str,
              timeout_s: float = 60.0) -> PageResult:
    """Open ``url`` in headless Chromium; the module docstring says what comes back."""
    binary = find_chromium()
    if binary is None:
        raise RuntimeError("no chromium binary")
    with tempfile.TemporaryDirectory(prefix="ductbot-chromium-") as profile:
        proc = subprocess.Popen(
            [binary, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
             "--disable-extensions", "--remote-debugging-port=0", f"--user-data-dir={profile}",
             # no background traffic (component updates, DNS prefetch, ...): the report is a
             # local file, and CI's guard counts any packet leaving loopback
             "--disable-background-networking", "--disable-component-update",
             "--disable-domain-reliability", "--no-pings", "--dns-prefetch-disable",
             "--host-resolver-rules=MAP * ~NOTFOUND",
             f"--window-size={width},{height}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            port = None
            assert proc.stderr is not None
            for line in proc.stderr:  # Chromium prints the DevTools URL once it listens
                match = _LISTENING.search(line)
                if match:
                    port = int(match.group(1).split(":")[2].split("/")[0])
                    break
            if port is None:
                raise RuntimeError(f"chromium exited ({proc.wait()}) before listening")
            # keep draining stderr so a chatty browser never blocks on a full pipe
            threading.Thread(target=proc.stderr.read, daemon=True).start()
            return asyncio.run(_drive(port, url, width, height, probe_js, timeout_s))
        finally:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
