"""The live view: a page on loopback that shows the formation as it flies, or a record.

The station's side is :class:`LivePublisher`: once per tick the station hands it the tick's
samples, and it keeps that one snapshot (a reference, overwritten each tick: no copy, no
queue, nothing that can grow or block). Everything else runs in the server's threads:

- a sampler thread reads the latest snapshot at the display rate (15 Hz by default, whatever
  the control rate), encodes it as a compact snapshot (:mod:`gcs.view.live_scene`), keeps the last
  ``history_s`` of snapshots for pages that connect late, and follows the run's events.log;
- the standard library's ``ThreadingHTTPServer`` serves the page (static files shipped in
  ``gcs/view/live_page/``), the scene (``/scene.json``) and, live, a Server-Sent Events stream
  (``/stream``: ``history``, ``frame``, ``log``, ``status`` and ``end`` events); in a replay
  (``formation view``) the record as one document (``/record.json``) instead.

A page that reads slowly only ever gets the newest snapshot when it catches up (snapshots are
dropped, never queued), and a page that stops reading blocks only its own handler thread,
up to a socket timeout. In lockstep the flight never waits for the page.
"""

from __future__ import annotations

import json
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path
from typing import Any

from gcs.record.samples import AgentSample
from gcs.view.live_scene import SnapshotEncoder

__all__ = ["LivePublisher", "LiveServer"]

DISPLAY_HZ = 15.0
HISTORY_S = 30.0  # wall s of snapshots kept for a page that connects during the flight
PAGE_FILES = {"/": ("index.html", "text/html; charset=utf-8"),
              "/app.js": ("app.js", "text/javascript; charset=utf-8"),
              "/style.css": ("style.css", "text/css; charset=utf-8")}
_KEEPALIVE_S = 2.0
_SOCKET_TIMEOUT_S = 5.0


Snapshot = tuple[float, Mapping[int, AgentSample], tuple[float, float, float] | None,
                 int, int, float]
"""(mission time s, samples, tick timing ms or None, late ticks, missed ticks, monotonic s)."""


class LivePublisher:
    """The station's end: the latest tick only (module docstring)."""

    def __init__(self) -> None:
        self.latest: Snapshot | None = None

    def publish(self, t: float, samples: Mapping[int, AgentSample],
                timing: tuple[float, float, float] | None = None, late: int = 0,
                missed: int = 0) -> None:
        """The tick at mission time t, s: its samples (not copied: the station makes new
        ones every tick), its (lateness, telemetry age, compute) in ms (None in lockstep)
        and the late and missed ticks so far."""
        self.latest = (t, samples, timing, late, missed, time.monotonic())


class _Hub:
    """Frames, event lines and the status, shared by the sampler and the page streams."""

    def __init__(self, history: int) -> None:
        self.cond = threading.Condition()
        self.snapshots: deque[tuple[int, str]] = deque(maxlen=history)
        self.logs: deque[tuple[int, str]] = deque(maxlen=1000)
        self.snapshot_seq = self.log_seq = self.status_seq = 0
        self.status = json.dumps({"phase": "starting"})
        self.closed = False
        self.clients = 0

    def push_snapshot(self, text: str) -> None:
        with self.cond:
            self.snapshot_seq += 1
            self.snapshots.append((self.snapshot_seq, text))
            self.cond.notify_all()

    def push_log(self, t: float, text: str) -> None:
        with self.cond:
            self.log_seq += 1
            self.logs.append((self.log_seq, json.dumps({"t": t, "text": text})))
            self.cond.notify_all()

    def set_status(self, status: dict[str, Any]) -> None:
        with self.cond:
            self.status_seq += 1
            self.status = json.dumps(status)
            self.cond.notify_all()

    def close(self) -> None:
        with self.cond:
            self.closed = True
            self.cond.notify_all()

    def news(self, snapshot_seq: int, log_seq: int, status_seq: int
             ) -> tuple[tuple[int, str] | None, list[tuple[int, str]], str | None, int, bool]:
        """What a page that has had everything up to these sequence numbers lacks, waiting
        up to the keep-alive period for something: the newest snapshot only (a page that is
        behind skips the others), the new event lines, the status if it changed, the
        status's sequence number and whether the stream is closing."""
        with self.cond:
            self.cond.wait_for(lambda: self.closed or self.snapshot_seq > snapshot_seq
                               or self.log_seq > log_seq or self.status_seq > status_seq,
                               _KEEPALIVE_S)
            fresh = self.snapshots and self.snapshot_seq > snapshot_seq
            snapshot = self.snapshots[-1] if fresh else None
            logs = [x for x in self.logs if x[0] > log_seq]
            status = self.status if self.status_seq > status_seq else None
            return snapshot, logs, status, self.status_seq, self.closed


def _sse(event: str, data: str) -> bytes:
    return f"event: {event}\ndata: {data}\n\n".encode()


