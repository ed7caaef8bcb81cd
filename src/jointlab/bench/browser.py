"""Headless Chromium driven through the DevTools protocol (``--remote-debugging-pipe``: JSON
messages over two pipes, fds 3 and 4; no WebSocket client, nothing beyond the standard library).

Used by the report page's browser tests and by the bench row ``page.browser_cpu``
(:mod:`jointlab.bench.page`). Chromium starts with a new, empty profile folder, no GPU, no
sandbox (containers), and none of its background network traffic (component updates, sync,
QUIC); the pages it is pointed at are ``file://`` pages.
"""

from __future__ import annotations

import json
import os
import select
import shutil
import subprocess
import time
from pathlib import Path

from jointlab.errors import JointlabError

#: Chromium's command-line flags besides the profile folder, the pipe and the window size.
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", "--no-first-run", "--disable-quic", "--hide-scrollbars", "--mute-audio")
#: The executable looked up on PATH (Debian's ``chromium`` package).
EXECUTABLE = "chromium"


class BrowserError(JointlabError, RuntimeError):
    """Chromium is missing, closed its pipe, or answered a command with an error."""


def chromium_path(executable: str | os.PathLike | None = None) -> str | None:
    """The Chromium executable: ``executable`` (a path or a name looked up on PATH) or
    :data:`EXECUTABLE` on PATH; None when it is not there or not executable."""
    name = str(executable) if executable is not None else EXECUTABLE
    if os.sep in name:
        return name if os.path.isfile(name) and os.access(name, os.X_OK) else None
    return shutil.which(name)


