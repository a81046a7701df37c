"""`formation relay`: the simulated radio (`gcs.radio.relay`) in front of any UDP MAVLink endpoint.

    formation relay --listen 127.0.0.1:14540 --target 127.0.0.1:24540 --count 3 \\
        --impair delay_ms=20,jitter_ms=10,loss=0.1 --seed 7

relays 14540..14542 to 24540..24542 with the same impairment both ways; ``--forward`` and
``--back`` override it per direction (forward: listen -> target). On exit (SIGINT, SIGTERM
or ``--duration``) it prints one JSON line of per-pair, per-direction counters. With
``--mark-on-stdin`` outages count from a ``flight`` line on stdin instead of the start (what
`formation run` sends at the flight's mission time 0).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from pathlib import Path
from types import FrameType

from gcs.errors import EXIT_USAGE
from gcs.radio.relay import Impairment, Pair, Relay, RelayError, parse_address, parse_impairment
from mavwire.scheduling import ordinary_priority, raise_priority


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--listen", help="host:port peers send to (first pair)")
    p.add_argument("--target", help="host:port the relay sends to (first pair)")
    p.add_argument("--config", help="JSON file: {seed, pairs: [{listen, target, forward, "
                   "back}]} with Impairment fields per direction (instead of the options)")
    p.add_argument("--count", type=int, default=1,
                   help="pairs: listen+i -> target+i for i < count (default 1)")
    p.add_argument("--impair", default="",
                   help="both directions, e.g. delay_ms=20,jitter_ms=10,loss=0.1,duplicate=0.01,"
                        "burst_rate=0.01,burst_length=5,bandwidth=20000,queue_ms=500,reorder=0; "
                        "outage=30:2 cuts the link from 30 s after the start for 2 s "
                        "(repeatable)")
    p.add_argument("--forward", default="", help="overrides for listen -> target")
    p.add_argument("--back", default="", help="overrides for target -> listen")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--duration", type=float, help="stop after this many wall s (default: at "
                   "SIGINT or SIGTERM)")
    p.add_argument("--mark-on-stdin", action="store_true",
                   help="outages count from a 'flight' line on stdin (none before it), not "
                        "from the relay's start")


def run(args: argparse.Namespace) -> int:
    def fail(message: str) -> int:
        print(f"formation relay: {message}", file=sys.stderr)
        return EXIT_USAGE

    quiet = getattr(args, "quiet", False)  # -q: no start-up line (the counters still come)
    if args.config:
        try:
            pairs, seed = _from_config(Path(args.config))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            return fail(f"{args.config}: {exc}")
        return _serve(pairs, seed, f"{len(pairs)} pair(s) from {args.config}", args.duration,
                      args.mark_on_stdin, quiet)
    if not (args.listen and args.target):
        return fail("--listen and --target (or --config) are required")
    try:
        listen, target = parse_address(args.listen), parse_address(args.target)
    except ValueError as exc:
        return fail(f"--listen/--target: {exc}")
    if not 1 <= args.count <= 1000 or max(listen[1], target[1]) + args.count > 65536:
        return fail(f"--count: expected 1..1000 pairs within the port range, got {args.count}")
    try:
        both = parse_impairment(args.impair)
        forward = parse_impairment(args.forward, both)
        back = parse_impairment(args.back, both)
    except ValueError as exc:
        return fail(f"impairment: {exc}")
    pairs = [
        Pair((listen[0], listen[1] + i), (target[0], target[1] + i), forward, back)
        for i in range(args.count)
    ]
    what = f"{args.count} pair(s) from {args.listen} to {args.target}"
    return _serve(pairs, args.seed, what, args.duration, args.mark_on_stdin, quiet)


def _from_config(path: Path) -> tuple[list[Pair], int]:
    data = json.loads(path.read_text())
    pairs = [
        Pair(
            parse_address(p["listen"]),
            parse_address(p["target"]),
            Impairment(**p.get("forward", {})),
            Impairment(**p.get("back", {})),
        )
        for p in data["pairs"]
    ]
    return pairs, int(data.get("seed", 0))


def _serve(pairs: list[Pair], seed: int, what: str, duration: float | None,
           mark_on_stdin: bool = False, quiet: bool = False) -> int:
    try:
        relay = Relay(pairs, seed=seed)
    except RelayError as exc:
        print(f"formation relay: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if mark_on_stdin:
        fd = sys.stdin.fileno()
        relay.await_mark()

        def on_stdin() -> None:
            data = os.read(fd, 4096)
            if b"flight" in data:
                relay.mark()
            if not data:  # the writer went away: nothing more will come
                relay.watch(fd, None)

        relay.watch(fd, on_stdin)
    stopping = False

    def on_signal(signum: int, frame: FrameType | None) -> None:
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    end = time.monotonic() + duration if duration else float("inf")
    if not quiet:
        print(f"relaying {what}", file=sys.stderr, flush=True)
    # The radio runs beside a station and simulators that ask for real-time priority: as
    # an ordinary process it would be starved by them on a loaded machine and hold every
    # datagram for as long (a whole fleet's telemetry half a second late), which no radio
    # does. It asks for the same priority and falls back as they do.
    raise_priority()
    try:
        relay.run(lambda: stopping or time.monotonic() >= end)
        relay.drain()
    finally:
        ordinary_priority()
        print(json.dumps({"relay": relay.stats()}), flush=True)
        relay.close()
    return 0
