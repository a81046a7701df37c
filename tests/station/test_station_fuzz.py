"""Bad input on the station's ports: a lockstep flight fuzzed on every vehicle link (random
bytes, truncated frames, bad CRCs, lying lengths, well-formed frames with NaN/inf/absurd
values, absurd timestamps or another system id, as a flood) flies exactly as the same flight
without it, and summary.json counts what was dropped. A few thousand datagrams a port here;
100,000 a port with --runslow.

The fuzz goes to the ports the station's links listen on (events.log names them), while the
formation flies; its pace keeps each socket's queue under 256 kB (read from /proc/net/udp)
so that the kernel never drops the vehicles' own frames: a lockstep flight that lost one
would stop (a missing acknowledgement), which is the test of loss, not of bad input."""

from __future__ import annotations

import json
import os
import random
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as M

from gcs.record.log_csv import load_log
from tests.helpers.flight import ROOT, fly, with_changes
from tests.helpers.fuzz import ABSURD, garbage

LINK_EVENT = re.compile(r"station: vehicle (\d+) link udpin:127\.0\.0\.1:(\d+)")
QUEUE_LIMIT = 256 * 1024
"""Bytes queued on a station socket above which the fuzzer waits."""


def absurd_telemetry(rng: random.Random, sysid: int) -> bytes:
    """A well-formed frame no station should fly on: the vehicle's telemetry with NaN, inf or
    huge values, or stamped hours to weeks ahead; or any message from another system."""
    kind = rng.randrange(6)
    mav = M.MAVLink(None, srcSystem=sysid, srcComponent=1)
    mav.seq = rng.randrange(256)
    now_ms = rng.randrange(200_000)  # a stamp within any flight here
    ahead_ms = rng.randrange(10**7, 2**32)  # 2.8 hours to 49 days
    value = rng.choice(ABSURD[:5])
    if kind == 0:
        fields = [rng.uniform(-5, 5) for _ in range(6)]
        fields[rng.randrange(6)] = value
        msg = M.MAVLink_local_position_ned_message(now_ms, *fields)
    elif kind == 1:
        msg = M.MAVLink_local_position_ned_message(ahead_ms, 0.5, 0.5, -1.0, 0, 0, 0)
    elif kind == 2:
        fields = [rng.uniform(-0.3, 0.3) for _ in range(6)]
        fields[rng.randrange(6)] = value
        msg = (M.MAVLink_attitude_message(now_ms, *fields) if rng.random() < 0.5 else
               M.MAVLink_attitude_message(ahead_ms, 0, 0, 0, 0, 0, 0))
    elif kind == 3:  # the lockstep acknowledgement, stamped far ahead
        msg = M.MAVLink_system_time_message(rng.randrange(2**63), ahead_ms)
    elif kind == 4:
        msg = M.MAVLink_highres_imu_message(
            1000 * ahead_ms if rng.random() < 0.5 else 1000 * now_ms,
            value, 0, -9.8, 0, 0, 0, 0, 0, 0, 1013, 0, 0, 20, 0x1FFF, 0)
    else:  # another system: anything, even a disarmed heartbeat
        mav.srcSystem = rng.choice([0, 7, 42, 200, 254, 255])
        msg = rng.choice([
            M.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3),
            M.MAVLink_local_position_ned_message(now_ms, 9, 9, 9, 9, 9, 9),
            M.MAVLink_system_time_message(0, now_ms + 20),
            M.MAVLink_command_ack_message(M.MAV_CMD_NAV_LAND, M.MAV_RESULT_DENIED),
        ])
    return bytes(msg.pack(mav))


def datagrams(count: int, sysid: int, seed: int) -> tuple[list[bytes], int]:
    """``count`` bad datagrams for vehicle ``sysid``'s link: (them, how many are malformed)."""
    rng = random.Random(seed)
    out, malformed = [], 0
    for _ in range(count):
        valid = absurd_telemetry(rng, sysid)
        if rng.random() < 0.6:
            out.append(garbage(rng, valid)[0])
            malformed += 1
        else:
            out.append(valid)
    return out, malformed


