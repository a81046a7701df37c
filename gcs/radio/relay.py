"""A simulated radio: a UDP relay that loses, delays, duplicates and reorders datagrams.

It sits in front of any UDP MAVLink endpoint (vehicle_sim, PX4 SITL, a ground station) as a
transparent proxy. For each pair, datagrams that arrive on the *listen* address from a peer
are sent on to the *target* address from a socket of the relay's own ("forward"), and what
the target answers to that socket goes back to the last peer seen ("back"). A vehicle that
sends its telemetry to 14540 reaches a station listening on 24540 through
``formation relay --listen 127.0.0.1:14540 --target 127.0.0.1:24540``; the station's
replies come back the same way.

Each direction of each pair has its own `Impairment` and its own random stream, seeded from
the relay's seed, the pair's index and the direction, so the same seed and the same sequence
of datagrams give the same drops, duplicates and delays. Impairments, in the order a datagram
meets them:

1. loss: independent, with probability ``loss``; and in bursts (Gilbert-Elliott with a
   lossless good state and a lossy bad state: ``burst_rate`` is the probability per datagram
   of entering a burst, ``burst_length`` the mean number of datagrams a burst lasts);
2. bandwidth: the link serialises ``bandwidth`` bytes per second; a datagram waits for the
   ones before it, and is dropped when it would wait longer than ``queue_s``;
3. delay: a fixed ``delay_s`` plus uniform jitter in [-``jitter_s``, +``jitter_s``] (never
   below zero). With ``reorder`` (the default) each datagram keeps its own draw, so jitter
   reorders; without it, a datagram never leaves before the one ahead of it, as on a serial
   radio;
4. duplication: with probability ``duplicate`` a second copy follows, with its own delay.

Before all of these, scheduled outages: ``outages`` lists (start, duration) windows in seconds
from the relay's start, or from its *mark* (`Relay.mark`: a ``flight`` line on the relay's
stdin, which `formation run` and `formation gcs` send at the flight's mission time 0, so that
a mission's outage falls at its own time however long the start-up took; before the mark no
outage applies); a datagram arriving inside one is lost (counted ``lost_in_outage``) without a
draw from the random stream, so an outage changes no other datagram's fate.

Nothing here parses MAVLink: the relay is transport only.
"""

from __future__ import annotations

import heapq
import math
import random
import select
import socket
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, fields
from typing import Any

Address = tuple[str, int]
MAX_DATAGRAM = 65535


@dataclass(frozen=True)
class Impairment:
    """What one direction of a link does to datagrams (times in s, bandwidth in bytes/s)."""

    loss: float = 0.0
    """Probability that a datagram is lost, independently of the others."""
    burst_rate: float = 0.0
    """Probability per datagram that a loss burst starts."""
    burst_length: float = 1.0
    """Mean number of datagrams lost in one burst (geometric)."""
    delay_s: float = 0.0
    """Fixed one-way delay, s."""
    jitter_s: float = 0.0
    """Half-width of the uniform jitter added to the delay, s."""
    duplicate: float = 0.0
    """Probability that a datagram is delivered twice."""
    bandwidth: float = 0.0
    """Link capacity, bytes/s; 0 is unlimited."""
    queue_s: float = 1.0
    """Longest wait for the bandwidth before a datagram is dropped, s."""
    reorder: bool = True
    """Whether jitter may deliver a datagram before an earlier one."""
    outages: tuple[tuple[float, float], ...] = ()
    """Total outages: (start, duration) windows, s from the relay's start."""

    def __post_init__(self) -> None:
        # JSON gives lists: keep the frozen value hashable and comparable
        windows = tuple((float(a), float(d)) for a, d in self.outages)
        for start, duration in windows:
            if not (math.isfinite(start) and start >= 0.0 and math.isfinite(duration)
                    and duration > 0.0):
                raise ValueError(f"outage ({start:g}, {duration:g}): expected a start >= 0 s "
                                 "and a duration > 0 s")
        object.__setattr__(self, "outages", windows)
        for name in ("loss", "burst_rate", "duplicate"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name}: expected a probability in 0..1, got {value:g}")
        for name in ("delay_s", "jitter_s", "bandwidth", "queue_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name}: expected a finite number >= 0, got {value:g}")
        if not self.burst_length >= 1.0:
            raise ValueError(f"burst_length: expected >= 1 datagram, got {self.burst_length:g}")

    @property
    def ideal(self) -> bool:
        return self == Impairment(reorder=self.reorder)

    def in_outage(self, t: float) -> bool:
        """Whether ``t`` s after the relay's start falls in an outage."""
        return any(start <= t < start + duration for start, duration in self.outages)