class Browser:
    """Headless Chromium driven through the DevTools protocol on fds 3 (commands) and 4 (replies).

    Args:
        profile: a folder for Chromium's profile (``--user-data-dir``), new and empty for a clean start.
        size: the window and viewport (width, height) [CSS px].
        executable: Chromium's path or name on PATH (default :data:`EXECUTABLE`).

    Raises:
        BrowserError: when the executable is not found.
    """

    def __init__(self, profile: Path, size: tuple[int, int] = (1280, 900), *, executable: str | os.PathLike | None = None):
        path = chromium_path(executable)
        if path is None:
            raise BrowserError(f"headless Chromium not found: {executable if executable is not None else EXECUTABLE!r} "
                               "is not an executable (Debian: apt-get install chromium)")
        to_chrome_r, self._out = os.pipe()
        self._in, from_chrome_w = os.pipe()

        def fds():  # (copies first: a pipe's own fd may be 3 or 4 already)
            a, b = os.dup(to_chrome_r), os.dup(from_chrome_w)
            os.dup2(a, 3)
            os.dup2(b, 4)

        self.proc = subprocess.Popen([path, *FLAGS, f"--user-data-dir={profile}", "--remote-debugging-pipe",
                                      f"--window-size={size[0]},{size[1]}", "about:blank"],
                                     preexec_fn=fds, close_fds=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_chrome_r)
        os.close(from_chrome_w)
        self._buf, self._id, self.events = b"", 0, []
        try:
            target = next(t for t in self.call("Target.getTargets")["targetInfos"] if t["type"] == "page")
            self.session = self.call("Target.attachToTarget", targetId=target["targetId"], flatten=True)["sessionId"]
            for domain in ("Page", "Runtime", "Network"):
                self.call(f"{domain}.enable", session=True)
            self.call("Emulation.setDeviceMetricsOverride", session=True, width=size[0], height=size[1],
                      deviceScaleFactor=1, mobile=False)
        except BaseException:
            self.close()
            raise

    def __enter__(self) -> "Browser":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _read(self, timeout: float) -> dict | None:
        end = time.monotonic() + timeout
        while b"\0" not in self._buf:
            left = end - time.monotonic()
            if left <= 0 or not select.select([self._in], [], [], left)[0]:
                return None
            chunk = os.read(self._in, 1 << 20)
            if not chunk:
                raise BrowserError("Chromium closed the DevTools pipe")
            self._buf += chunk
        msg, _, self._buf = self._buf.partition(b"\0")
        return json.loads(msg)

    def call(self, method: str, *, session: bool = False, timeout: float = 60.0, **params) -> dict:
        """Send ``method`` with ``params`` (to the page's session when ``session``) and return its
        result; events read meanwhile are kept in :attr:`events`. BrowserError on an error reply,
        TimeoutError after ``timeout`` [s]."""
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params}
        if session:
            msg["sessionId"] = self.session
        os.write(self._out, json.dumps(msg).encode() + b"\0")
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            reply = self._read(end - time.monotonic())
            if reply is None:
                break
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise BrowserError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)
        raise TimeoutError(method)

    def wait(self, event: str, timeout: float = 60.0) -> dict:
        """The first event named ``event`` (taken from :attr:`events`), waiting up to ``timeout`` [s]."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for k, e in enumerate(self.events):
                if e.get("method") == event:
                    return self.events.pop(k)
            reply = self._read(end - time.monotonic())
            if reply is not None:
                self.events.append(reply)
        raise TimeoutError(event)

    def open(self, page: Path) -> None:
        """Navigate to the file ``page`` and wait for its load event."""
        self.call("Page.navigate", session=True, url=Path(page).resolve().as_uri())
        self.wait("Page.loadEventFired")

    def js(self, expression: str):
        """The value of the JavaScript ``expression`` in the page (a promise awaited);
        BrowserError if it throws."""
        result = self.call("Runtime.evaluate", session=True, expression=expression, awaitPromise=True, returnByValue=True)
        if "exceptionDetails" in result:
            raise BrowserError(f"JavaScript error: {result['exceptionDetails']}")
        return result["result"].get("value")

    def metrics(self) -> dict[str, float]:
        """The page's ``Performance.getMetrics`` (``TaskDuration`` [s] of the renderer's main thread,
        ``ScriptDuration``, ``LayoutDuration``, ...); the Performance domain is enabled on first use."""
        if not getattr(self, "_performance", False):
            self.call("Performance.enable", session=True)
            self._performance = True
        return {m["name"]: m["value"] for m in self.call("Performance.getMetrics", session=True)["metrics"]}

    def requests(self) -> list[str]:
        """The URLs of every request the page made (``Network.requestWillBeSent``)."""
        return [e["params"]["request"]["url"] for e in self.events if e.get("method") == "Network.requestWillBeSent"]

    def errors(self) -> list[dict]:
        """The page's uncaught JavaScript exceptions (``Runtime.exceptionThrown``)."""
        return [e["params"] for e in self.events if e.get("method") == "Runtime.exceptionThrown"]

    def cpu_s(self) -> float:
        """CPU seconds (user + system) used so far by Chromium and every process below it (browser,
        renderer, GPU and utility processes), read from ``/proc`` (Linux), in clock ticks (10 ms
        each, per process); NaN where ``/proc`` is not there. Its difference over a page's load and
        drawing is what page.browser_cpu adds to each side's Python CPU."""
        tick = os.sysconf("SC_CLK_TCK")
        try:
            children: dict[int, list[int]] = {}
            times: dict[int, float] = {}
            for entry in os.listdir("/proc"):
                if not entry.isdigit():
                    continue
                try:
                    with open(f"/proc/{entry}/stat", "rb") as fh:
                        stat = fh.read().decode("ascii", "replace")
                except OSError:
                    continue
                fields = stat[stat.rindex(")") + 2:].split()
                pid, ppid = int(entry), int(fields[1])
                children.setdefault(ppid, []).append(pid)
                times[pid] = (int(fields[11]) + int(fields[12])) / tick
        except OSError:
            return float("nan")
        total, todo = 0.0, [self.proc.pid]
        while todo:
            pid = todo.pop()
            total += times.get(pid, 0.0)
            todo += children.get(pid, [])
        return total

    def close(self) -> None:
        """Close Chromium (killed if it does not exit within 20 s) and the pipes."""
        try:
            self.call("Browser.close", timeout=10)
        except (TimeoutError, BrowserError, OSError):
            pass
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        for fd in (self._out, self._in):
            try:
                os.close(fd)
            except OSError:
                pass