class _Handler(BaseHTTPRequestHandler):
    server: _HTTPServer
    timeout = _SOCKET_TIMEOUT_S  # a page that stops reading holds only this thread

    def log_message(self, format: str, *args: Any) -> None:
        pass  # the flight's terminal is not the server's log

    def _send(self, body: bytes, content_type: str, status: int = 200) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def do_GET(self) -> None:
        path = self.path.split("?", 1)[0]
        live = self.server.live
        try:
            if path in PAGE_FILES:
                name, kind = PAGE_FILES[path]
                self._send(resources.files("gcs.view").joinpath("live_page", name).read_bytes(),
                kind)
            elif path == "/scene.json":
                self._send(live.scene_json, "application/json")
            elif path == "/record.json" and live.record is not None:
                self._send(live.record(), "application/json")
            elif path == "/stream" and live.record is None:
                self._stream(live.hub)
            else:
                self._send(b"not found\n", "text/plain", 404)
        except (BrokenPipeError, ConnectionResetError, TimeoutError):
            return

    def _stream(self, hub: _Hub) -> None:
        self.send_response(200)
        self.send_header("Content-Type", "text/event-stream")
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        with hub.cond:
            hub.clients += 1
            snapshots, logs = list(hub.snapshots), list(hub.logs)
            status, sent_s = hub.status, hub.status_seq
        try:
            sent_f = snapshots[-1][0] if snapshots else 0
            sent_l = logs[-1][0] if logs else 0
            self.wfile.write(_sse("history", "[" + ",".join(f for _, f in snapshots) + "]"))
            for _, line in logs:
                self.wfile.write(_sse("log", line))
            self.wfile.write(_sse("status", status))
            self.wfile.flush()
            while True:
                snapshot, new_logs, changed, sent_s, closed = hub.news(sent_f, sent_l, sent_s)
                out = [_sse("log", line) for _, line in new_logs]
                if snapshot is not None:
                    sent_f = snapshot[0]
                    out.append(_sse("frame", snapshot[1]))
                if new_logs:
                    sent_l = new_logs[-1][0]
                if changed is not None:
                    out.append(_sse("status", changed))
                if closed:
                    out.append(_sse("end", "{}"))
                self.wfile.write(b"".join(out) or b": keep-alive\n\n")
                self.wfile.flush()
                if closed:
                    return
        finally:
            with hub.cond:
                hub.clients -= 1
                hub.cond.notify_all()


class _HTTPServer(ThreadingHTTPServer):
    daemon_threads = True
    live: LiveServer


class LiveServer:
    """The page's server on 127.0.0.1 (port 0: any free one). Live when ``record`` is None
    (publish through :attr:`publisher`), else a replay serving ``record()`` (JSON bytes);
    ``history_s``: wall s of snapshots kept for pages that connect late. Raises OSError when
    the port cannot be bound."""

    def __init__(self, scene: dict[str, Any], port: int = 0, display_hz: float = DISPLAY_HZ,
                 events_path: Path | None = None,
                 record: Callable[[], bytes] | None = None, history_s: float = HISTORY_S
                 ) -> None:
        self.scene_json = json.dumps(scene).encode()
        self.publisher = LivePublisher()
        self.record = record
        self.period = 1.0 / display_hz
        self.hub = _Hub(max(1, round(history_s * display_hz)))
        self.events_path = events_path
        self.encoder = SnapshotEncoder(scene["agents"])
        self._stop = threading.Event()
        self._httpd = _HTTPServer(("127.0.0.1", port), _Handler)
        self._httpd.live = self
        self._threads: list[threading.Thread] = []

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self._httpd.server_address[1]}/"

    def start(self) -> LiveServer:
        self._threads = [threading.Thread(target=self._httpd.serve_forever, args=(0.2,),
                                          name="live-http", daemon=True)]
        if self.record is None:
            self._threads.append(threading.Thread(target=self._sample, name="live-sampler",
                                                  daemon=True))
        for thread in self._threads:
            thread.start()
        return self

    def status(self, phase: str, reason: str | None = None, **extra: Any) -> None:
        """What the page shows as the run's state (starting, flying, finished, failsafe...)."""
        self.hub.set_status({"phase": phase, "reason": reason, **extra})

    def _sample(self) -> None:
        """The sampler thread: the latest snapshot as a snapshot, at the display rate."""
        last: Snapshot | None = None
        events = _EventTail(self.events_path)
        while True:
            stopping = self._stop.wait(self.period)
            for t, text in events.read():
                self.hub.push_log(t, text)
            snap = self.publisher.latest
            if snap is not None and snap is not last:
                if last is None and not stopping:  # (stopping: the final status is set)
                    self.status("flying")
                last = snap
                t, samples, timing, late, missed, wall = snap
                rows = self.encoder.rows(samples)
                self.hub.push_snapshot(self.encoder.encode(t, rows, wall, timing, late, missed))
            if stopping:  # the last tick and events are sent before the stream ends
                return

    def close(self, linger: float = 1.0) -> None:
        """Send what is left and the end of the stream (pages keep drawing the last state),
        wait up to ``linger`` s for the pages to take it, and stop."""
        self._stop.set()
        for thread in self._threads[1:]:
            thread.join(2.0)
        self.hub.close()
        with self.hub.cond:
            self.hub.cond.wait_for(lambda: self.hub.clients == 0, linger)
        self._httpd.shutdown()
        self._httpd.server_close()


class _EventTail:
    """New complete lines of a run's events.log (``<t>\\t<text>``) since the last read."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self._offset = 0

    def read(self) -> list[tuple[float, str]]:
        if self.path is None or not self.path.is_file():
            return []
        with open(self.path, "rb") as f:
            f.seek(self._offset)
            data = f.read()
        end = data.rfind(b"\n") + 1
        self._offset += end
        out = []
        for line in data[:end].decode("utf-8", "replace").splitlines():
            stamp, _, text = line.partition("\t")
            try:
                out.append((float(stamp), text))
            except ValueError:
                continue
        return out
