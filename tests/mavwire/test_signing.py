"""MAVLink 2 signing: a forged frame stamped in the future must not lock out genuine ones.

pymavlink's own check moves a stream's replay window before it verifies the signature; the
first test shows that flaw on a plain pymavlink codec (so the guard is needed), the others
that `mavwire.signing.guard` closes it, in a codec and in a running vehicle_sim."""

from __future__ import annotations

import os
import socket
import time

os.environ.setdefault("MAVLINK20", "1")

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as M

from mavwire.signing import guard, signature_ok, timestamp_now
from tests.helpers.simproc import HOST, spawn_vehicles, wait_message

KEY = bytes(range(32))
WRONG = bytes(32)


def sender(key: bytes, timestamp: int, sysid: int = 255) -> M.MAVLink:
    mav = M.MAVLink(None, srcSystem=sysid, srcComponent=190)
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.link_id = 0
    mav.signing.timestamp = timestamp
    return mav


def receiver(guarded: bool) -> M.MAVLink:
    mav = M.MAVLink(None, srcSystem=1, srcComponent=1)
    mav.signing.secret_key = KEY
    mav.signing.timestamp = timestamp_now(int(time.time() * 1e6))
    mav.signing.allow_unsigned_callback = lambda _m, _id: False
    return guard(mav) if guarded else mav


def heartbeat(mav: M.MAVLink) -> bytes:
    return bytes(M.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(mav))


def accepted(rx: M.MAVLink, frame: bytes) -> bool:
    rx.buf, rx.buf_index = bytearray(), 0
    try:
        msgs = rx.parse_buffer(frame) or []
    except M.MAVError:
        return False
    return any(m.get_type() == "HEARTBEAT" for m in msgs)


def forged_future_then_genuine(rx: M.MAVLink) -> bool:
    now = timestamp_now(int(time.time() * 1e6))
    genuine = sender(KEY, now)
    assert accepted(rx, heartbeat(genuine))
    forger = sender(WRONG, now + 10**11)  # 11 days ahead, the wrong key
    assert not accepted(rx, heartbeat(forger))
    return accepted(rx, heartbeat(genuine))


def test_plain_pymavlink_is_locked_out_by_one_forged_future_frame() -> None:
    assert forged_future_then_genuine(receiver(guarded=False)) is False


def test_the_guard_keeps_genuine_frames_after_a_forged_future_frame() -> None:
    assert forged_future_then_genuine(receiver(guarded=True)) is True


def test_the_guard_still_rejects_replays_old_streams_and_wrong_keys() -> None:
    rx = receiver(guarded=True)
    now = rx.signing.timestamp
    tx = sender(KEY, now)
    frame = heartbeat(tx)
    assert accepted(rx, frame)
    assert not accepted(rx, frame)  # the same frame again: a replay
    assert accepted(rx, heartbeat(tx))  # the next one is newer
    assert not accepted(rx, heartbeat(sender(KEY, now - 7_000_000, sysid=7)))  # 70 s old
    assert not accepted(rx, heartbeat(sender(WRONG, now + 100, sysid=8)))
    unsigned = M.MAVLink(None, srcSystem=9, srcComponent=1)
    assert not accepted(rx, heartbeat(unsigned))


@settings(max_examples=200, deadline=None)
@given(st.binary(min_size=20, max_size=80), st.binary(min_size=32, max_size=32))
def test_signature_ok_matches_the_spec(body: bytes, key: bytes) -> None:
    import hashlib

    signed = body + hashlib.sha256(key + body).digest()[:6]
    assert signature_ok(key, signed)
    assert not signature_ok(key, body + bytes(6)) or hashlib.sha256(key + body).digest()[
        :6
    ] == bytes(6)


def test_a_signed_vehicle_is_not_locked_out_by_a_forged_future_frame() -> None:
    """vehicle_sim with a key: an attacker without it sends a SET_MODE command stamped far in
    the future on the station's own stream (link 0, sysid 255, compid 190); the station's
    genuine commands are still obeyed afterwards, and the forgery is counted."""
    with spawn_vehicles(count=1, extra_args=["--signing-key", KEY.hex()]) as sim:
        conn = sim.connect(0)
        conn.setup_signing(KEY, sign_outgoing=True)
        guard(conn.mav)
        wait_message(conn, "HEARTBEAT")
        forger = sender(WRONG, conn.mav.signing.timestamp + 10**11)
        forged = M.MAVLink_command_long_message(
            1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 4, 3, 0, 0, 0, 0).pack(forger)
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        raw.sendto(forged, (HOST, sim.ports[0]))
        raw.close()
        time.sleep(0.2)
        conn.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 3, 0, 0, 0, 0, 0)
        ack = wait_message(conn, "COMMAND_ACK")
        assert ack.command == M.MAV_CMD_DO_SET_MODE and ack.result == M.MAV_RESULT_ACCEPTED
        status = wait_message(conn, "SYS_STATUS")
        assert status.errors_count1 >= 1  # the forged frame, counted as rejected


if __name__ == "__main__":
    pytest.main([__file__])
