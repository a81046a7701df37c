"""Benchmark: the station's MAVLink decode and encode, lean (`mavwire`) versus pymavlink.

``python -m gcs.bench.codec [--runs N] [--seconds S]`` prints a table of messages per second
(median of N runs, each about S seconds) for

- decode: a vehicle's lockstep telemetry, one datagram per 20 ms tick as vehicle_sim sends
  it (ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED, HIGHRES_IMU every tick,
  ATTITUDE_TARGET and GLOBAL_POSITION_INT every 5th, SYS_STATUS and EXTENDED_SYS_STATE every
  10th, HEARTBEAT every 50th, the SYSTEM_TIME acknowledgement every tick): pymavlink's parser
  (``parse_buffer``; the station also paid ``post_message`` on top) versus
  ``TelemetryDecoder.datagram``;
- encode: SET_ATTITUDE_TARGET and SYSTEM_TIME, pymavlink's ``*_send`` (into a null file)
  versus ``FrameEncoder.frame`` on the link's sequence numbers;
- the link over real loopback UDP: ``VehicleLink.poll`` of those datagrams and
  ``VehicleLink.send_attitude_target``, with ``fast`` on and off (socket calls included);

and the station's link cost of one lockstep tick with 3 vehicles (3 datagrams read, 3
setpoints and 3 grants sent), in microseconds. Wall-clock numbers: a loaded machine slows
both sides alike, so read the ratios first. :func:`run` returns the rows for other code.
"""

from __future__ import annotations

import argparse
import math
import socket
import statistics
import time
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink

from gcs.link.network import VehicleLink
from mavwire.codec import encoder
from mavwire.stream import TelemetryDecoder

M = mavlink
TICKS = 50  # one second of lockstep telemetry at 50 Hz


class _Null:
    def write(self, data: bytes) -> None:
        pass


def telemetry_datagrams(sysid: int = 1) -> list[bytes]:
    """One second of one vehicle's lockstep telemetry, one datagram a tick (see the module)."""
    tx = M.MAVLink(None, srcSystem=sysid, srcComponent=1)
    out = []
    for k in range(TICKS):
        ms = 20 * (k + 1)
        s = math.sin(0.1 * k)
        msgs: list[mavlink.MAVLink_message] = [
            M.MAVLink_attitude_message(ms, 0.01 * s, -0.02 * s, 1.2 + s, 0.1, -0.1, 0.05),
            M.MAVLink_attitude_quaternion_message(ms, 0.99, 0.01 * s, -0.01, 0.1, 0.1, -0.1,
                                                  0.05, [0.0, 0.0, 0.0, 0.0]),
            M.MAVLink_local_position_ned_message(ms, 1.5 * s, 3 * s, -1.5, 0.2, 0.4, -0.01),
            M.MAVLink_highres_imu_message(1000 * ms, 0.1 * s, -0.2, -9.81, 0.1, -0.1, 0.05,
                                          0.2, 0.0, 0.4, 955.0, 0.0, 489.5, 20.0, 0x1FFF, 0),
        ]
        if k % 5 == 0:
            msgs.append(M.MAVLink_attitude_target_message(ms, 0, [0.99, 0.01, -0.01, 0.1],
                                                          0.1, -0.1, 0.05, 0.52))
            msgs.append(M.MAVLink_global_position_int_message(ms, 473977420, 85455940,
                                                              489500, 1500, 20, 40, -1, 12000))
        if k % 10 == 0:
            msgs.append(M.MAVLink_sys_status_message(0x3FFFFFFF, 0x3FFFFFFF, 0x3FFFFFFF, 200,
                                                     16200, -1, 100, 0, 0, 0, 0, 0, 0))
            msgs.append(M.MAVLink_extended_sys_state_message(0, 2))
        if k % 50 == 0:
            msgs.append(M.MAVLink_heartbeat_message(2, 12, 129, 6 << 16, 4, 3))
        msgs.append(M.MAVLink_system_time_message(1767225600000000 + 1000 * ms, ms))
        out.append(b"".join(bytes(m.pack(tx)) for m in msgs))
    return out


def _rate(work: Callable[[], int], seconds: float) -> float:
    """Messages per second of ``work`` (which returns how many it handled), over about
    ``seconds`` of wall time."""
    done = 0
    t0 = time.perf_counter()
    while True:
        done += work()
        elapsed = time.perf_counter() - t0
        if elapsed >= seconds:
            return done / elapsed


def _decode_cases(datagrams: list[bytes]) -> tuple[Callable[[], int], Callable[[], int]]:
    count = sum(len(M.MAVLink(None, 2, 1).parse_buffer(d) or ()) for d in datagrams)
    parser = M.MAVLink(None, 255, 190)
    parser.robust_parsing = True
    decoder = TelemetryDecoder()

    def pymav() -> int:
        for d in datagrams:
            parser.parse_buffer(d)
        return count

    def lean() -> int:
        for d in datagrams:
            decoder.datagram(d, [], [], [])
        return count

    return pymav, lean


_SETPOINT = (1220, 1, 1, 0, [0.99, 0.01, -0.01, 0.1], 0.1, -0.1, 0.05, 0.52)
_GRANT = (1767225601220000, 1220)


