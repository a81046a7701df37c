"""The simulated radio over real loopback UDP: loss, bursts, delay, jitter, reordering,
duplication, bandwidth, seeding, and the `formation relay` command in front of vehicle_sim."""

from __future__ import annotations

import itertools
import json
import math
import os
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Iterator

import pytest

from gcs.radio.relay import Direction, Impairment, Pair, Relay, parse_impairment
from gcs.sitl.vehicle_sim import free_port_range, start_simulator

HOST = "127.0.0.1"
HEADER = struct.Struct("<Id")  # sequence number, send time (monotonic s)


class Running:
    """A relay pumped by a thread, with a sender socket and a target socket."""

    def __init__(self, forward: Impairment, back: Impairment | None = None, seed: int = 0):
        base = free_port_range(2)
        self.target = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.target.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.target.bind((HOST, base + 1))
        self.target.settimeout(0.5)
        self.relay = Relay(
            [Pair((HOST, base), (HOST, base + 1), forward, back or Impairment())], seed
        )
        self.sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sender.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.sender.settimeout(0.5)
        self.listen = (HOST, base)
        self._stop = False
        self._thread = threading.Thread(target=self.relay.run, args=(lambda: self._stop,))
        self._thread.start()

    def exchange(
        self, count: int, spacing: float, size: int = 40, idle: float = 0.3
    ) -> list[tuple[int, float]]:
        """Send ``count`` datagrams ``spacing`` s apart while a thread receives them on the
        target: (sequence, one-way latency s) of each arrival, until ``idle`` s pass."""
        got: list[tuple[int, float]] = []
        receiver = threading.Thread(target=self._receive, args=(self.target, got, idle))
        receiver.start()
        pad = b"x" * (size - HEADER.size)
        for k in range(count):
            self.sender.sendto(HEADER.pack(k, time.monotonic()) + pad, self.listen)
            if spacing:
                time.sleep(spacing)
        receiver.join()
        return got

    @staticmethod
    def _receive(sock: socket.socket, out: list[tuple[int, float]], idle: float) -> None:
        sock.settimeout(idle)
        while True:
            try:
                data, _ = sock.recvfrom(65535)
            except TimeoutError:
                return
            seq, sent = HEADER.unpack_from(data)
            out.append((seq, time.monotonic() - sent))

    def close(self) -> None:
        self._stop = True
        self._thread.join()
        self.relay.close()
        self.sender.close()
        self.target.close()


@pytest.fixture
def running() -> Iterator[list[Running]]:
    made: list[Running] = []
    yield made
    for r in made:
        r.close()


def test_ideal_link_passes_everything_both_ways(running: list[Running]) -> None:
    r = Running(Impairment())
    running.append(r)
    got = r.exchange(200, 0.0005)
    assert [s for s, _ in got] == list(range(200))
    # the target answers the relay's own socket; the answer reaches the original sender
    r.sender.sendto(HEADER.pack(0, time.monotonic()), r.listen)
    _, relay_addr = r.target.recvfrom(65535)
    r.target.sendto(HEADER.pack(7, time.monotonic()), relay_addr)
    back: list[tuple[int, float]] = []
    Running._receive(r.sender, back, 0.3)
    assert [s for s, _ in back] == [7]
    assert r.relay.stats()[0]["back"]["delivered"] == 1


def test_random_loss_matches_its_probability(running: list[Running]) -> None:
    r = Running(Impairment(loss=0.3))
    running.append(r)
    n = 3000
    got = len(r.exchange(n, 0.0002))
    sigma = math.sqrt(n * 0.3 * 0.7)
    assert abs((n - got) - 0.3 * n) < 4 * sigma
    assert r.relay.stats()[0]["forward"]["lost"] == n - got


def test_a_stopped_relay_delivers_what_is_on_its_way() -> None:
    """Datagrams received but still inside their 200 ms delay when the relay stops are
    delivered by `drain`, not left counted as received and never delivered."""
    base = free_port_range(2)
    target = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    target.bind((HOST, base + 1))
    target.settimeout(1.0)
    relay = Relay([Pair((HOST, base), (HOST, base + 1), Impairment(delay_s=0.2), Impairment())])
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for k in range(5):
            sender.sendto(bytes([k]) * 8, (HOST, base))
        deadline = time.monotonic() + 1.0
        while relay.stats()[0]["forward"]["received"] < 5 and time.monotonic() < deadline:
            relay.pump(0.01)  # taken in, none due for 200 ms
        stats = relay.stats()[0]["forward"]
        assert (stats["received"], stats["delivered"]) == (5, 0)
        relay.drain()
        assert relay.stats()[0]["forward"]["delivered"] == 5
        assert sorted(target.recvfrom(64)[0][0] for _ in range(5)) == [0, 1, 2, 3, 4]
    finally:
        relay.close()
        sender.close()
        target.close()


