"""`gcs.link.network.Network.poll` over real UDP sockets: every datagram pending on every
link is read, one a link per round, each link's in the order they came."""

from __future__ import annotations

import socket
import time

from pymavlink.dialects.v20 import common as mavlink

from gcs.link.network import Network
from gcs.sitl.vehicle_sim import HOST, free_port_range


def _attitude(sysid: int, t_ms: int) -> bytes:
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
    return mavlink.MAVLink_attitude_message(t_ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0).pack(mav)


def test_every_pending_datagram_is_read_in_rounds_in_arrival_order_per_link() -> None:
    base = free_port_range(2)
    net = Network({1: f"udpin:{HOST}:{base}", 2: f"udpin:{HOST}:{base + 1}"})
    seen: list[tuple[int, int]] = []
    net.on_messages = lambda sysid, msgs: seen.extend((sysid, m.time_boot_ms) for m in msgs)
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as vehicle:
            for t_ms in (10, 20, 30):  # three datagrams for vehicle 1, one for vehicle 2
                vehicle.sendto(_attitude(1, t_ms), (HOST, base))
            vehicle.sendto(_attitude(2, 15), (HOST, base + 1))
            time.sleep(0.05)
            net.poll(0.5)
        assert seen == [(1, 10), (2, 15), (1, 20), (1, 30)]
        assert net.links[1].latest["ATTITUDE"].time_boot_ms == 30
        assert net.links[1].stats.rx == 3 and net.links[2].stats.rx == 1
    finally:
        net.close()
