"""A lockstep flight with the live view on, watched by a page that never reads and, where
Chromium is installed, by a browser: what the page showed during and after the flight. One
flight for the live page's and the animation's tests (the `live_run` fixture of conftest)."""

from __future__ import annotations

import queue
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

from tests.helpers.browser import CHROMIUM, Browser
from tests.helpers.flight import MISSIONS, ROOT

DURATION = "30"  # mission s: 3-8 s of lockstep flight on the shared machine
ARTIFACTS = ROOT / "artifacts"  # screenshots kept after the tests (ignored by git)
STATE = "window.formationState"  # what the page drew last (gcs/view/live_page/app.js)


def start_formation(*args: str) -> tuple[subprocess.Popen[str], str, queue.Queue[str]]:
    """A `formation` command in the background and the URL it prints (its stderr lines
    keep being collected)."""
    proc = subprocess.Popen([sys.executable, "-m", "gcs.cli", *args], cwd=ROOT, text=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    lines: queue.Queue[str] = queue.Queue()

    def read() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            lines.put(line)

    threading.Thread(target=read, daemon=True).start()
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            line = lines.get(timeout=1.0)
        except queue.Empty:
            assert proc.poll() is None, "the command ended before printing its URL"
            continue
        if "http://127.0.0.1:" in line:
            return proc, "http://" + line.split("http://", 1)[1].split()[0], lines
    proc.kill()
    raise AssertionError("no URL printed in 60 s")


def stalled_page(url: str) -> socket.socket:
    """A page that asks for the stream and never reads it (small receive buffer)."""
    host, port = url.split("//", 1)[1].rstrip("/").split(":")
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 2048)
    sock.connect((host, int(port)))
    sock.sendall(b"GET /stream HTTP/1.1\r\nHost: x\r\n\r\n")
    return sock


def fly_watched(tmp: Path) -> dict[str, Any]:
    """The paper's mission for DURATION s in lockstep with --live (see the module
    docstring); returns the run folder and what the pages saw."""
    run_dir = tmp / "run"
    proc, url, _ = start_formation("run", str(MISSIONS / "paper_lemniscate.yaml"),
                                   "--duration", DURATION, "--no-figures", "--quiet", "--live",
                                   "--out", str(run_dir))
    stalled = stalled_page(url)
    seen: dict[str, Any] = {"run_dir": run_dir, "url": url}
    browser = Browser(CHROMIUM, tmp / "profile") if CHROMIUM else None
    try:
        if browser is not None:
            page = browser.open(url)
            seen["mid"] = browser.wait_for(
                page, f"{STATE} && {STATE}.phase === 'flying' && {STATE}.t > 2 && {STATE}", 60)
            ARTIFACTS.mkdir(exist_ok=True)
            seen["screenshot"] = browser.screenshot(page, ARTIFACTS / "live_view.png")
        assert proc.wait(120) in (0, 1), "the flight did not end in time"
        seen["exit"] = proc.returncode
        if browser is not None:
            seen["end"] = browser.wait_for(
                page, f"{STATE} && {STATE}.phase === 'finished' && {STATE}", 10)
            seen["events"] = browser.evaluate(page, "document.getElementById('events')"
                                              ".innerText")
        stalled.setblocking(False)
        seen["stalled_pending"] = len(stalled.recv(1 << 16))
    finally:
        stalled.close()
        if browser is not None:
            browser.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    return seen
