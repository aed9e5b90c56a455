"""Headless Chromium, driven over the DevTools protocol on a pipe (no port, no extra package).

Used by tests/test_viz_browser.py (and by developers) to open a generated page exactly as a user's browser would,
with software WebGL (SwiftShader), record every request the page makes, evaluate JavaScript in it and
take screenshots::

    with Chromium() as b:
        b.open("file:///tmp/x.html", ready="window.sloshReady === true")
        png = b.screenshot()

``find_chromium()`` looks at ``$SLOSH_PIN_CHROMIUM``, then ``chromium``, ``chromium-browser``,
``google-chrome`` on PATH (Debian: ``apt-get install chromium``).
"""
from __future__ import annotations

import base64
import json
import os
import select
import shutil
import subprocess
import tempfile
import time

#: Flags for a quiet, reproducible, offline-friendly headless browser with software WebGL.
FLAGS = (
    "--headless=new", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader", "--disable-background-networking", "--disable-component-update",
    "--disable-sync", "--no-first-run", "--no-default-browser-check", "--disable-extensions",
    "--disable-dev-shm-usage", "--hide-scrollbars", "--mute-audio", "--disable-breakpad",
    "--disable-features=Translate,MediaRouter,OptimizationHints", "--remote-debugging-pipe",
)


def find_chromium() -> str | None:
    """Path of a Chromium-family browser, or None."""
    env = os.environ.get("SLOSH_PIN_CHROMIUM")
    if env:
        return env if shutil.which(env) or os.path.isfile(env) else None
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        p = shutil.which(name)
        if p:
            return p
    return None


class BrowserError(RuntimeError):
    """The browser failed, timed out or reported a JavaScript exception."""


class Chromium:
    """One headless browser process with one page (a DevTools session on a pipe)."""

    def __init__(self, executable: str | None = None, width: int = 1000, height: int = 750,
                 timeout: float = 60.0):
        exe = executable or find_chromium()
        if exe is None:
            raise BrowserError("no chromium found (apt-get install chromium, or set SLOSH_PIN_CHROMIUM)")
        self.timeout = timeout
        self.profile = tempfile.TemporaryDirectory(prefix="slosh_pin_chromium_")
        to_child_r, self._to_child = os.pipe()
        self._from_child, from_child_w = os.pipe()

        def wire():  # the DevTools pipe protocol: the browser reads fd 3 and writes fd 4
            a, b = os.dup(to_child_r), os.dup(from_child_w)
            os.dup2(a, 3)
            os.dup2(b, 4)

        args = [exe, *FLAGS, f"--user-data-dir={self.profile.name}", f"--window-size={width},{height}",
                "about:blank"]
        self.proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL, preexec_fn=wire, pass_fds=(3, 4))
        os.close(to_child_r)
        os.close(from_child_w)
        self._buf = b""
        self._id = 0
        self.events: list[dict] = []
        self.session = None
        self.width, self.height = width, height
        target = self.call("Target.createTarget", url="about:blank")["targetId"]
        self.session = self.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        for domain in ("Page", "Runtime", "Network", "Log"):
            self.call(f"{domain}.enable")
        self.call("Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1,
                  mobile=False)

    # -- the protocol ---------------------------------------------------------------------------
    def _send(self, msg: dict) -> None:
        data = json.dumps(msg).encode() + b"\0"
        while data:
            n = os.write(self._to_child, data)
            data = data[n:]

    def _recv(self, deadline: float) -> dict:
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise BrowserError("timed out waiting for the browser")
            ready, _, _ = select.select([self._from_child], [], [], left)
            if ready:
                chunk = os.read(self._from_child, 1 << 20)
                if not chunk:
                    raise BrowserError(f"the browser exited (code {self.proc.poll()})")
                self._buf += chunk
        raw, self._buf = self._buf.split(b"\0", 1)
        return json.loads(raw)

    def call(self, method: str, timeout: float | None = None, **params) -> dict:
        """Send one DevTools command (to the page session once attached) and return its result."""
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params}
        if self.session and not method.startswith("Target."):
            msg["sessionId"] = self.session
        self._send(msg)
        deadline = time.monotonic() + (timeout or self.timeout)
        while True:
            reply = self._recv(deadline)
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise BrowserError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            if "method" in reply:
                self.events.append(reply)

    # -- what a test needs ----------------------------------------------------------------------
    def evaluate(self, expression: str, timeout: float | None = None):
        """Value of a JavaScript expression (promises awaited); JS exceptions raise BrowserError."""
        r = self.call("Runtime.evaluate", timeout=timeout, expression=expression, returnByValue=True,
                      awaitPromise=True)
        if "exceptionDetails" in r:
            raise BrowserError(f"JavaScript: {r['exceptionDetails'].get('exception', {}).get('description') or r['exceptionDetails']}")
        return r.get("result", {}).get("value")

    def open(self, url: str, ready: str | None = None, timeout: float | None = None) -> None:
        """Navigate and wait until the ``ready`` expression is true (or the load event)."""
        self.call("Page.navigate", url=url)
        deadline = time.monotonic() + (timeout or self.timeout)
        expr = ready or "document.readyState === 'complete'"
        while time.monotonic() < deadline:
            try:
                if self.evaluate(f"Boolean({expr})", timeout=max(1.0, deadline - time.monotonic())):
                    return
            except BrowserError:
                pass  # the page may still be loading
            time.sleep(0.1)
        raise BrowserError(f"{url}: not ready ({expr}) within {timeout or self.timeout:g} s; "
                           f"JS errors: {self.exceptions()}")

    def screenshot(self) -> bytes:
        """PNG bytes of the viewport."""
        return base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])

    def requests(self) -> list[str]:
        """URLs of every request the page made."""
        return [e["params"]["request"]["url"] for e in self.events
                if e.get("method") == "Network.requestWillBeSent"]

    def exceptions(self) -> list[str]:
        """Uncaught JavaScript exceptions reported by the page."""
        out = []
        for e in self.events:
            if e.get("method") == "Runtime.exceptionThrown":
                d = e["params"]["exceptionDetails"]
                out.append(d.get("exception", {}).get("description") or d.get("text", ""))
        return out

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.session = None
                self.call("Browser.close", timeout=5)
            except (BrowserError, OSError):
                pass
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        for fd in (self._to_child, self._from_child):
            try:
                os.close(fd)
            except OSError:
                pass
        self.profile.cleanup()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
