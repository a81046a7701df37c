"""Attacks on a signed formation, from a process of their own (tests/helpers/signing_attacker.py):
unsigned, wrongly signed, future-stamped forged, stale and replayed SET_ATTITUDE_TARGET,
COMMAND_LONG (arm, disarm, mode) and PARAM_SET frames achieve nothing and lock nobody out,
and every one is counted by the vehicle; signing on one side only is one line naming the
vehicle and the cause."""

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

import numpy as np
from pymavlink.dialects.v20 import common as M

from gcs.record.log_csv import load_log
from mavwire.signing import guard, key_from_text, timestamp_now
from tests.helpers.flight import ROOT, fly, formation, with_changes
from tests.helpers.fuzz import _param
from tests.helpers.simproc import HOST, spawn_vehicles, wait_message

PASSPHRASE = "correct horse battery staple"
KEY = key_from_text(PASSPHRASE)
ANSWERS = re.compile(r"station: vehicle (\d+) answers from (127\.0\.0\.1:\d+)")
LINKS = re.compile(r"station: vehicle (\d+) link udpin:127\.0\.0\.1:(\d+)")


def attack(vehicles: dict[int, str], capture: Path, stale: Path | None, rounds: int,
           stations: dict[int, str] | None = None) -> dict[str, dict[int, dict[str, int]]]:
    """Run the attacker process; {"vehicles"|"station": {sysid: {attack: frames sent}}}."""
    args = [sys.executable, "-m", "tests.helpers.signing_attacker", "--capture", str(capture),
            "--rounds", str(rounds)]
    args += [f"--vehicle={s}={a}" for s, a in vehicles.items()]
    args += [f"--station={s}={a}" for s, a in (stations or {}).items()]
    if stale is not None:
        args += ["--stale", str(stale)]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    return {side: {int(s): v for s, v in by.items()}
            for side, by in json.loads(proc.stdout).items()}


def events_of_the_flight(run: Path) -> list[str]:
    """events.log's texts, without the lines about addresses, ports and process ids, and
    about a start that was slow (SLOW_START_NOTICE: a loaded machine's)."""
    texts = [line.split("\t", 1)[1] for line in (run / "events.log").read_text().splitlines()]
    return [t for t in texts if " link " not in t and " answers from " not in t
            and not t.startswith(("station: simulated by ", "station: vehicle_sim not ready"))]


DURATION_S = 40
"""Mission s of both flights."""


def test_attacks_during_a_signed_flight_achieve_nothing_and_are_counted(tmp_path: Path) -> None:
    key_file = tmp_path / "key.txt"
    key_file.write_text(PASSPHRASE + "\n")
    mission = with_changes(tmp_path, "paper_lemniscate.yaml", signing={"key_file": str(key_file)})
    clean = tmp_path / "clean"
    # long enough that the attack (wall time) ends mid-flight however fast lockstep flies
    reference = fly(mission, clean, "--duration", str(DURATION_S), "--no-figures")
    run = tmp_path / "attacked"
    proc = subprocess.Popen(
        [sys.executable, "-m", "gcs.cli", "run", str(mission), "--out", str(run), "--quiet",
         "--duration", str(DURATION_S), "--no-figures"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "MAVLINK20": "1"})
    try:
        deadline = time.monotonic() + 60
        text = ""
        while "station: armed" not in text and time.monotonic() < deadline:
            time.sleep(0.05)
            events = run / "events.log"
            text = events.read_text() if events.exists() else ""
        vehicles = {int(s): a for s, a in ANSWERS.findall(text)}
        stations = {int(s): f"127.0.0.1:{p}" for s, p in LINKS.findall(text)}
        assert sorted(vehicles) == sorted(stations) == [1, 2, 3], text
        time.sleep(0.6)  # the tlog (flushed twice a second) has frames of the flight
        told = attack(vehicles, run / "telemetry.tlog", clean / "telemetry.tlog", rounds=12,
                      stations=stations)
        sent = told["vehicles"]
        rows = (run / "log.csv").read_text().splitlines()
        t_attacked = float(rows[-1].split(",")[0]) if len(rows) > 1 else 0.0
        # the vehicles' SYS_STATUS after the last attack frame must reach the record
        assert proc.poll() is None and t_attacked < DURATION_S - 3.0, (
            f"the attack ended at t={t_attacked:.1f} s of a {DURATION_S} s flight: lengthen it")
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    summary = json.loads((run / "summary.json").read_text())
    assert summary["status"] == "finished"
    # the flight is the unattacked one, to the bit: no setpoint, mode, arming or parameter
    # of the attacker's was taken
    a, b = load_log(clean), load_log(run)
    for i in (1, 2, 3):
        np.testing.assert_array_equal(a[f"a{i}_position"], b[f"a{i}_position"])
        assert summary["per_agent"][str(i)] == reference["per_agent"][str(i)]
    assert sorted(events_of_the_flight(run)) == sorted(events_of_the_flight(clean))
    for sysid, by_attack in sent.items():
        assert all(n > 0 for n in by_attack.values()), by_attack
        # every attempt counted by the vehicle (SYS_STATUS errors_count1: garbage, bad CRC,
        # unsigned or refused signatures), beyond what the clean flight had
        count = summary["link_stats"][str(sysid)]["vehicle_errors_count"][0]
        before = reference["link_stats"][str(sysid)]["vehicle_errors_count"][0]
        assert count - before == sum(by_attack.values()), (sysid, by_attack, count, before)
        # and every lie told to the station about this vehicle was refused by it
        # (but a vehicle's first one or two heartbeats, stamped before its clock heard the
        # station's, which are stale in either flight)
        lies = told["station"][sysid]

        def refused(stats: dict) -> int:
            return stats["rejected_signature"] - stats["signing_refused"]["stale"]

        got = refused(summary["link_stats"][str(sysid)])
        assert got - refused(reference["link_stats"][str(sysid)]) == sum(lies.values()), (
            sysid, lies, summary["link_stats"][str(sysid)])
    print("\nsent per vehicle:", sent[1], "; to the station per vehicle:", told["station"][1])


