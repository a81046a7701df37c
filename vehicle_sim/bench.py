"""Benchmark of the simulator: ``python -m vehicle_sim.bench`` prints a table.

- physics steps per second of the batched step (reference extrapolation, inner loop, RK4)
  for 1, 10, 100, 1000 vehicles flying the setpoint stream, numpy step by step and compiled
  in batches of 10 steps (as the server runs it between telemetry events);
- real-time factor in lockstep (vehicle s per wall s) over UDP, with a trivial hover client
  that streams one setpoint and one 20 ms grant per vehicle and waits for every ack, and the
  simulator process's own CPU time per vehicle second (read from /proc, so the client's work
  is left out);
- MAVLink messages encoded and decoded per second by pymavlink (the telemetry mix), and by
  the simulator's own framing of pymavlink's definitions (what it runs);
- CPU share of one core of the simulator process with 100 vehicles at 500 Hz in real time,
  all telemetry streaming to bound (not reading) station sockets: once with the vehicles
  holding position by themselves, once flying a 50 Hz setpoint stream from a client.

Each figure is the median of several runs. Not a test: numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import os
import random
import selectors
import socket
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from functools import partial

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from mavwire.codec import FrameDecoder, encoder
from vehicle_sim.batch import BatchPhysics
from vehicle_sim.body import VehicleParams

M = mavlink
HOST = "127.0.0.1"
SYSTEM_TIME_ID = M.MAVLINK_MSG_ID_SYSTEM_TIME
SETTLE_MS = 200
"""Lockstep runs are timed from this vehicle time on (after arming and take-off), ms."""


PARTS = ("physics", "codec", "lockstep", "realtime")
"""Sections of the table, in order (``--only`` picks some)."""


def median_of(runs: int, fn: Callable[[], float]) -> float:
    return statistics.median(fn() for _ in range(runs))


# -- physics --------------------------------------------------------------------------------
def physics_steps_per_second(n: int, batch: int, seconds: float = 0.5) -> float:
    """Steps/s of the batched physics with n vehicles hovering on a setpoint stream, run
    ``batch`` steps a call (the server runs the steps between two events in one call; 1 is
    the numpy reference path, step by step)."""
    b = BatchPhysics(VehicleParams(), n, 500)
    b.fleet.reset(slice(None), np.tile([0.0, 0.0, -5.0], (n, 1)), np.zeros(n))
    b.flies_setpoints[:] = True
    b.setpoints.thrust[:] = b.params.hover_thrust
    k = 0
    for k in range(50):  # warm up
        b.step(k)
    b.step_many(k, batch)
    k += batch
    steps = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(max(1, 20 // batch)):
            if batch == 1:
                b.step(k)
            else:
                b.step_many(k, batch)
            k += batch
            steps += batch
    return steps / (time.perf_counter() - t0)


# -- codec ----------------------------------------------------------------------------------
def _telemetry_mix() -> list[mavlink.MAVLink_message]:
    return [
        M.MAVLink_attitude_message(1000, 0.01, -0.02, 1.5, 0.001, 0.002, 0.003),
        M.MAVLink_attitude_quaternion_message(1000, 0.99, 0.01, 0.02, 0.1, 0.001, 0.002, 0.0),
        M.MAVLink_local_position_ned_message(1000, 1.0, 2.0, -3.0, 0.1, 0.2, 0.0),
        M.MAVLink_highres_imu_message(1000000, 0.1, 0.2, -9.81, 0.0, 0.0, 0.0, 0.2, 0.0, 0.4,
                                      954.6, 0.0, 491.0, 25.0, 0x1FFF),
        M.MAVLink_set_attitude_target_message(1000, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.5),
    ]


def codec_rates(seconds: float = 0.5) -> tuple[float, float]:
    """(messages encoded per s, messages decoded per s) with pymavlink's MAVLink 2 codec."""
    tx = M.MAVLink(None, 1, 1)
    mix = _telemetry_mix()
    count = 0
    t0 = time.perf_counter()
    frames = []
    while time.perf_counter() - t0 < seconds:
        for msg in mix:
            frames.append(msg.pack(tx))
            tx.seq = (tx.seq + 1) % 256
        count += len(mix)
    enc = count / (time.perf_counter() - t0)
    rx = M.MAVLink(None, 255, 190)
    frames = frames[:20000]
    t0 = time.perf_counter()
    for data in frames:
        rx.parse_buffer(data)
    dec = len(frames) / (time.perf_counter() - t0)
    return enc, dec


def lean_codec_rates(seconds: float = 0.5) -> tuple[float, float]:
    """(frames encoded per s, frames decoded per s) by the simulator's own framing of
    pymavlink's definitions (mavwire.codec): the telemetry mix, and setpoints and grants
    as the stream input path reads them."""
    mix = [(encoder(m.get_msgId()), [getattr(m, f) for f in m.fieldnames])
           for m in _telemetry_mix()]
    count = 0
    seq = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for enc, fields in mix:
            enc.frame(seq, 1, 1, fields)
            seq = (seq + 1) % 256
        count += len(mix)
    enc_rate = count / (time.perf_counter() - t0)
    tx = M.MAVLink(None, 255, 190)
    frames = [M.MAVLink_set_attitude_target_message(k, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.5)
              .pack(tx) for k in range(5000)]
    frames += [M.MAVLink_system_time_message(0, k).pack(tx) for k in range(5000)]
    decoder = FrameDecoder([M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET, M.MAVLINK_MSG_ID_SYSTEM_TIME])
    t0 = time.perf_counter()
    for data in frames:
        decoder.wire(data)
    return enc_rate, len(frames) / (time.perf_counter() - t0)


