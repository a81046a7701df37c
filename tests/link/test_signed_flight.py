"""A signed mission: the station and its spawned vehicles sign everything with the mission's
key, the flight is the unsigned one, the key is written nowhere, and the station does not
trust a vehicle that cannot sign."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from pymavlink import mavutil

from gcs.record.log_csv import load_log
from tests.helpers.flight import fly, formation, with_changes
from tests.helpers.simproc import spawn_vehicles

PASSPHRASE = "correct horse battery staple"


def test_a_signed_lockstep_flight_is_the_unsigned_one(tmp_path: Path) -> None:
    plain = fly(with_changes(tmp_path, "paper_lemniscate.yaml"), tmp_path / "plain",
                "--duration", "3")
    key_file = tmp_path / "key.txt"
    key_file.write_text(PASSPHRASE + "\n")
    (tmp_path / "s").mkdir()
    mission = with_changes(tmp_path / "s", "paper_lemniscate.yaml",
                           signing={"key_file": str(key_file)})
    signed = fly(mission, tmp_path / "signed", "--duration", "3")
    assert plain["status"] == signed["status"] == "finished"
    a, b = load_log(tmp_path / "plain"), load_log(tmp_path / "signed")
    for i in (1, 2, 3):
        np.testing.assert_array_equal(a[f"a{i}_position"], b[f"a{i}_position"])
    # every frame both ways is signed but the heartbeats' (which the spec lets be unsigned)
    log = mavutil.mavlink_connection(str(tmp_path / "signed" / "telemetry.tlog"))
    kinds: dict[tuple[str, bool], int] = {}
    while (msg := log.recv_match()) is not None:
        buf = msg.get_msgbuf()
        key = (msg.get_type(), buf[0] == 0xFD and bool(buf[2] & 0x01))  # incompat: signed
        kinds[key] = kinds.get(key, 0) + 1
    assert kinds.get(("SET_ATTITUDE_TARGET", True), 0) > 100
    assert kinds.get(("LOCAL_POSITION_NED", True), 0) > 100
    assert not [k for k, signed_ in kinds if not signed_ and k != "HEARTBEAT"]
    # the key is in no file of the record
    for path in (tmp_path / "signed").iterdir():
        text = path.read_bytes()
        assert PASSPHRASE.encode() not in text, path.name


def test_the_station_does_not_trust_a_vehicle_that_cannot_sign(tmp_path: Path) -> None:
    """An unsigned vehicle's heartbeats reach a signed station (the spec allows them), but
    none of its telemetry does: the run ends with one line, exit 2, not a flight."""
    with spawn_vehicles(count=3) as sim:
        mission = with_changes(
            tmp_path, "px4_sitl.yaml", signing={"key_env": "TEST_FORMATION_KEY"},
            vehicles=[{"id": i + 1, "connection": f"udpin:127.0.0.1:{sim.target_ports[i]}",
                       "start": {"x": float(i), "y": 0.0}} for i in range(3)],
            vehicle={"simulator": "vehicle_sim"})
        os.environ["TEST_FORMATION_KEY"] = PASSPHRASE
        try:
            proc = formation("gcs", str(mission), "--out", str(tmp_path / "run"), "--quiet",
                             "--duration", "3")
        finally:
            del os.environ["TEST_FORMATION_KEY"]
    assert proc.returncode == 2, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    print(lines[0])
    # its answers to the station's requests are unsigned, hence never taken
    assert "no PARAM_VALUE" in lines[0] or "no COMMAND_ACK" in lines[0], lines[0]
    # ... and the line says why: the vehicle, and that its frames are unsigned
    assert "vehicle 1 at" in lines[0] and "(it sends unsigned frames" in lines[0], lines[0]


def test_a_missing_key_is_one_line_and_exit_2(tmp_path: Path) -> None:
    mission = with_changes(tmp_path, "paper_lemniscate.yaml",
                           signing={"key_file": str(tmp_path / "nowhere.key")})
    proc = formation("run", str(mission), "--out", str(tmp_path / "run"), "--quiet")
    assert proc.returncode == 2
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "signing.key_file" in lines[0], proc.stderr
