"""Benchmark: what the live view costs the station, for N agents.

    python -m gcs.bench.live [--sizes 3 25 100 200] [--runs 5] [--ticks 500]

Prints, per size, medians over runs:
- publish: the station's hook (`LivePublisher.publish`) per tick, ns of thread CPU time;
- encode: the sampler thread's work per displayed frame (`SnapshotEncoder.rows` + `encode`), us
  of CPU, and the frame's size in bytes (at 15 Hz: that times 15 per second on the wire);
- tick without / with: the station's fleet tick (placement, control, mapping, record, as
  `gcs.bench.fleet` runs it) back to back, as lockstep runs it, wall time median and p99, us,
  without a live view, and with a live server publishing every tick to one page that reads
  the stream (another process, as a browser is): the cost of sharing the interpreter
  with the server's threads.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

import numpy as np

from gcs.bench.fleet import Case
from gcs.view.live import LivePublisher, LiveServer
from gcs.view.live_scene import SnapshotEncoder


def _scene(agents: list[int]) -> dict[str, object]:
    return {"name": "bench", "mode": "live", "agents": agents, "leader": agents[0],
            "edges": [], "rate_hz": 50.0, "duration": 1.0, "m": {"dt": 0.1, "xyz": []},
            "starts": [], "expect": None}


def publish_ns(case: Case, ticks: int) -> float:
    pub = LivePublisher()
    samples = case.total_after()
    times = []
    for k in range(ticks):
        c0 = time.thread_time_ns()
        pub.publish(0.02 * k, samples, (0.1, 2.0, 1.0), 0, 0)
        times.append(time.thread_time_ns() - c0)
    return statistics.median(times)


def encode_us(case: Case, ticks: int) -> tuple[float, int]:
    samples = case.total_after()
    enc = SnapshotEncoder(sorted(case.order))
    times, size = [], 0
    for k in range(max(20, ticks // 10)):
        c0 = time.thread_time()
        text = enc.encode(0.02 * k, enc.rows(samples), 1.0, (0.1, 2.0, 1.0), 0, 0)
        times.append(time.thread_time() - c0)
        size = len(text)
    return 1e6 * statistics.median(times), size


_PAGE = """
import http.client, sys
conn = http.client.HTTPConnection("127.0.0.1", int(sys.argv[1]), timeout=10)
conn.request("GET", "/stream")
resp, frames = conn.getresponse(), 0
for line in resp:
    frames += line.startswith(b"event: frame")
print(frames)
"""


def _page(url: str) -> subprocess.Popen[str]:
    """A page in another process (as a browser is): reads the event stream as it comes and
    prints the frames it got when the stream ends."""
    port = url.rstrip("/").rsplit(":", 1)[1]
    return subprocess.Popen([sys.executable, "-c", _PAGE, port], stdout=subprocess.PIPE,
                            text=True)


def ticks_us(case: Case, ticks: int, live: bool) -> tuple[float, float, int]:
    """Back-to-back fleet ticks: (median, p99) wall us, frames a reading page got."""
    server = LiveServer(_scene(sorted(case.order))).start() if live else None
    page = None
    if server is not None:
        page = _page(server.url)
        while server.hub.clients == 0 and page.poll() is None:
            time.sleep(0.01)
    pub = server.publisher if server is not None else None
    times = []
    for k in range(ticks):
        w0 = time.perf_counter()
        samples = case.total_after()
        case.record(1, samples)
        if pub is not None:
            pub.publish(0.02 * k, samples, None, 0, 0)
        times.append(time.perf_counter() - w0)
    got = 0
    if server is not None and page is not None:
        server.close(linger=2.0)
        got = int(page.communicate(timeout=10)[0] or 0)
    times.sort()
    return 1e6 * statistics.median(times), 1e6 * times[int(0.99 * (len(times) - 1))], got


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[3, 25, 100, 200])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--ticks", type=int, default=500)
    args = parser.parse_args(argv)
    print(f"medians of {args.runs} runs x {args.ticks} ticks; tick: fleet pass + record, "
          "back to back")
    print("| N | publish ns CPU | encode us CPU | frame bytes | tick without live us (p99) "
          "| tick with live + page us (p99) | frames the page got per run |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for n in args.sizes:
        case = Case("centred", n)
        case.total_after()
        pub = statistics.median(publish_ns(case, args.ticks) for _ in range(args.runs))
        enc = [encode_us(case, args.ticks) for _ in range(args.runs)]
        plain, live = [], []
        for _ in range(args.runs):  # interleaved: the machine's load falls on both alike
            plain.append(ticks_us(case, args.ticks, False))
            live.append(ticks_us(case, args.ticks, True))
        case.close()
        med = [float(np.median([r[i] for r in rows])) for rows in (plain, live) for i in (0, 1)]
        frames = statistics.median(r[2] for r in live)
        print(f"| {n} | {pub:,.0f} | {statistics.median(e[0] for e in enc):,.0f} | "
              f"{enc[0][1]:,} | {med[0]:,.0f} ({med[1]:,.0f}) | {med[2]:,.0f} ({med[3]:,.0f}) "
              f"| {frames:.0f} |")


if __name__ == "__main__":
    main()