@dataclass
class DirectionStats:
    """Counters of one direction of one pair."""

    received: int = 0
    delivered: int = 0
    lost: int = 0
    lost_in_bursts: int = 0
    lost_in_outage: int = 0
    dropped_queue: int = 0
    duplicated: int = 0
    bytes_delivered: int = 0

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


class Direction:
    """One direction of a pair: decides, per datagram, whether and when it leaves."""

    def __init__(self, impairment: Impairment, rng: random.Random, start: float = 0.0) -> None:
        self.imp = impairment
        self.rng = rng
        self.start = start
        """Monotonic s the outages count from (the relay's start)."""
        self.stats = DirectionStats()
        self._in_burst = False
        self._link_free_at = 0.0  # when the serialised link finishes what it already took
        self._last_release = 0.0  # latest release time given (for reorder=False)

    def schedule(self, size: int, now: float) -> list[float]:
        """Release times (monotonic s) for a datagram of ``size`` bytes arriving at ``now``;
        empty when it is lost. Draws from the random stream in a fixed order per datagram
        (burst, loss, jitter, duplicate), so a seed fixes the outcome of each datagram."""
        imp, rng = self.imp, self.rng
        self.stats.received += 1
        if imp.outages and imp.in_outage(now - self.start):
            self.stats.lost += 1
            self.stats.lost_in_outage += 1
            return []
        if self._in_burst:
            # a burst ends after each datagram with probability 1 / burst_length (geometric)
            self._in_burst = rng.random() >= 1.0 / imp.burst_length
            self.stats.lost += 1
            self.stats.lost_in_bursts += 1
            return []
        if imp.burst_rate and rng.random() < imp.burst_rate:
            self._in_burst = imp.burst_length > 1.0 and rng.random() >= 1.0 / imp.burst_length
            self.stats.lost += 1
            self.stats.lost_in_bursts += 1
            return []
        if imp.loss and rng.random() < imp.loss:
            self.stats.lost += 1
            return []
        sent = now
        if imp.bandwidth:
            start = max(now, self._link_free_at)
            if start - now > imp.queue_s:
                self.stats.dropped_queue += 1
                return []
            self._link_free_at = start + size / imp.bandwidth
            sent = self._link_free_at
        copies = 2 if imp.duplicate and rng.random() < imp.duplicate else 1
        self.stats.duplicated += copies - 1
        out = []
        for _ in range(copies):
            jitter = rng.uniform(-imp.jitter_s, imp.jitter_s) if imp.jitter_s else 0.0
            release = sent + max(0.0, imp.delay_s + jitter)
            if not imp.reorder:
                release = max(release, self._last_release)
            self._last_release = max(self._last_release, release)
            out.append(release)
        return out


@dataclass
class Pair:
    """One relayed endpoint: where peers send (listen) and where the relay sends (target)."""

    listen: Address
    target: Address
    forward: Impairment = field(default_factory=Impairment)
    back: Impairment = field(default_factory=Impairment)


class RelayError(RuntimeError):
    """A relay that cannot start (an address in use, a bad address); one line."""


