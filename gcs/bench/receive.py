"""Benchmark: the station's reading of lockstep telemetry, per datagram, at 3-100 vehicles.

    python -m gcs.bench.receive [--sizes 3,25,100] [--runs 3] [--seconds 10]

For each size, a lockstep flight of the bench's grid mission (`gcs.bench.chain.grid_mission`,
``--seconds`` flown) gives the telemetry the vehicles sent: each vehicle's frames of a tick,
up to its SYSTEM_TIME acknowledgement, are one datagram, as the simulator sends them. They
are sent again, tick by tick, to a `Network` of that many station links over loopback UDP
(the intake and the telemetry log attached, as in a flight) and read with `Network.poll`:
recvfrom, decoding, the plausibility checks, the intake's stamps and clocks, the log's
holding. Prints the median over ``--runs`` replays of the wall time per datagram (us), with
its range. Not a test: the figures depend on the machine and what else runs on it.
"""

from __future__ import annotations

import argparse
import socket
import statistics
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from gcs.bench.chain import grid_mission
from gcs.bench.flights import formation_run, write_mission
from gcs.link.network import STATION_SYSID, Network
from gcs.record.tlog import TlogWriter, tlog_raw
from gcs.sitl.processes import free_port_range
from gcs.station.intake import Intake

SYSTEM_TIME_ID = 2
ATTITUDE_ID = 30


def vehicle_datagrams(tlog: Path) -> tuple[dict[int, list[bytes]], float]:
    """Per vehicle, its telemetry datagrams of the flight's ticks: its frames in the tlog's
    order (`gcs.record.tlog.tlog_raw`), cut after each SYSTEM_TIME, those of one tick (one
    ATTITUDE: the start's and the landing's longer grants hold several); and the mean number
    of frames a datagram."""
    pending: dict[int, list[bytes]] = defaultdict(list)
    out: dict[int, list[bytes]] = defaultdict(list)
    kept = 0
    for _, frame in tlog_raw(tlog):
        sysid = frame[5]
        if sysid == STATION_SYSID:
            continue
        pending[sysid].append(frame)
        if frame[7] == SYSTEM_TIME_ID and not frame[8] and not frame[9]:
            frames = pending.pop(sysid)
            if sum(f[7] == ATTITUDE_ID and not f[8] for f in frames) == 1:
                out[sysid].append(b"".join(frames))
                kept += len(frames)
    count = sum(len(v) for v in out.values())
    return dict(sorted(out.items())), kept / count if count else 0.0


def replay_us(datagrams: dict[int, list[bytes]]) -> float:
    """One replay: wall us per datagram of `Network.poll` reading every vehicle's datagram of
    each tick, sent just before (real sockets; the intake and a held telemetry log)."""
    sysids = list(datagrams)
    ticks = min(len(v) for v in datagrams.values())
    base = free_port_range(max(sysids) + 1)
    with tempfile.TemporaryDirectory() as tmp:
        sink = TlogWriter(Path(tmp) / "telemetry.tlog")
        net = Network({s: f"udpin:127.0.0.1:{base + s}" for s in sysids}, sink)
        Intake(net, 1.0, None, lambda line: None)
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        total = 0
        try:
            with net.log_held():
                for k in range(ticks):
                    for s in sysids:
                        sender.sendto(datagrams[s][k], ("127.0.0.1", base + s))
                    t0 = time.perf_counter_ns()
                    net.poll(0.0)
                    total += time.perf_counter_ns() - t0
                    net.log_release()
        finally:
            sender.close()
            net.close()
            sink.close()
    return total / 1e3 / (ticks * len(sysids))


def flown(n: int, seconds: float, work: Path) -> tuple[dict[int, list[bytes]], float]:
    """The telemetry datagrams of a lockstep flight of the grid of ``n`` (`vehicle_datagrams`)."""
    mission = write_mission(grid_mission(n, seconds, "lockstep"), work / f"grid{n}.yaml")
    formation_run(mission, work / f"grid{n}")
    return vehicle_datagrams(work / f"grid{n}" / "telemetry.tlog")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="3,25,100", help="vehicle counts (default 3,25,100)")
    parser.add_argument("--runs", type=int, default=3, help="replays per size (default 3)")
    parser.add_argument("--seconds", type=float, default=10.0,
                        help="flown s of each lockstep flight (default 10)")
    args = parser.parse_args(argv)
    try:
        sizes = [int(s) for s in args.sizes.split(",")]
        if any(not 2 <= n <= 200 for n in sizes) or args.runs < 1 or args.seconds < 2:
            raise ValueError
    except ValueError:
        parser.exit(2, "python -m gcs.bench.receive: expected --sizes of counts 2..200, "
                       "--runs >= 1 and --seconds >= 2\n")
    print("| vehicles | datagrams a replay | frames a datagram | us a datagram (median) | range |")
    print("| ---: | ---: | ---: | ---: | ---: |")
    with tempfile.TemporaryDirectory(prefix="formation-bench-receive-") as tmp:
        for n in sizes:
            datagrams, frames = flown(n, args.seconds, Path(tmp))
            runs = [replay_us(datagrams) for _ in range(args.runs)]
            count = sum(len(v) for v in datagrams.values())
            print(f"| {n} | {count} | {frames:.1f} | {statistics.median(runs):.1f} | "
                  f"{min(runs):.1f}-{max(runs):.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
