"""A signed mission with real ArduCopter SITL: the station keys each vehicle with
SETUP_SIGNING while it is disarmed, then both sides sign everything, the key is recorded
nowhere, and an unsigned mode change sent to another of its ports during the flight is
refused (the flight finishes in GUIDED_NOGPS). Needs $ARDUPILOT_SITL; short (two vehicles,
speed-up 3, 8 s of formation)."""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

import pytest
import yaml
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as M

from tests.helpers.ardupilot import needs_sitl
from tests.helpers.flight import MISSIONS, ROOT

pytestmark = pytest.mark.serial  # ArduCopter SITL in real time: alone on quiet cores

PASSPHRASE = "ardupilot signing passphrase"
LINK = re.compile(r"station: vehicle (\d+) link tcp:127\.0\.0\.1:(\d+)")


def signed_ardupilot_mission(tmp_path: Path) -> Path:
    data = yaml.safe_load((MISSIONS / "ardupilot_sitl.yaml").read_text())
    data["vehicles"] = data["vehicles"][:2]
    data["formation"] = {"offsets": {2: [-2.0, 2.0, 0.0]}}
    data["clock"] = {"mode": "realtime", "speed": 3.0}
    data["duration"] = 8.0
    # judged on signing, not accuracy: a SITL process starved on the loaded machine (1.2-1.7 s
    # old telemetry was seen at speed-up 4, load average 13) must not end the run
    data["safety"] = {"max_telemetry_age_s": 2.0, "telemetry_grace_s": 3.0}
    data.pop("expect", None)
    key = tmp_path / "key.txt"
    key.write_text(PASSPHRASE + "\n")
    data["signing"] = {"key_file": str(key)}
    path = tmp_path / "signed_ardupilot.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def unsigned_land(port: int, sysid: int) -> bool:
    """An unsigned LAND command to the vehicle's SERIAL2 (its SERIAL1 port + 1); True if it
    could be delivered at all."""
    try:
        with socket.create_connection(("127.0.0.1", port + 1), timeout=2.0) as sock:
            mav = M.MAVLink(None, srcSystem=200, srcComponent=190)
            for _ in range(5):
                sock.sendall(bytes(M.MAVLink_command_long_message(
                    sysid, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 9, 0, 0, 0, 0, 0).pack(mav)))
                time.sleep(0.1)
        return True
    except OSError:
        return False


@needs_sitl
def test_ardupilot_takes_the_key_and_both_sides_sign(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "gcs.cli", "run", str(signed_ardupilot_mission(tmp_path)),
         "--out", str(out), "--quiet"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "MAVLINK20": "1"})
    delivered = []
    try:
        deadline = time.monotonic() + 120
        text = ""
        while "station: armed" not in text and time.monotonic() < deadline:
            if proc.poll() is not None:
                break
            time.sleep(0.2)
            events = out / "events.log"
            text = events.read_text() if events.exists() else ""
        for sysid, port in LINK.findall(text):
            delivered.append(unsigned_land(int(port), int(sysid)))
        _, err = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    summary = json.loads((out / "summary.json").read_text())
    assert proc.returncode == 0, err
    assert summary["status"] == "finished", summary["status"]
    assert delivered and all(delivered), "the unsigned LAND was never sent"
    events = (out / "events.log").read_text()
    assert "signing key given (SETUP_SIGNING)" in events
    # after the key, both directions are signed (but the heartbeats the spec lets be unsigned)
    log = mavutil.mavlink_connection(str(out / "telemetry.tlog"))
    kinds: dict[tuple[int, str, bool], int] = {}
    started = False
    while (msg := log.recv_match()) is not None:
        buf = msg.get_msgbuf()
        signed = buf[0] == 0xFD and bool(buf[2] & 0x01)
        started = started or (msg.get_srcSystem() == 255 and signed)
        if started:
            key = (msg.get_srcSystem(), msg.get_type(), signed)
            kinds[key] = kinds.get(key, 0) + 1
    assert kinds.get((255, "SET_ATTITUDE_TARGET", True), 0) > 100
    assert kinds.get((1, "LOCAL_POSITION_NED", True), 0) > 100
    assert kinds.get((2, "ATTITUDE", True), 0) > 100
    from_station_unsigned = [k for k in kinds if k[0] == 255 and not k[2]]
    assert not from_station_unsigned, from_station_unsigned
    assert "SETUP_SIGNING" not in {k[1] for k in kinds}  # never recorded: it holds the key
    for path in out.rglob("*"):
        if path.is_file():
            assert PASSPHRASE.encode() not in path.read_bytes(), path
    print("\n" + ", ".join(f"{s} {t} {'signed' if g else 'unsigned'}: {n}"
                           for (s, t, g), n in sorted(kinds.items()) if n > 50))