class Relay:
    """All pairs of one relay, pumped by one loop (`run`) or step by step (`pump`)."""

    def __init__(self, pairs: Sequence[Pair], seed: int = 0) -> None:
        self.pairs = list(pairs)
        self._socks: list[socket.socket] = []
        self._route: dict[int, tuple[int, str]] = {}  # fileno -> (pair index, "forward"/"back")
        self._peer: list[Address | None] = [None] * len(self.pairs)
        self.directions: list[dict[str, Direction]] = []
        self._queue: list[tuple[float, int, socket.socket, bytes, Address]] = []
        self._seq = 0
        self._watched: dict[int, Callable[[], None]] = {}  # fd -> what to do when readable
        self._by_fd: dict[int, socket.socket] = {}
        self.start = time.monotonic()
        """Monotonic s of the relay's start (outages count from it)."""
        try:
            for k, pair in enumerate(self.pairs):
                front = self._bind(pair.listen)
                up = self._bind((pair.listen[0], 0))
                self._route[front.fileno()] = (k, "forward")
                self._route[up.fileno()] = (k, "back")
                self._socks += [front, up]
                self._by_fd[front.fileno()], self._by_fd[up.fileno()] = front, up
                self.directions.append(
                    {
                        name: Direction(imp, random.Random(f"{seed}:{k}:{name}"), self.start)
                        for name, imp in (("forward", pair.forward), ("back", pair.back))
                    }
                )
        except RelayError:
            self.close()
            raise

    def _bind(self, addr: Address) -> socket.socket:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            sock.bind(addr)
        except (OSError, OverflowError) as exc:
            sock.close()
            raise RelayError(f"{addr[0]}:{addr[1]}: cannot listen: {exc}") from exc
        sock.setblocking(False)
        return sock

    def close(self) -> None:
        for sock in self._socks:
            sock.close()
        self._socks = []

    def stats(self) -> list[dict[str, dict[str, int]]]:
        """Per pair, per direction: the counters (for a summary or the exit line)."""
        return [{name: d.stats.as_dict() for name, d in dirs.items()} for dirs in self.directions]

    def _receive(self, sock: socket.socket, now: float) -> None:
        k, name = self._route[sock.fileno()]
        front, up = self._socks[2 * k], self._socks[2 * k + 1]
        while True:
            try:
                data, src = sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                # ICMP port unreachable from a target not yet listening: nothing to forward
                return
            if name == "forward":
                self._peer[k] = src
                out_sock, dest = up, self.pairs[k].target
            else:
                peer = self._peer[k]
                if peer is None:
                    continue  # nobody to answer yet
                out_sock, dest = front, peer
            for release in self.directions[k][name].schedule(len(data), now):
                self._seq += 1
                heapq.heappush(self._queue, (release, self._seq, out_sock, data, dest))

    def _release(self, now: float) -> None:
        while self._queue and self._queue[0][0] <= now:
            _, _, sock, data, dest = heapq.heappop(self._queue)
            try:
                sock.sendto(data, dest)
            except OSError:
                continue  # the endpoint went away; a radio does not retry either
            k, name = self._route[sock.fileno()]
            # the socket a datagram leaves by is the other one of its pair
            direction = self.directions[k]["back" if name == "forward" else "forward"]
            direction.stats.delivered += 1
            direction.stats.bytes_delivered += len(data)

    def pump(self, timeout: float) -> None:
        """Wait up to ``timeout`` s for datagrams or the next release, then handle both."""
        now = time.monotonic()
        if self._queue:
            timeout = min(timeout, max(0.0, self._queue[0][0] - now))
        fds: list[int] = [s.fileno() for s in self._socks]
        readable, _, _ = select.select([*fds, *self._watched], [], [], timeout)
        now = time.monotonic()
        for fd in readable:
            if fd in self._watched:
                self._watched[fd]()
            else:
                self._receive(self._by_fd[fd], now)
        self._release(time.monotonic())

    def mark(self, now: float | None = None) -> None:
        """The outages count from ``now`` (monotonic s; default: now) instead of the start."""
        now = time.monotonic() if now is None else now
        for both in self.directions:
            for direction in both.values():
                direction.start = now

    def watch(self, fd: int, readable: Callable[[], None] | None) -> None:
        """Call ``readable()`` from `pump` whenever ``fd`` can be read (None: no longer)."""
        if readable is None:
            self._watched.pop(fd, None)
        else:
            self._watched[fd] = readable

    def await_mark(self) -> None:
        """No outage until `mark` (the flight has not started)."""
        self.mark(math.inf)

    def run(self, stop: Callable[[], bool] = lambda: False) -> None:
        """Relay until ``stop()`` is true (checked at least every 0.1 s)."""
        while not stop():
            self.pump(0.1)

    def drain(self, timeout: float = 1.0) -> None:
        """Deliver what is still on its way (received, its delay not yet over), waiting at
        most ``timeout`` s; nothing new is taken. A relay stopped between a datagram's
        arrival and its release would otherwise count it received and never delivered, as
        if the radio had lost it."""
        deadline = time.monotonic() + timeout
        while self._queue and self._queue[0][0] <= deadline:
            time.sleep(max(0.0, self._queue[0][0] - time.monotonic()))
            self._release(time.monotonic())


