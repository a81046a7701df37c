"""The fleet's sockets (vehicle_sim.fleet_sockets): datagrams reach what their socket was
registered with, in rounds of one per ready socket, and a poll told when to stop ends after
the round in which that became true."""

from __future__ import annotations

import socket
import time

import pytest

from vehicle_sim.errors import UsageError
from vehicle_sim.fleet_sockets import FleetSockets


class Inbox:
    """A receiver that keeps what it is handed."""

    def __init__(self) -> None:
        self.data: list[bytes] = []

    def receive(self, data: bytes) -> None:
        self.data.append(data)


def _fleet(n: int) -> tuple[FleetSockets, list[socket.socket], list[Inbox]]:
    sockets = FleetSockets()
    socks = [sockets.bind("127.0.0.1", 0) for _ in range(n)]
    inboxes = [Inbox() for _ in range(n)]
    for sock, inbox in zip(socks, inboxes, strict=True):
        sockets.watch(sock, inbox)
    return sockets, socks, inboxes


def _send(sender: socket.socket, sock: socket.socket, *payloads: bytes) -> None:
    for payload in payloads:
        sender.sendto(payload, sock.getsockname())
    time.sleep(0.05)  # delivered on loopback


def test_datagrams_reach_their_receivers_in_order() -> None:
    sockets, socks, inboxes = _fleet(2)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
        try:
            _send(sender, socks[0], b"a1", b"a2")
            _send(sender, socks[1], b"b1")
            assert sockets.wait(1.0)
            sockets.poll(0.0)
            assert inboxes[0].data == [b"a1", b"a2"]
            assert inboxes[1].data == [b"b1"]
            assert not sockets.wait(0.0)
        finally:
            sockets.close()


def test_a_poll_stops_after_the_round_that_satisfies_it() -> None:
    sockets, socks, inboxes = _fleet(2)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
        try:
            _send(sender, socks[0], b"a1", b"a2", b"a3")
            _send(sender, socks[1], b"b1")
            sockets.poll(1.0, until=lambda: bool(inboxes[1].data))
            # one round: one datagram from each ready socket, then the condition held
            assert inboxes[0].data == [b"a1"]
            assert inboxes[1].data == [b"b1"]
            sockets.poll(0.0)  # the rest is read by the next poll
            assert inboxes[0].data == [b"a1", b"a2", b"a3"]
        finally:
            sockets.close()


def test_a_poll_with_nothing_to_read_waits_its_timeout() -> None:
    sockets, _, inboxes = _fleet(1)
    try:
        t0 = time.monotonic()
        sockets.poll(0.05)
        assert time.monotonic() - t0 >= 0.045  # not before it is due (clock granularity aside)
        assert inboxes[0].data == []
    finally:
        sockets.close()


def test_a_port_in_use_is_a_usage_error_naming_it() -> None:
    sockets, socks, _ = _fleet(1)
    port = socks[0].getsockname()[1]
    other = FleetSockets()
    try:
        with pytest.raises(UsageError, match=f"127.0.0.1:{port}"):
            other.bind("127.0.0.1", port)
    finally:
        sockets.close()
        other.close()
