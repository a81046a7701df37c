"""An attacker on a signed formation's network, as its own process: it knows the vehicles'
addresses and can capture the station's frames (here read from a run's telemetry.tlog, the
same bytes the link carried), but not the key.

    python -m tests.helpers.signing_attacker --vehicle 1=127.0.0.1:40001 ...
        --capture RUN/telemetry.tlog --stale OLD_RUN/telemetry.tlog --rounds 20 --interval 0.02

Each round sends every vehicle, as the station's own identity (sysid 255, compid 190, link 0):
SET_ATTITUDE_TARGET (30 deg of roll at full thrust), COMMAND_LONG arm, forced disarm and a
mode change, PARAM_SET of the simulated mass and an attitude gain; each unsigned, signed with a
wrong key, and signed with a wrong key stamped eleven days ahead (to move the replay window
if the vehicle let it); then the station's genuine signed frames of the same kinds for that
vehicle captured from an earlier run (stale) and from this run a moment ago (replayed).
With ``--station``, each round also tells the station's port of each vehicle, as that
vehicle (compid 1), that it disarmed and changed mode, a position a metre off and a clock far
ahead: unsigned, signed with a wrong key stamped eleven days ahead (to move the station's
replay window for the vehicle's stream), and the vehicle's own signed frames replayed.
Prints one JSON object: {"vehicles": {sysid: {attack: frames sent}}, "station": {...}}.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as M

from mavwire.signing import timestamp_now

WRONG_KEY = bytes(range(100, 132))
ELEVEN_DAYS = 11 * 86400 * 100_000  # signing timestamp units (10 us)
ATTACKED = {M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET, M.MAVLINK_MSG_ID_COMMAND_LONG,
            M.MAVLINK_MSG_ID_PARAM_SET}


def forged_messages(sysid: int, boot_ms: int) -> list[M.MAVLink_message]:
    """What an attacker wants a vehicle to do: tilt, arm, disarm, leave offboard, change."""
    roll30 = [0.9659258, 0.2588190, 0.0, 0.0]
    return [
        M.MAVLink_set_attitude_target_message(boot_ms, sysid, 1, 0, roll30, 0, 0, 0, 1.0),
        M.MAVLink_command_long_message(sysid, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0,
                                       0, 0, 0, 0),
        M.MAVLink_command_long_message(sysid, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196,
                                       0, 0, 0, 0, 0),
        M.MAVLink_command_long_message(sysid, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 3, 0, 0, 0, 0,
                                       0),
        M.MAVLink_param_set_message(sysid, 1, b"SIM_MASS", 3.0, M.MAV_PARAM_TYPE_REAL32),
        M.MAVLink_param_set_message(sysid, 1, b"SIM_ATT_KP_R", 0.1, M.MAV_PARAM_TYPE_REAL32),
    ]


def forged_telemetry(boot_ms: int) -> list[M.MAVLink_message]:
    """What an attacker wants a station to believe of a vehicle: disarmed, in another mode,
    a metre off, its clock far ahead (a lockstep acknowledgement)."""
    return [
        M.MAVLink_heartbeat_message(2, 12, 1, 3 << 16, 4, 3),  # disarmed, POSCTL
        M.MAVLink_local_position_ned_message(boot_ms, 1.0, 1.0, -2.0, 0, 0, 0),
        M.MAVLink_attitude_message(boot_ms, 0.5, 0.0, 0.0, 0, 0, 0),
        M.MAVLink_system_time_message(0, boot_ms + 10**6),
    ]


def codec(key: bytes | None, timestamp: int, sysid: int = 255, compid: int = 190,
          ) -> M.MAVLink:
    mav = M.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.link_id = 0
        mav.signing.timestamp = timestamp
    return mav


def tlog_frames(path: Path) -> Iterator[bytes]:
    """The raw frames of a tlog (8-byte stamp, then one MAVLink frame each)."""
    data = path.read_bytes() if path.exists() else b""
    for frame, _ in split_tlog(data):
        yield frame


def split_tlog(data: bytes) -> Iterator[tuple[bytes, int]]:
    """(frame, offset after it) for each whole record of tlog bytes."""
    i = 0
    while i + 8 + 12 <= len(data):
        start = i + 8
        if data[start] != 0xFD:  # the station's links are MAVLink 2 only
            return
        end = start + 12 + data[start + 1] + (13 if data[start + 2] & 1 else 0)
        if end > len(data):
            return
        yield data[start:end], end
        i = end


class Capture:
    """What an eavesdropper has heard so far: a growing tlog read from where it left off."""

    def __init__(self, path: Path) -> None:
        self.path, self.offset = path, 0
        self.frames: list[bytes] = []

    def update(self) -> list[bytes]:
        if self.path.exists():
            with self.path.open("rb") as f:
                f.seek(self.offset)
                data = f.read()
            used = 0
            for frame, end in split_tlog(data):
                self.frames.append(frame)
                used = end
            self.offset += used
            del self.frames[:-4000]
        return self.frames


def captured_from(frames: Iterable[bytes], sysid: int) -> list[bytes]:
    """Vehicle ``sysid``'s own signed frames."""
    return [f for f in frames if f[5] == sysid and f[6] == 1 and f[2] & 1]


