"""The lockstep master's grant on the wire: each vehicle's setpoint and its grant in one
datagram, read back from a real UDP socket with pymavlink's parser."""

from __future__ import annotations

import socket

from pymavlink.dialects.v20 import common as mavlink

from gcs.link.network import Network
from gcs.station.lockstep import LOCKSTEP_EPOCH_US, LockstepClock


def test_a_setpoint_and_its_grant_share_one_datagram() -> None:
    vehicles = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2)]
    for sock in vehicles:
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(2.0)
    net = Network({s + 1: f"udpout:127.0.0.1:{sock.getsockname()[1]}"
                   for s, sock in enumerate(vehicles)})
    try:
        clock = LockstepClock(net, 20, 1.0, 1.0, lambda: False, lambda lost: None)
        setpoint = (40, 1, 1, 0, [0.99, 0.1, 0.0, 0.0], 0.01, -0.02, 0.03, 0.55)
        clock.send(60, {1: setpoint})  # vehicle 2 is held: its grant alone
        parser = mavlink.MAVLink(None)
        first = parser.parse_buffer(vehicles[0].recv(65535))
        assert [m.get_type() for m in first] == ["SET_ATTITUDE_TARGET", "SYSTEM_TIME"]
        sp, grant = first
        assert (sp.time_boot_ms, sp.target_system, sp.type_mask) == (40, 1, 0)
        assert abs(sp.thrust - 0.55) < 1e-7 and abs(sp.q[1] - 0.1) < 1e-7
        assert (grant.time_boot_ms, grant.time_unix_usec) == (60, LOCKSTEP_EPOCH_US + 60_000)
        second = parser.parse_buffer(vehicles[1].recv(65535))
        assert [m.get_type() for m in second] == ["SYSTEM_TIME"]
        assert clock.granted_ms == 60 and clock.next_grant() == 80
    finally:
        net.close()
        for sock in vehicles:
            sock.close()
