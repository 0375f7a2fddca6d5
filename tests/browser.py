"""Load a local HTML file in headless Chromium and report what the page did, through the
Chrome DevTools Protocol over a minimal standard-library websocket client (no dependency).

:func:`load_in_chromium` returns the console errors (console.error/assert, uncaught
exceptions, browser log entries of level error such as a failed resource load) and every
URL the page requested.  Tests skip when ``/usr/bin/chromium`` is absent; on Debian:
``apt-get install -y chromium``.
"""
from __future__ import annotations

import base64
import json
import os
import select
import socket
import struct
import subprocess
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlparse

CHROMIUM = Path("/usr/bin/chromium")
INSTALL_HINT = "apt-get update && apt-get install -y chromium"


class WebSocket:
    """Just enough of RFC 6455 for a DevTools connection on localhost: text frames out
    (masked, as a client must), text / continuation / ping / close frames in."""

    def __init__(self, url: str, timeout: float = 30.0):
        u = urlparse(url)
        self.sock = socket.create_connection((u.hostname, u.port), timeout=timeout)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET {u.path} HTTP/1.1\r\nHost: {u.hostname}:{u.port}\r\nUpgrade: websocket\r\n"
                           f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n").encode())
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(4096)
            if not chunk:
                raise ConnectionError("websocket handshake: connection closed")
            head += chunk
        head, self.buf = head.split(b"\r\n\r\n", 1)
        if b" 101 " not in head.split(b"\r\n", 1)[0]:
            raise ConnectionError(f"websocket handshake refused: {head[:200]!r}")

    def _read(self, n: int) -> bytes:
        while len(self.buf) < n:
            chunk = self.sock.recv(max(65536, n - len(self.buf)))
            if not chunk:
                raise ConnectionError("websocket closed")
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def _send_frame(self, opcode: int, payload: bytes) -> None:
        n = len(payload)
        head = bytes([0x80 | opcode])
        if n < 126:
            head += bytes([0x80 | n])
        elif n < 65536:
            head += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            head += bytes([0x80 | 127]) + struct.pack(">Q", n)
        mask = os.urandom(4)
        m = int.from_bytes((mask * (n // 4 + 1))[:n], "big") if n else 0
        body = (int.from_bytes(payload, "big") ^ m).to_bytes(n, "big") if n else b""
        self.sock.sendall(head + mask + body)

    def send(self, text: str) -> None:
        self._send_frame(0x1, text.encode())

    def poll(self, wait: float) -> bool:
        """Whether a message has started arriving within ``wait`` seconds (then :meth:`recv`
        reads it whole, blocking up to the socket timeout: a frame is never cut in two)."""
        return bool(self.buf) or bool(select.select([self.sock], [], [], wait)[0])

    def recv(self) -> str:
        parts = []
        while True:
            b0, b1 = self._read(2)
            n = b1 & 0x7F
            if n == 126:
                n = struct.unpack(">H", self._read(2))[0]
            elif n == 127:
                n = struct.unpack(">Q", self._read(8))[0]
            payload = self._read(n)                     # server frames are not masked
            opcode = b0 & 0x0F
            if opcode == 0x9:
                self._send_frame(0xA, payload)
                continue
            if opcode == 0x8:
                raise ConnectionError("websocket closed by the browser")
            if opcode in (0x1, 0x0):
                parts.append(payload)
                if b0 & 0x80:
                    return b"".join(parts).decode()

    def close(self) -> None:
        try:
            self._send_frame(0x8, b"")
        finally:
            self.sock.close()


@dataclass
class PageLoad:
    """What the page did while loading: ``console_errors`` (text of each), ``requests``
    (every URL the page asked for, its own included) and whether the load event fired."""

    loaded: bool
    console_errors: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)
    events: list[str] = field(default_factory=list)      # every DevTools event method, in order


def load_in_chromium(path: Path, user_data_dir: Path, timeout: float = 60.0, settle: float = 1.0,
                     attempts: int = 3) -> PageLoad:
    """Open ``path`` (a local file) in headless Chromium (background networking, sync and
    component updates off) and collect console errors and requests until the load event
    plus ``settle`` seconds.  A browser that never reports the load event (a start-up stall
    on a busy machine) is replaced by a fresh one, up to ``attempts`` times."""
    for i in range(attempts):
        got = _load_once(path, user_data_dir / f"profile-{i}", timeout, settle)
        if got.loaded:
            return got
    return got


def _load_once(path: Path, user_data_dir: Path, timeout: float, settle: float) -> PageLoad:
    user_data_dir.mkdir(parents=True, exist_ok=True)
    proc = subprocess.Popen(
        [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-extensions",
         "--disable-dev-shm-usage",
         f"--user-data-dir={user_data_dir}", "--remote-debugging-port=0", "about:blank"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ws = None
    try:                                       # (--disable-dev-shm-usage: a small /dev/shm in containers)
        port_file = user_data_dir / "DevToolsActivePort"
        t_end = time.monotonic() + timeout
        while not (port_file.is_file() and port_file.read_text().strip()):
            if time.monotonic() > t_end or proc.poll() is not None:
                raise RuntimeError("chromium did not open its DevTools port")
            time.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        while True:
            targets = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10).read())
            pages = [t for t in targets if t.get("type") == "page"]
            if pages or time.monotonic() > t_end:
                break
            time.sleep(0.1)
        ws = WebSocket(pages[0]["webSocketDebuggerUrl"], timeout=timeout)
        ids = iter(range(1, 1 << 30))
        for method in ("Runtime.enable", "Log.enable", "Network.enable", "Page.enable"):
            ws.send(json.dumps({"id": next(ids), "method": method}))
        ws.send(json.dumps({"id": next(ids), "method": "Page.navigate", "params": {"url": path.resolve().as_uri()}}))
        out = PageLoad(loaded=False)
        t_stop = time.monotonic() + timeout
        while time.monotonic() < t_stop:
            if not ws.poll(0.5):
                continue
            msg = json.loads(ws.recv())
            m, p = msg.get("method"), msg.get("params", {})
            out.events.append(m or f"response {msg.get('id')}{' error' if 'error' in msg else ''}")
            if m == "Network.requestWillBeSent":
                out.requests.append(p["request"]["url"])
            elif m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                out.console_errors.append(" ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", [])))
            elif m == "Runtime.exceptionThrown":
                out.console_errors.append(p.get("exceptionDetails", {}).get("text", "exception"))
            elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                e = p["entry"]
                out.console_errors.append(f"{e.get('text', '')} {e.get('url', '')}".strip())
            elif m == "Inspector.targetCrashed":
                break                                        # the renderer died: let the caller retry
            elif m == "Page.loadEventFired" and not out.loaded:
                out.loaded = True
                t_stop = min(t_stop, time.monotonic() + settle)
        return out
    finally:
        if ws is not None:
            ws.close()
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