def captured(frames: Iterable[bytes], sysid: int) -> list[bytes]:
    """The station's signed frames to vehicle ``sysid`` of the attacked kinds."""
    out = []
    for frame in frames:
        msg_id = frame[7] | frame[8] << 8 | frame[9] << 16
        if frame[5] != 255 or not frame[2] & 1 or msg_id not in ATTACKED:
            continue
        payload = frame[10:10 + frame[1]]
        # target_system's byte in the payload (wire order: the widest fields first)
        at = {M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET: 36, M.MAVLINK_MSG_ID_COMMAND_LONG: 30,
              M.MAVLINK_MSG_ID_PARAM_SET: 4}[msg_id]
        if len(payload) > at and payload[at] == sysid:
            out.append(frame)
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--vehicle", action="append", required=True, help="SYSID=HOST:PORT")
    parser.add_argument("--capture", type=Path, required=True, help="this run's tlog")
    parser.add_argument("--stale", type=Path, help="an earlier run's tlog")
    parser.add_argument("--station", action="append", default=[],
                        help="SYSID=HOST:PORT: the station's port for that vehicle")
    parser.add_argument("--rounds", type=int, default=20)
    parser.add_argument("--interval", type=float, default=0.02)
    args = parser.parse_args()
    targets, stations = addresses(args.vehicle), addresses(args.station)
    old = list(tlog_frames(args.stale)) if args.stale else []
    stale = {s: captured(old, s)[-60:] for s in targets}
    capture = Capture(args.capture)
    sent = {s: dict.fromkeys(("unsigned", "wrong_key", "future_forged", "stale", "replayed"),
                             0) for s in targets}
    to_station = {s: dict.fromkeys(("unsigned", "future_forged", "replayed"), 0)
                  for s in stations}
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t0 = time.monotonic()
    for k in range(args.rounds):
        now = timestamp_now(int(time.time() * 1e6))
        heard = capture.update()
        live = {s: captured(heard, s)[-6:] for s in targets}
        for sysid, address in targets.items():
            boot_ms = int(1000 * (time.monotonic() - t0))
            for attack, key, stamp in (("unsigned", None, 0), ("wrong_key", WRONG_KEY, now),
                                       ("future_forged", WRONG_KEY, now + ELEVEN_DAYS)):
                mav = codec(key, stamp)
                for msg in forged_messages(sysid, boot_ms):
                    sock.sendto(bytes(msg.pack(mav)), address)
                    sent[sysid][attack] += 1
            for attack, frames in (("stale", stale[sysid][k % 10 * 6:k % 10 * 6 + 6]),
                                   ("replayed", live[sysid])):
                for frame in frames:
                    sock.sendto(frame, address)
                    sent[sysid][attack] += 1
        for sysid, address in stations.items():  # the station, told lies about its vehicles
            boot_ms = int(1000 * (time.monotonic() - t0))
            for attack, key, stamp in (("unsigned", None, 0),
                                       ("future_forged", WRONG_KEY, now + ELEVEN_DAYS)):
                mav = codec(key, stamp, sysid=sysid, compid=1)
                for msg in forged_telemetry(boot_ms):
                    sock.sendto(bytes(msg.pack(mav)), address)
                    to_station[sysid][attack] += 1
            for frame in captured_from(heard, sysid)[-4:]:
                sock.sendto(frame, address)
                to_station[sysid]["replayed"] += 1
        time.sleep(args.interval)
    sock.close()
    print(json.dumps({"vehicles": sent, "station": to_station}))


def addresses(items: list[str]) -> dict[int, tuple[str, int]]:
    """SYSID=HOST:PORT items as {sysid: (host, port)}."""
    out = {}
    for item in items:
        sysid, address = item.split("=")
        host, port = address.rsplit(":", 1)
        out[int(sysid)] = (host, int(port))
    return out


if __name__ == "__main__":
    main()