IMPAIRMENT_KEYS = {
    "loss": ("loss", 1.0),
    "burst_rate": ("burst_rate", 1.0),
    "burst_length": ("burst_length", 1.0),
    "delay_ms": ("delay_s", 1e-3),
    "jitter_ms": ("jitter_s", 1e-3),
    "duplicate": ("duplicate", 1.0),
    "bandwidth": ("bandwidth", 1.0),
    "queue_ms": ("queue_s", 1e-3),
}


def _outage(raw: str) -> tuple[float, float]:
    at, sep, duration = raw.partition(":")
    try:
        if not sep:
            raise ValueError
        return float(at), float(duration)
    except ValueError:
        raise ValueError(f"outage: expected AT_S:DURATION_S, got {raw.strip()!r}") from None


def parse_impairment(text: str, base: Impairment | None = None) -> Impairment:
    """``"delay_ms=20,jitter_ms=10,loss=0.1"`` (also ``reorder=0``, and ``outage=30:2`` for a
    total outage from 30 s for 2 s, repeatable) onto ``base``."""
    values: dict[str, Any] = {}
    outages: list[tuple[float, float]] = []
    for item in filter(None, (part.strip() for part in text.split(","))):
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep:
            raise ValueError(f"{item!r}: expected key=value")
        if key == "reorder":
            if raw.strip() not in ("0", "1"):
                raise ValueError(f"reorder: expected 0 or 1, got {raw.strip()!r}")
            values["reorder"] = raw.strip() == "1"
            continue
        if key == "outage":
            outages.append(_outage(raw))
            continue
        if key not in IMPAIRMENT_KEYS:
            known = ", ".join([*IMPAIRMENT_KEYS, "reorder", "outage"])
            raise ValueError(f"{key!r}: unknown impairment, expected one of {known}")
        name, scale = IMPAIRMENT_KEYS[key]
        try:
            values[name] = float(raw) * scale
        except ValueError:
            raise ValueError(f"{key}: expected a number, got {raw.strip()!r}") from None
    if outages:
        values["outages"] = tuple(outages)
    return Impairment(**(asdict(base or Impairment()) | values))


def parse_address(text: str) -> Address:
    """``host:port`` (host defaults to 127.0.0.1 for ``:port`` or ``port``)."""
    host, _, port = text.rpartition(":")
    try:
        number = int(port)
    except ValueError:
        raise ValueError(f"{text!r}: expected host:port") from None
    if not 0 < number < 65536:
        raise ValueError(f"{text!r}: port must be 1..65535")
    return (host or "127.0.0.1", number)