def udp_queue(port: int) -> tuple[int, int]:
    """(bytes queued, datagrams dropped by the kernel) of the loopback UDP socket on port."""
    suffix = f":{port:04X}"
    with open("/proc/net/udp") as f:
        for line in f.readlines()[1:]:
            cells = line.split()
            if cells[1].endswith(suffix):
                return int(cells[4].split(":")[1], 16), int(cells[-1])
    return 0, 0


def station_ports(run: Path, deadline: float) -> dict[int, int]:
    """sysid -> the station's UDP port, once events.log names them and the flight began."""
    while time.monotonic() < deadline:
        events = run / "events.log"
        text = events.read_text() if events.exists() else ""
        if "station: armed" in text:
            return {int(a): int(b) for a, b in LINK_EVENT.findall(text)}
        time.sleep(0.05)
    raise AssertionError(f"the flight did not start: {text}")


@pytest.mark.parametrize("count,duration,signed", [
    pytest.param(3000, "15", False, id="ci"),
    pytest.param(100_000, "100", False, id="long", marks=pytest.mark.slow),
    pytest.param(100_000, "100", True, id="long-signed", marks=pytest.mark.slow)])
def test_a_fuzzed_lockstep_flight_is_the_clean_one(tmp_path: Path, count: int,
                                                    duration: str, signed: bool) -> None:
    """(signed: the same on signed links, where every well-formed frame of the fuzz is
    unsigned and refused for that.)"""
    changes = {}
    if signed:
        (tmp_path / "key.txt").write_text("fuzzed but signed\n")
        changes["signing"] = {"key_file": str(tmp_path / "key.txt")}
    mission = with_changes(tmp_path, "paper_lemniscate.yaml", **changes)
    reference = fly(mission, tmp_path / "clean", "--duration", duration, "--no-figures")
    bad = {s: datagrams(count, s, seed=s) for s in (1, 2, 3)}
    run = tmp_path / "fuzzed"
    proc = subprocess.Popen(
        [sys.executable, "-m", "gcs.cli", "run", str(mission), "--out", str(run), "--quiet",
         "--duration", duration, "--no-figures"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "MAVLINK20": "1"})
    try:
        ports = station_ports(run, time.monotonic() + 60)
        assert sorted(ports) == [1, 2, 3]
        drops0 = {s: udp_queue(p)[1] for s, p in ports.items()}
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        t0 = time.monotonic()
        for k in range(count):
            for sysid, port in ports.items():
                tx.sendto(bad[sysid][0][k], ("127.0.0.1", port))
            if k % 100 == 99:
                while max(udp_queue(p)[0] for p in ports.values()) > QUEUE_LIMIT:
                    time.sleep(0.001)
        fuzz_s = time.monotonic() - t0
        tx.close()
        assert proc.poll() is None, "the flight ended before the fuzz did: lengthen it"
        kernel_drops = {s: udp_queue(p)[1] - drops0[s] for s, p in ports.items()}
        _, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    summary = json.loads((run / "summary.json").read_text())
    assert summary["status"] == reference["status"] == "finished"
    clean, fuzzed = load_log(tmp_path / "clean"), load_log(run)
    for i in (1, 2, 3):
        np.testing.assert_array_equal(clean[f"a{i}_position"], fuzzed[f"a{i}_position"])
        assert summary["per_agent"][str(i)] == reference["per_agent"][str(i)]
    rows = []
    for sysid in (1, 2, 3):
        stats = summary["link_stats"][str(sysid)]
        dropped = (stats["bad"] + stats["foreign"] + stats["implausible"]
                   + stats["rejected_signature"])
        rows.append(f"vehicle {sysid}: sent {count} ({bad[sysid][1]} malformed), dropped "
                    f"bad {stats['bad']}, foreign {stats['foreign']}, implausible "
                    f"{stats['implausible']}, unsigned {stats['rejected_signature']}; "
                    f"kernel drops {kernel_drops[sysid]}")
        assert kernel_drops[sysid] == 0
        assert stats["bad"] >= bad[sysid][1]  # a lying length may make two bad runs of one
        assert dropped >= count
    print(f"\n{3 * count} datagrams in {fuzz_s:.1f} s during the flight;\n" + "\n".join(rows))


if __name__ == "__main__":
    pytest.main([__file__])