def genuine(timestamp: int, msg: M.MAVLink_message, sysid: int = 255) -> bytes:
    mav = M.MAVLink(None, srcSystem=sysid, srcComponent=190)
    mav.signing.secret_key, mav.signing.sign_outgoing = KEY, True
    mav.signing.link_id, mav.signing.timestamp = 0, timestamp
    return bytes(msg.pack(mav))


def test_a_signed_vehicle_counts_each_attack_by_cause(tmp_path: Path) -> None:
    """One signed vehicle, attacked as above, plus stale genuine frames (a new stream two
    minutes old); its read-only parameters SIM_RX_UNSIGNED, SIM_RX_BADSIG and SIM_RX_REPLAY
    count each class exactly, mode, arming and parameters are unchanged, and its station
    is still obeyed."""
    with spawn_vehicles(count=1, extra_args=["--signing-key", KEY.hex()]) as sim:
        conn = sim.connect(0)
        conn.setup_signing(KEY, sign_outgoing=True)
        guard(conn.mav)
        hb = wait_message(conn, "HEARTBEAT", 3.0, lambda m: m.get_srcComponent() == 1)
        names = [b"SIM_MASS", b"SIM_ATT_KP_R", b"SIM_RX_UNSIGNED", b"SIM_RX_BADSIG",
                 b"SIM_RX_REPLAY"]
        before = {n: _param(conn, n) for n in names}
        # genuine frames the attacker captures: the station setting a parameter to its value
        captured: list[bytes] = []
        conn.mav.set_send_callback(lambda m: captured.append(bytes(m.get_msgbuf())))
        for _ in range(3):
            conn.mav.param_set_send(1, 1, b"SIM_ATT_KP_R", before[b"SIM_ATT_KP_R"],
                                    M.MAV_PARAM_TYPE_REAL32)
            wait_message(conn, "PARAM_VALUE")
        conn.mav.set_send_callback(None)
        capture = tmp_path / "capture.tlog"
        capture.write_bytes(b"".join(bytes(8) + f for f in captured))
        sent = attack({1: f"{HOST}:{sim.ports[0]}"}, capture, None, rounds=10)["vehicles"][1]
        assert sent["replayed"] == 30
        old = timestamp_now(int((time.time() - 120) * 1e6))
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for k in range(5):  # a frame from another station two minutes ago: a stale stream
            msg = M.MAVLink_param_set_message(1, 1, b"SIM_MASS", 3.0, M.MAV_PARAM_TYPE_REAL32)
            raw.sendto(genuine(old + k, msg, sysid=254), (HOST, sim.ports[0]))
        raw.close()
        time.sleep(0.3)
        after = {n: _param(conn, n) for n in names}
        hb2 = wait_message(conn, "HEARTBEAT", 3.0, lambda m: m.get_srcComponent() == 1)
    assert (hb2.base_mode, hb2.custom_mode) == (hb.base_mode, hb.custom_mode)
    assert after[b"SIM_MASS"] == before[b"SIM_MASS"]
    assert after[b"SIM_ATT_KP_R"] == before[b"SIM_ATT_KP_R"]
    assert after[b"SIM_RX_UNSIGNED"] - before[b"SIM_RX_UNSIGNED"] == sent["unsigned"]
    assert (after[b"SIM_RX_BADSIG"] - before[b"SIM_RX_BADSIG"]
            == sent["wrong_key"] + sent["future_forged"])
    assert after[b"SIM_RX_REPLAY"] - before[b"SIM_RX_REPLAY"] == sent["replayed"] + 5
    print(f"\nsent {sent} + 5 stale; counted {after}")


def test_an_unsigned_station_against_signed_vehicles_is_one_line(tmp_path: Path) -> None:
    """Signed vehicles ignore an unsigned station's commands: one line naming the vehicle and
    the cause, exit 2."""
    with spawn_vehicles(count=3, extra_args=["--signing-key", KEY.hex()]) as sim:
        mission = with_changes(
            tmp_path, "px4_sitl.yaml",
            vehicles=[{"id": i + 1, "connection": f"udpin:127.0.0.1:{sim.target_ports[i]}",
                       "start": {"x": float(i), "y": 0.0}} for i in range(3)],
            vehicle={"simulator": "vehicle_sim"})
        proc = formation("gcs", str(mission), "--out", str(tmp_path / "run"), "--quiet",
                         "--duration", "3", timeout=120)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert "vehicle 1 at" in lines[0], lines[0]
    assert "(it signs its frames, so it ignores unsigned commands" in lines[0], lines[0]
    print(lines[0])