def _encode_cases(msg_id: int, fields: tuple) -> tuple[Callable[[], int], Callable[[], int]]:
    mav = M.MAVLink(_Null(), srcSystem=255, srcComponent=190)
    send = getattr(mav, f"{M.mavlink_map[msg_id].msgname.lower()}_send")
    enc = encoder(msg_id)
    batch = 200

    def pymav() -> int:
        for _ in range(batch):
            send(*fields)
        return batch

    def lean() -> int:
        seq = 0
        for _ in range(batch):
            enc.frame(seq, 255, 190, fields)
            seq = (seq + 1) % 256
        return batch

    return pymav, lean


class _LinkBench:
    """A station link on loopback UDP fed by a raw socket playing the vehicle."""

    def __init__(self, fast: bool, datagrams: list[bytes]) -> None:
        self.vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.vehicle.bind(("127.0.0.1", 0))
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
        probe.close()
        self.link = VehicleLink(1, f"udpin:127.0.0.1:{port}", fast=fast)
        self.station = ("127.0.0.1", port)
        self.datagrams = datagrams
        self.count = sum(len(M.MAVLink(None, 2, 1).parse_buffer(d) or ()) for d in datagrams)
        self.vehicle.sendto(datagrams[0], self.station)  # the link learns its peer
        time.sleep(0.05)
        self.link.poll()

    def poll(self) -> int:
        got = 0
        for k in range(0, len(self.datagrams), 10):  # 10 ticks queued, then read
            for d in self.datagrams[k:k + 10]:
                self.vehicle.sendto(d, self.station)
            got += len(self.link.poll())
        return got

    def send(self) -> int:
        for _ in range(50):
            self.link.send_attitude_target(*_SETPOINT)
        while True:  # drain what arrived, so the socket buffer never fills
            try:
                self.vehicle.setblocking(False)
                self.vehicle.recv(300)
            except BlockingIOError:
                break
        return 50

    def close(self) -> None:
        self.link.close()
        self.vehicle.close()


def run(runs: int = 5, seconds: float = 0.3) -> list[tuple[str, float, float]]:
    """(what, pymavlink msgs/s, mavwire msgs/s): medians of ``runs`` runs."""
    datagrams = telemetry_datagrams()
    cases: list[tuple[str, Callable[[], int], Callable[[], int]]] = [
        ("decode: telemetry datagrams", *_decode_cases(datagrams)),
        ("encode: SET_ATTITUDE_TARGET", *_encode_cases(M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET,
                                                       _SETPOINT)),
        ("encode: SYSTEM_TIME (grant)", *_encode_cases(M.MAVLINK_MSG_ID_SYSTEM_TIME, _GRANT)),
    ]
    slow, fast = _LinkBench(False, datagrams), _LinkBench(True, datagrams)
    try:
        cases.append(("link over UDP: poll", slow.poll, fast.poll))
        cases.append(("link over UDP: send setpoint", slow.send, fast.send))
        rows = []
        for what, pymav, lean in cases:
            a, b = [], []
            for _ in range(runs):  # interleaved, so that both see the same load
                a.append(_rate(pymav, seconds))
                b.append(_rate(lean, seconds))
            rows.append((what, statistics.median(a), statistics.median(b)))
    finally:
        slow.close()
        fast.close()
    return rows


def tick_cost_us(rows: list[tuple[str, float, float]], vehicles: int = 3) -> tuple[float, float]:
    """The link's cost of one lockstep tick for ``vehicles`` (pymavlink, mavwire), in µs:
    each vehicle's tick of telemetry read over UDP, one setpoint and one grant framed and sent
    (the grant costed as a setpoint send)."""
    parser = M.MAVLink(None, 2, 1)
    per_tick = sum(len(parser.parse_buffer(d) or ()) for d in telemetry_datagrams()) / TICKS
    by = {what: (a, b) for what, a, b in rows}
    poll, send = by["link over UDP: poll"], by["link over UDP: send setpoint"]
    pymavlink_us, mavwire_us = (
        1e6 * vehicles * (per_tick / poll[i] + 2 / send[i]) for i in (0, 1))
    return pymavlink_us, mavwire_us


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gcs.bench.codec",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="runs per case (median; default 5)")
    parser.add_argument("--seconds", type=float, default=0.3, help="seconds per run (0.3)")
    args = parser.parse_args(argv)
    rows = run(args.runs, args.seconds)
    print(f"station MAVLink codec, msgs/s, median of {args.runs} runs of {args.seconds:g} s")
    print(f"| {'what':32s} | {'pymavlink':>10s} | {'mavwire':>10s} | {'ratio':>6s} |")
    print(f"| {'-' * 32} | {'-' * 10} | {'-' * 10} | {'-' * 6} |")
    for what, a, b in rows:
        print(f"| {what:32s} | {a:10,.0f} | {b:10,.0f} | {b / a:5.1f}x |")
    slow, fast = tick_cost_us(rows)
    print(f"link cost of a lockstep tick, 3 vehicles: pymavlink {slow:,.0f} µs, "
          f"mavwire {fast:,.0f} µs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