# -- processes ------------------------------------------------------------------------------
def _free_base(count: int, avoid: Sequence[int] = ()) -> int:
    rng = random.Random()
    for _ in range(500):
        base = rng.randrange(20000, 60000 - count)
        if any(base <= p < base + count for p in avoid):
            continue
        socks = []
        try:
            for p in range(base, base + count):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind((HOST, p))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise OSError(f"no {count} free consecutive UDP ports")


def process_cpu_seconds(pid: int) -> float:
    """CPU time of process ``pid`` so far, s: the sum over its threads of the scheduler's
    nanosecond run time (``/proc/<pid>/task/*/schedstat``), or, where that is missing, user +
    system time from ``/proc/<pid>/stat`` in clock ticks (10 ms, too coarse for short runs)."""
    try:
        total = 0
        for tid in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{tid}/schedstat", encoding="ascii") as f:
                total += int(f.read().split()[0])
        if total > 0:
            return total * 1e-9
    except (OSError, ValueError, IndexError):
        pass
    with open(f"/proc/{pid}/stat", encoding="ascii") as f:
        parts = f.read().rsplit(")", 1)[1].split()
    return (int(parts[11]) + int(parts[12])) / os.sysconf("SC_CLK_TCK")


class _Fleet:
    """A simulator subprocess and one bound station socket per vehicle."""

    def __init__(self, n: int, clock: str) -> None:
        self.n = n
        self.listen = _free_base(n)
        self.target = _free_base(n, range(self.listen, self.listen + n))
        spawn = ";".join(f"{3.0 * (i // 10)},{3.0 * (i % 10)},-10,0" for i in range(n))
        self.socks = []
        for i in range(n):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind((HOST, self.target + i))
            s.setblocking(False)
            self.socks.append(s)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "vehicle_sim", "--count", str(n), "--clock", clock,
             "--listen-base", str(self.listen), "--target-base", str(self.target),
             "--spawn", spawn],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        assert self.proc.stdout is not None
        self.proc.stdout.readline()  # ready
        self.codecs = [M.MAVLink(None, 255, 190) for _ in range(n)]

    def send(self, i: int, msg: mavlink.MAVLink_message) -> None:
        codec = self.codecs[i]
        data = msg.pack(codec)
        codec.seq = (codec.seq + 1) % 256
        self.socks[i].sendto(data, (HOST, self.listen + i))

    def drain(self) -> None:
        for s in self.socks:
            while True:
                try:
                    s.recv(4096)
                except BlockingIOError:
                    break

    def cpu_seconds(self) -> float:
        """CPU time (user + system) of the simulator process so far, s."""
        return process_cpu_seconds(self.proc.pid)

    def close(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        for s in self.socks:
            s.close()


def frame_ids(data: bytes) -> list[int]:
    """Message ids of the MAVLink 2 frames of one datagram, read from their headers only
    (a client that merely waits for an id need not decode): 10 header bytes with the payload
    length at 1, the incompatibility flags at 2 (bit 0: 13 signature bytes follow) and the
    24-bit id at 7..9, then the payload and 2 CRC bytes."""
    ids = []
    at = 0
    while at + 12 <= len(data) and data[at] == 0xFD:
        ids.append(data[at + 7] | data[at + 8] << 8 | data[at + 9] << 16)
        at += 12 + data[at + 1] + (13 if data[at + 2] & 1 else 0)
    return ids


def _hover(i: int, t_ms: int) -> mavlink.MAVLink_set_attitude_target_message:
    return M.MAVLink_set_attitude_target_message(t_ms, i + 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.5)


def _engage(fleet: _Fleet, offboard: bool) -> None:
    for i in range(fleet.n):
        if offboard:
            fleet.send(i, M.MAVLink_command_long_message(
                i + 1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0))
        fleet.send(i, M.MAVLink_command_long_message(
            i + 1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 21196, 0, 0, 0, 0, 0))


def lockstep_realtime_factor(
    n: int, vehicle_seconds: float = 4.0, step_ms: int = 20
) -> tuple[float, float]:
    """(vehicle s per wall s, simulator CPU s per vehicle s) with a hover client granting
    ``step_ms`` at a time. The first is what the client sees (its own work included); the
    second is the simulator's share alone, the inverse of the real-time factor it would
    reach with a client that cost nothing."""
    fleet = _Fleet(n, "lockstep")
    sel = selectors.DefaultSelector()
    for i, s in enumerate(fleet.socks):
        sel.register(s, selectors.EVENT_READ, i)
    try:
        time.sleep(1.2)  # the discovery heartbeats
        fleet.drain()
        t_ms = 0
        wall = 0.0
        cpu0 = 0.0
        while t_ms < vehicle_seconds * 1000:
            if t_ms == SETTLE_MS:  # after take-off transients and the first snapshot
                cpu0 = fleet.cpu_seconds()
            t0 = time.perf_counter()
            for i in range(n):
                fleet.send(i, _hover(i, t_ms))
            if t_ms == step_ms:
                _engage(fleet, offboard=True)
            for i in range(n):
                fleet.send(i, M.MAVLink_system_time_message(0, t_ms + step_ms))
            waiting = set(range(n))
            while waiting:
                for key, _ in sel.select(5.0):
                    i = key.data
                    while True:
                        try:
                            data = key.fileobj.recv(4096)  # type: ignore[union-attr]
                        except BlockingIOError:
                            break
                        if SYSTEM_TIME_ID in frame_ids(data):  # the ack
                            waiting.discard(i)
            t_ms += step_ms
            if t_ms > SETTLE_MS:
                wall += time.perf_counter() - t0
        vehicle_s = (t_ms - SETTLE_MS) / 1000.0
        return vehicle_s / wall, (fleet.cpu_seconds() - cpu0) / vehicle_s
    finally:
        sel.close()
        fleet.close()


def realtime_cpu_share(n: int, offboard: bool, seconds: float = 6.0) -> float:
    """CPU seconds per wall second of the simulator with ``n`` vehicles in real time."""
    fleet = _Fleet(n, "realtime")
    try:
        if offboard:
            for i in range(n):
                fleet.send(i, _hover(i, 0))
        _engage(fleet, offboard)
        time.sleep(1.0)
        c0, t0 = fleet.cpu_seconds(), time.monotonic()
        next_send = t0
        while time.monotonic() - t0 < seconds:
            if offboard and time.monotonic() >= next_send:
                t_ms = int((time.monotonic() - t0) * 1000)
                for i in range(n):
                    fleet.send(i, _hover(i, t_ms))
                next_send += 0.02
            fleet.drain()
            time.sleep(0.002)
        return (fleet.cpu_seconds() - c0) / (time.monotonic() - t0)
    finally:
        fleet.close()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m vehicle_sim.bench", description=__doc__)
    parser.add_argument("--runs", type=int, default=3, help="runs per figure (median)")
    parser.add_argument("--only", choices=PARTS, action="append",
                        help="run only this part (repeatable; default all)")
    args = parser.parse_args(argv)
    runs = args.runs
    parts = set(args.only or PARTS)
    rows: list[tuple[str, str]] = []
    for n in (1, 10, 100, 1000) if "physics" in parts else ():
        for batch, how in ((1, "numpy, 1 step a call"), (10, "compiled, 10 steps a call")):
            rate = median_of(runs, partial(physics_steps_per_second, n, batch))
            rows.append((f"physics steps/s, {n} vehicles, {how}",
                         f"{rate:,.0f}  ({rate / 500:.1f}x 500 Hz)"))
            print(*rows[-1], sep=": ", flush=True)
    if "codec" in parts:
        enc = statistics.median(codec_rates()[0] for _ in range(runs))
        dec = statistics.median(codec_rates()[1] for _ in range(runs))
        rows.append(("MAVLink messages encoded/s, pymavlink", f"{enc:,.0f}"))
        rows.append(("MAVLink messages decoded/s, pymavlink", f"{dec:,.0f}"))
        lean = [lean_codec_rates() for _ in range(runs)]
        rows.append(("MAVLink frames encoded/s, mavwire.codec",
                     f"{statistics.median(r[0] for r in lean):,.0f}"))
        rows.append(("MAVLink frames decoded/s, mavwire.codec (stream input)",
                     f"{statistics.median(r[1] for r in lean):,.0f}"))
        for row in rows[-4:]:
            print(*row, sep=": ", flush=True)
    for n, vehicle_s in ((3, 20.0), (100, 4.0)) if "lockstep" in parts else ():
        runs_n = [lockstep_realtime_factor(n, vehicle_s) for _ in range(runs)]
        rtf = statistics.median(r[0] for r in runs_n)
        cpu = statistics.median(r[1] for r in runs_n)
        rows.append((f"lockstep real-time factor, {n} vehicles, hover client", f"{rtf:.2f}"))
        print(*rows[-1], sep=": ", flush=True)
        rows.append((f"lockstep simulator CPU per vehicle s, {n} vehicles",
                     f"{cpu * 1e3:.2f} ms  (x{1.0 / cpu:.0f} real time without the client)"))
        print(*rows[-1], sep=": ", flush=True)
    realtime = ((False, "holding position"), (True, "OFFBOARD, 50 Hz setpoints"))
    for offboard, what in realtime if "realtime" in parts else ():
        share = median_of(runs, partial(realtime_cpu_share, 100, offboard))
        rows.append((f"CPU of one core, 100 vehicles at 500 Hz real time, {what}",
                     f"{share:.2f}"))
        print(*rows[-1], sep=": ", flush=True)
    width = max(len(r[0]) for r in rows)
    print()
    for name, value in rows:
        print(f"{name:<{width}}  {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