def test_bursts_have_their_mean_length() -> None:
    """Gilbert-Elliott: bursts start with burst_rate and last burst_length on average."""
    import random

    d = Direction(Impairment(burst_rate=0.02, burst_length=5.0), random.Random(1))
    lost = [not d.schedule(40, 0.0) for _ in range(100_000)]
    bursts, run = [], 0
    for x in lost:
        if x:
            run += 1
        elif run:
            bursts.append(run)
            run = 0
    mean = sum(bursts) / len(bursts)
    assert 4.6 < mean < 5.4
    # a fraction lost of rate L / (1 + rate L) in the long run
    expected = 0.02 * 5 / (1 + 0.02 * 5)
    assert abs(sum(lost) / len(lost) - expected) < 0.01


@pytest.mark.serial  # latencies and rates in wall time: alone on quiet cores
def test_delay_and_jitter_bound_the_latency_and_reorder(running: list[Running]) -> None:
    r = Running(Impairment(delay_s=0.020, jitter_s=0.010))
    running.append(r)
    got = r.exchange(300, 0.002)
    assert len(got) == 300
    latencies = sorted(lat for _, lat in got)
    # 10..30 ms by construction (exactly: test_scheduled_delays_stay_in_their_bounds); over
    # real sockets the loop and the scheduler add to it, a lot on a loaded machine, so only
    # the lower bound and the median are held tightly here
    assert latencies[0] >= 0.0095
    assert latencies[len(latencies) // 2] == pytest.approx(0.020, abs=0.006)
    order = [s for s, _ in got]
    inversions = sum(1 for a, b in itertools.pairwise(order) if b < a)
    assert inversions > 20  # 2 ms apart with +/-10 ms jitter: many overtakes


def test_jitter_without_reordering_keeps_the_order(running: list[Running]) -> None:
    r = Running(Impairment(delay_s=0.020, jitter_s=0.010, reorder=False))
    running.append(r)
    order = [s for s, _ in r.exchange(300, 0.002)]
    assert order == list(range(300))


def test_duplicates(running: list[Running]) -> None:
    r = Running(Impairment(duplicate=0.2))
    running.append(r)
    seqs = [s for s, _ in r.exchange(2000, 0.0002)]
    extra = len(seqs) - len(set(seqs))
    assert set(seqs) == set(range(2000))
    assert abs(extra - 400) < 4 * math.sqrt(2000 * 0.2 * 0.8)


@pytest.mark.serial  # latencies and rates in wall time: alone on quiet cores
def test_bandwidth_caps_the_rate_and_drops_the_overflow(running: list[Running]) -> None:
    # 100-byte datagrams offered at about 400/s into 10 kB/s: 100/s get through
    r = Running(Impairment(bandwidth=10_000, queue_s=0.2))
    running.append(r)
    t0 = time.monotonic()
    got = r.exchange(400, 0.0025, size=100, idle=0.5)
    span = time.monotonic() - t0 - 0.5
    rate = len(got) / span
    assert 70 < rate < 130
    stats = r.relay.stats()[0]["forward"]
    assert stats["dropped_queue"] == 400 - len(got) > 100
    # nothing waits much longer than the queue allows (scheduling slack on a busy machine)
    assert sorted(lat for _, lat in got)[len(got) // 2] < 0.2 + 0.02


def test_scheduled_delays_stay_in_their_bounds() -> None:
    """The release times themselves: delay 20 ms, jitter 10 ms -> within 10..30 ms, uniform
    (mean 20 ms); without reordering they never go backwards; the bandwidth serialises."""
    import random

    d = Direction(Impairment(delay_s=0.020, jitter_s=0.010), random.Random(5))
    delays = [d.schedule(40, k * 0.002)[0] - k * 0.002 for k in range(20_000)]
    assert min(delays) >= 0.010 and max(delays) <= 0.030
    assert sum(delays) / len(delays) == pytest.approx(0.020, abs=2e-4)
    fifo = Direction(Impairment(delay_s=0.020, jitter_s=0.010, reorder=False), random.Random(5))
    releases = [fifo.schedule(40, k * 0.002)[0] for k in range(5000)]
    assert releases == sorted(releases)
    link = Direction(Impairment(bandwidth=10_000, queue_s=0.2), random.Random(5))
    out = [link.schedule(100, k * 0.0025) for k in range(400)]
    sent = [r[0] for r in out if r]
    assert all(b - a == pytest.approx(0.01) for a, b in itertools.pairwise(sent))
    assert max(r - 0.0025 * k for k, rr in enumerate(out) for r in rr) <= 0.2 + 0.01


def test_same_seed_same_fate_per_datagram() -> None:
    import random

    imp = Impairment(loss=0.2, burst_rate=0.01, burst_length=4, duplicate=0.1, jitter_s=0.01)

    def fates(seed: str) -> list[list[float]]:
        d = Direction(imp, random.Random(seed))
        return [d.schedule(40, k * 0.02) for k in range(2000)]

    assert fates("3:0:forward") == fates("3:0:forward")
    assert fates("3:0:forward") != fates("4:0:forward")


def test_an_outage_drops_exactly_its_window_and_nothing_else() -> None:
    """A 2 s outage from 30 s (relay clock from 100 s): datagrams every 10 ms inside
    [30, 32) are all lost, all others keep the fate they have without the outage (the outage
    draws nothing from the random stream)."""
    import random

    imp = Impairment(loss=0.1, jitter_s=0.005, delay_s=0.01)
    cut = Impairment(loss=0.1, jitter_s=0.005, delay_s=0.01, outages=((30.0, 2.0),))
    plain = Direction(imp, random.Random("7:1:back"), start=100.0)
    cutting = Direction(cut, random.Random("7:1:back"), start=100.0)
    times = [100.0 + 0.01 * k for k in range(4000)]  # relay time 0 .. 40 s
    inside = [t for t in times if 30.0 <= t - 100.0 < 32.0]
    fates = [(t, cutting.schedule(40, t)) for t in times]
    assert all(f == [] for t, f in fates if t in inside)
    assert cutting.stats.lost_in_outage == len(inside) == 200
    outside = [f for t, f in fates if t not in inside]
    assert outside == [plain.schedule(40, t) for t in times if t not in inside]
    assert cutting.stats.lost == cutting.stats.lost_in_outage + plain.stats.lost


def test_parse_impairment() -> None:
    imp = parse_impairment("delay_ms=20, jitter_ms=10,loss=0.1,reorder=0")
    assert (imp.delay_s, imp.jitter_s, imp.loss, imp.reorder) == (0.02, 0.01, 0.1, False)
    over = parse_impairment("loss=0.5", imp)
    assert (over.delay_s, over.loss) == (0.02, 0.5)
    cut = parse_impairment("outage=30:2,outage=50.5:0.5", imp)
    assert cut.outages == ((30.0, 2.0), (50.5, 0.5)) and cut.delay_s == 0.02
    assert cut.in_outage(31.9) and not cut.in_outage(32.0) and cut.in_outage(50.6)
    for bad, text in [("loss=2", "probability"), ("delay=3", "unknown"), ("loss=x", "number"),
                      ("loss", "key=value"), ("jitter_ms=-1", ">= 0"), ("outage=3", "AT_S"),
                      ("outage=3:0", "duration > 0")]:
        with pytest.raises(ValueError, match=text):
            parse_impairment(bad)


def _formation(*args: str, **kw) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gcs.cli", *args],
        capture_output=True, text=True, timeout=60, **kw,
    )


def test_cli_bad_input_is_one_line_exit_2() -> None:
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind((HOST, 0))
    port = busy.getsockname()[1]
    try:
        cases = [
            (["--listen", "nowhere", "--target", "127.0.0.1:9"], "--listen/--target"),
            (["--listen", f"{HOST}:{port + 1}", "--target", "127.0.0.1:9", "--impair", "loss=7"],
             "impairment: loss"),
            (["--listen", f"{HOST}:{port}", "--target", "127.0.0.1:9"], "cannot listen"),
        ]
        for argv, text in cases:
            res = _formation("relay", *argv)
            assert res.returncode == 2, res.stderr
            lines = res.stderr.strip().splitlines()
            assert len(lines) == 1 and text in lines[0], res.stderr
    finally:
        busy.close()


@pytest.mark.serial  # latencies and rates in wall time: alone on quiet cores
def test_cli_relays_a_simulated_vehicle_with_its_impairment(tmp_path) -> None:
    """vehicle_sim -> relay (40 ms each way, 20 % loss) -> a pymavlink station; the station
    sees the vehicle's heartbeats and telemetry, late and thinned, and its commands get
    through the other way (PARAM_REQUEST_READ answered)."""
    from pymavlink import mavutil

    base = free_port_range(3)
    vehicle_in, relay_front, station = base, base + 1, base + 2
    sim = start_simulator(  # returns once the simulator is ready (the --ready-fd contract)
        ["--count", "1", "--listen-base", str(vehicle_in), "--target-base", str(relay_front),
         "--clock", "realtime", "--quiet"])
    relay = subprocess.Popen(
        [sys.executable, "-m", "gcs.cli", "relay", "--listen", f"{HOST}:{relay_front}",
         "--target", f"{HOST}:{station}", "--impair", "delay_ms=40,loss=0.2", "--seed", "1"],
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    os.environ.setdefault("MAVLINK20", "1")
    conn = mavutil.mavlink_connection(f"udpin:{HOST}:{station}", source_system=255)
    try:
        assert conn.wait_heartbeat(timeout=30) is not None
        counts: dict[str, int] = {}
        t_end = time.monotonic() + 3.0
        value = None
        while time.monotonic() < t_end:
            msg = conn.recv_match(blocking=True, timeout=0.1)
            if msg is None:
                continue
            counts[msg.get_type()] = counts.get(msg.get_type(), 0) + 1
            if msg.get_type() == "PARAM_VALUE" and msg.param_id == "MPC_THR_HOVER":
                value = msg.param_value
            if value is None and counts.get("ATTITUDE", 0) % 10 == 1:
                conn.mav.param_request_read_send(1, 1, b"MPC_THR_HOVER", -1)
        # 50 Hz ATTITUDE for 3 s with 20 % lost: about 120
        assert 80 < counts.get("ATTITUDE", 0) < 145, counts
        assert value is not None and 0.05 < value < 0.95
    finally:
        conn.close()
        relay.terminate()
        out, _ = relay.communicate(timeout=10)
        sim.terminate()
        sim.wait(10)
    stats = json.loads(out.strip().splitlines()[-1])["relay"][0]
    back = stats["back"]  # target (station) -> listen peer (vehicle): the parameter requests
    fwd = stats["forward"]
    assert fwd["received"] > 100 and 0.12 < fwd["lost"] / fwd["received"] < 0.28
    assert back["received"] >= 1


@pytest.mark.serial  # latencies and rates in wall time: alone on quiet cores
def test_cli_outages_count_from_the_flight_mark() -> None:
    """`formation relay --mark-on-stdin --impair outage=0.5:1`: 1.5 s of datagrams before the
    mark all pass (no outage yet, though the relay's own clock passed the window); after the
    'flight' line, those sent from 0.5 to 1.5 s after it are lost, and only those."""
    base = free_port_range(2)
    target = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    target.bind((HOST, base + 1))
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    relay = subprocess.Popen(
        [sys.executable, "-m", "gcs.cli", "relay", "--listen", f"{HOST}:{base}",
         "--target", f"{HOST}:{base + 1}", "--impair", "outage=0.5:1", "--mark-on-stdin"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    assert relay.stderr is not None and relay.stdin is not None
    assert relay.stderr.readline().startswith("relaying")
    got: list[tuple[int, float]] = []
    receiver = threading.Thread(target=Running._receive, args=(target, got, 2.0))
    receiver.start()
    sent: dict[int, float] = {}
    try:
        mark = math.nan
        for k in range(300):  # 3 s, every 10 ms; the mark after 1.5 s
            if k == 150:
                relay.stdin.write("flight\n")
                relay.stdin.flush()
                mark = time.monotonic()
            sent[k] = time.monotonic()
            sender.sendto(HEADER.pack(k, sent[k]), (HOST, base))
            time.sleep(0.01)
        receiver.join()
    finally:
        relay.terminate()
        out, _ = relay.communicate(timeout=10)
        sender.close()
        target.close()
    arrived = {seq for seq, _ in got}
    lost = sorted(set(sent) - arrived)
    assert all(k in arrived for k in range(150))
    # the window by the sender's clock: the relay reads the mark a little after it is written
    off = [round(sent[k] - mark, 3) for k in lost]
    assert all(0.49 < x < 1.6 for x in off), (off[:3], off[-3:])
    assert all(k in lost for k in sent if 0.6 < sent[k] - mark < 1.45)
    assert len(lost) > 30  # the sender's 10 ms sleeps run long on a loaded machine
    stats = json.loads(out.strip().splitlines()[-1])["relay"][0]["forward"]
    assert stats["lost_in_outage"] == len(lost)
