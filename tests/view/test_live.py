"""The live view's server without a browser: the stream carries the station's samples as
frames (to the page's 0.1 mm), only the latest snapshot is ever held, a page that never reads
holds nothing up, and the options fail in one line."""

from __future__ import annotations

import http.client
import json
import socket
import time
from typing import Any

import numpy as np
import pytest

from gcs.record.samples import AGENT_COLUMNS, SampleTable
from gcs.view.live import LiveServer
from tests.helpers.flight import MISSIONS, formation

AGENTS = [1, 2, 3, 4]


def _scene() -> dict[str, Any]:
    return {"name": "t", "mode": "live", "agents": AGENTS, "leader": 1, "edges": [[1, 2]],
            "rate_hz": 50.0, "duration": 10.0, "m": {"dt": 0.1, "xyz": [0.0, 0.0, 1.0]},
            "starts": [], "expect": None}


def _table(rng: np.random.Generator) -> SampleTable:
    order = [3, 1, 4, 2]  # graph order, not the scene's: the frame must put them right
    return SampleTable(order, rng.normal(0.0, 3.0, (len(order), len(AGENT_COLUMNS))))


def _events(resp: http.client.HTTPResponse, until: str, timeout: float = 10.0
            ) -> list[tuple[str, Any]]:
    """SSE events (name, parsed data) read until one named ``until``."""
    out: list[tuple[str, Any]] = []
    name, deadline = "", time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = resp.readline().decode().rstrip("\n")
        if line.startswith("event: "):
            name = line[7:]
        elif line.startswith("data: "):
            out.append((name, json.loads(line[6:])))
            if name == until:
                return out
    raise AssertionError(f"no {until} event in {timeout} s: {out}")


def test_the_stream_carries_the_latest_samples_in_scene_order() -> None:
    server = LiveServer(_scene(), display_hz=50.0).start()
    rng = np.random.default_rng(1)
    try:
        port = int(server.url.rstrip("/").rsplit(":", 1)[1])
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
        conn.request("GET", "/scene.json")
        assert json.loads(conn.getresponse().read())["agents"] == AGENTS
        conn.request("GET", "/nothing")
        resp = conn.getresponse()
        assert resp.status == 404
        resp.read()
        conn.request("GET", "/stream")
        resp = conn.getresponse()
        assert resp.getheader("Content-Type") == "text/event-stream"
        assert [e[0] for e in _events(resp, "status")] == ["history", "status"]
        table = _table(rng)
        server.publisher.publish(1.25, table, (0.5, 3.0, 1.5), 2, 1)
        frame = next(d for n, d in _events(resp, "frame") if n == "frame")
        assert frame["t"] == 1.25 and frame["tm"] == [0.5, 3.0, 1.5]
        assert (frame["late"], frame["missed"]) == (2, 1)
        for k, agent in enumerate(AGENTS):
            row = table[agent]
            np.testing.assert_allclose(frame["p"][3 * k:3 * k + 3], row.position, atol=5e-5)
            np.testing.assert_allclose(frame["ref"][3 * k:3 * k + 3], row.reference, atol=5e-5)
            assert frame["e"][k] == pytest.approx(1000 * np.linalg.norm(row.error), abs=1e-3)
        server.status("finished", "mission flown as planned")
        server.close()
        names = [n for n, _ in _events(resp, "end")]
        assert names[-2:] == ["status", "end"]
    finally:
        server.close(linger=0.0)


def test_only_the_latest_snapshot_is_held_whatever_the_pages_do() -> None:
    server = LiveServer(_scene(), display_hz=100.0, history_s=0.5).start()
    rng = np.random.default_rng(2)
    port = int(server.url.rstrip("/").rsplit(":", 1)[1])
    stalled = socket.create_connection(("127.0.0.1", port))
    stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 2048)
    stalled.sendall(b"GET /stream HTTP/1.1\r\nHost: x\r\n\r\n")
    try:
        tables = [_table(rng) for _ in range(50)]
        deadline = time.monotonic() + 3.0
        k = 0
        while time.monotonic() < deadline:  # far faster than the display rate
            server.publisher.publish(0.02 * k, tables[k % 50])
            k += 1
        assert server.publisher.latest is not None
        assert server.publisher.latest[1] is tables[(k - 1) % 50]
        # snapshots kept for late pages: bounded by the history, not by the ticks published
        assert len(server.hub.snapshots) == server.hub.snapshots.maxlen < k
        assert server.hub.snapshot_seq < 0.2 * k  # the sampler took the latest, at its own rate
    finally:
        stalled.close()
        server.close(linger=0.0)


def test_a_live_port_in_use_is_one_line_and_exit_2(tmp_path: Any) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        proc = formation("run", str(MISSIONS / "paper_lemniscate.yaml"), "--live",
                         "--port", str(port), "--out", str(tmp_path / "run"))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and f"--port {port}" in lines[0], proc.stderr
    assert not (tmp_path / "run").exists()


def test_every_file_of_the_page_ships_as_package_data() -> None:
    import fnmatch
    import tomllib

    from tests.helpers.flight import ROOT

    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    patterns = config["tool"]["setuptools"]["package-data"]["gcs.view"]
    files = sorted(p.relative_to(ROOT / "gcs" / "view").as_posix()
                   for p in (ROOT / "gcs" / "view" / "live_page").iterdir())
    assert {"live_page/index.html", "live_page/app.js", "live_page/style.css"} <= set(files)
    for name in files:
        assert any(fnmatch.fnmatch(name, pattern) for pattern in patterns), name
