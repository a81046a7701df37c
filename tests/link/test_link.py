"""The station's MAVLink network against a real simulated vehicle over loopback UDP."""

from __future__ import annotations

import contextlib
import socket
import time
from collections.abc import Sequence

import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs.autopilots.profiles import Px4
from gcs.link.network import LinkError, Network, VehicleLink, decode_param, encode_param
from gcs.sitl.vehicle_sim import free_port_range
from tests.helpers.simproc import spawn_vehicles


@pytest.fixture
def network():
    with spawn_vehicles(count=2, extra_args=["--sysids", "4,7"]) as sim:
        urls = {4: f"udpin:127.0.0.1:{sim.target_ports[0]}",
                7: f"udpin:127.0.0.1:{sim.target_ports[1]}"}
        net = Network(urls)
        try:
            net.discover(5.0)
            yield net, [4, 7]
        finally:
            net.close()


def test_parameters_read_and_set_with_px4_integer_encoding(network) -> None:
    net, sysids = network
    for sysid in sysids:
        assert net.param_read(sysid, "MAV_SYS_ID", bytewise=True) == sysid
        assert net.param_read(sysid, "MPC_THR_HOVER", bytewise=True) == pytest.approx(0.5, 1e-6)
    echoed = net.param_set(4, "COM_OF_LOSS_T", 2.5, mavlink.MAV_PARAM_TYPE_REAL32, True)
    assert echoed == pytest.approx(2.5)
    assert net.param_read(4, "COM_OF_LOSS_T", bytewise=True) == pytest.approx(2.5)
    assert net.param_read(7, "COM_OF_LOSS_T", bytewise=True) == pytest.approx(1.0)
    echoed = net.param_set(7, "COM_OBL_RC_ACT", 4, mavlink.MAV_PARAM_TYPE_INT32, True)
    assert echoed == 4
    with pytest.raises(LinkError, match=r"vehicle 4 .*NO_SUCH_PARAM"):
        net.param_read(4, "NO_SUCH_PARAM", bytewise=True, timeout=0.2, retries=1)


def test_commands_are_matched_to_their_acks(network) -> None:
    net, sysids = network
    results = net.command_long(sysids, 31999, [1, 2])  # no such command
    assert results == {s: mavlink.MAV_RESULT_UNSUPPORTED for s in sysids}
    with pytest.raises(LinkError, match=r"OFFBOARD refused by vehicle 4: .*TEMPORARILY_REJECTED"):
        Px4().engage(net, sysids)  # no setpoint stream yet
    net.request_message(sysids, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert net.wait_for(
        lambda: all("AUTOPILOT_VERSION" in net[s].latest for s in sysids), 2.0
    )
    caps = net[4].latest["AUTOPILOT_VERSION"].capabilities
    assert caps & mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    assert caps & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2


def test_telemetry_keeps_the_vehicle_timestamp(network) -> None:
    net, _ = network

    def running() -> bool:
        lp = net[4].latest.get("LOCAL_POSITION_NED")
        return lp is not None and lp.time_boot_ms > 2000

    assert net.wait_for(running, 8.0)
    first = net[4].latest["LOCAL_POSITION_NED"].time_boot_ms
    net.wait_for(lambda: False, 1.0)
    later = net[4].latest["LOCAL_POSITION_NED"].time_boot_ms
    assert 600 <= later - first <= 1400  # vehicle milliseconds, not station receive times
    assert net.stats()[4]["rx"] > 20 and net.stats()[4]["bad"] == 0


def test_discovery_names_every_silent_vehicle() -> None:
    a, b = free_port_range(1), free_port_range(1)
    net = Network({2: f"udpin:127.0.0.1:{a}", 5: f"udpin:127.0.0.1:{b}"})
    started = time.monotonic()
    try:
        with pytest.raises(LinkError) as err:
            net.discover(0.5)
    finally:
        net.close()
    assert time.monotonic() - started < 2.0
    assert str(err.value) == (f"no heartbeat within 0.5 s from: vehicle 2 at udpin:127.0.0.1:{a}, "
                              f"vehicle 5 at udpin:127.0.0.1:{b}")


def test_px4_integer_parameters_round_trip_bytewise() -> None:
    for value in (0, 1, 4, 255, 21196, -7):
        wire = encode_param(value, mavlink.MAV_PARAM_TYPE_INT32, True)
        assert decode_param(wire, mavlink.MAV_PARAM_TYPE_INT32, True) == value
    assert decode_param(0.37, mavlink.MAV_PARAM_TYPE_REAL32, True) == pytest.approx(0.37)


class FrameList:
    """A telemetry-log sink that keeps the frames."""

    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, frame: bytes, t_unix: float | None = None) -> None:
        self.frames.append(bytes(frame))

    def write_frames(self, frames: Sequence[bytes], t_unix: float | None = None) -> None:
        self.frames.extend(bytes(f) for f in frames)

    def held(self) -> contextlib.AbstractContextManager[None]:
        return contextlib.nullcontext()  # kept as they come: nothing to hold

    def release(self) -> None:
        pass


def _udp_pair() -> tuple[socket.socket, int]:
    """A raw UDP socket bound to a free loopback port, and that port."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(2.0)
    return sock, sock.getsockname()[1]


def _feed(fast: bool) -> tuple[VehicleLink, FrameList, list[str], list[bytes]]:
    """Crafted datagrams from vehicle 3 (and one from vehicle 9) into a station link."""
    port = free_port_range(1)
    sink = FrameList()
    link = VehicleLink(3, f"udpin:127.0.0.1:{port}", sink, fast=fast)
    tx = mavlink.MAVLink(None, srcSystem=3, srcComponent=1)
    other = mavlink.MAVLink(None, srcSystem=9, srcComponent=1)
    good = [
        mavlink.MAVLink_local_position_ned_message(1220, 1.0, 2.0, -3.0, 0.1, 0.2, 0.3),
        mavlink.MAVLink_attitude_message(1220, 0.1, -0.2, 0.3, 0.0, 0.0, 0.01),
        mavlink.MAVLink_highres_imu_message(1220000, 0.1, 0.2, -9.8, 0, 0, 0, 0, 0, 0, 1013.0,
                                            0, 488.0, 20.0, 7, 0),
        mavlink.MAVLink_statustext_message(6, b"Takeoff detected"),
        mavlink.MAVLink_heartbeat_message(2, 12, 129, 6 << 16, 4, 3),
        mavlink.MAVLink_system_time_message(1767225601220000, 1220),
    ]
    frames = [bytes(m.pack(tx)) for m in good]
    corrupt = bytearray(frames[0])
    corrupt[15] ^= 0x10
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        datagrams = [
            b"".join(frames[:4]),  # several frames, fast and not, in one datagram
            frames[4] + frames[5],
            bytes(mavlink.MAVLink_attitude_message(9, 9, 9, 9, 9, 9, 9).pack(other)),
            bytes(corrupt),
            frames[1][:-4],  # cut short
        ]
        for d in datagrams:
            sender.sendto(d, ("127.0.0.1", port))
        time.sleep(0.2)
        got = link.poll()
    finally:
        sender.close()
        link.close()
    return link, sink, [m.get_type() for m in got], frames


@pytest.mark.parametrize("fast", [True, False])
def test_a_link_keeps_counts_and_logs_what_pymavlink_would(fast: bool) -> None:
    link, sink, kinds, frames = _feed(fast)
    assert sorted(kinds) == sorted(["LOCAL_POSITION_NED", "ATTITUDE", "HIGHRES_IMU",
                                    "STATUSTEXT", "HEARTBEAT", "SYSTEM_TIME"])
    lp, att = link.latest["LOCAL_POSITION_NED"], link.latest["ATTITUDE"]
    assert (lp.time_boot_ms, lp.x, lp.z) == (1220, 1.0, -3.0)
    assert att.pitch == pytest.approx(-0.2) and att.time_boot_ms == 1220  # not vehicle 9's
    assert link.latest["HIGHRES_IMU"].zacc == pytest.approx(-9.8)
    assert link.latest["SYSTEM_TIME"].time_boot_ms == 1220
    assert link.latest["HEARTBEAT"].custom_mode == 6 << 16
    assert link.last_heartbeat_wall is not None and link.statustext == ["Takeoff detected"]
    # The bad CRC and the cut frame (each datagram is parsed on its own, either way); vehicle
    # 9's frame is well formed but foreign.
    assert link.stats.rx == 6 and link.stats.bad == 2 and link.stats.foreign == 1
    assert sorted(sink.frames) == sorted(frames)  # every frame of ours, as received


def test_fast_and_pymavlink_links_frame_the_same_bytes() -> None:
    rx, port = _udp_pair()
    sent: dict[bool, list[bytes]] = {}
    try:
        for fast in (True, False):
            sink = FrameList()
            link = VehicleLink(2, f"udpout:127.0.0.1:{port}", sink, fast=fast)
            try:
                link.send_attitude_target(4020, 2, 1, 0, [0.99, 0.01, -0.02, 0.1],
                                          0.01, -0.02, 0.03, 0.58)
                link.send_system_time(1767225604040000, 4040)
                link.send_attitude_target(4040, 2, 1, 7, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.0)
                sent[fast] = [rx.recv(300) for _ in range(3)]
                assert sink.frames == sent[fast] and link.stats.tx == 3
            finally:
                link.close()
    finally:
        rx.close()
    assert sent[True] == sent[False]
    parsed = mavlink.MAVLink(None, 1, 1).parse_buffer(b"".join(sent[True]))
    assert [m.get_type() for m in parsed] == ["SET_ATTITUDE_TARGET", "SYSTEM_TIME",
                                              "SET_ATTITUDE_TARGET"]
    assert [m.get_seq() for m in parsed] == [0, 1, 2]
    assert parsed[0].thrust == pytest.approx(0.58) and parsed[1].time_boot_ms == 4040


def _idle_setpoints(net: Network, sysids: list[int]) -> None:
    for s in sysids:
        net[s].send_attitude_target(0, s, 1, 0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.0)


def test_arming_temporarily_rejected_is_asked_again(network) -> None:
    """OFFBOARD engaged with a stream, then the stream stops (longer than COM_OF_LOSS_T): PX4's
    pre-arm check refuses with TEMPORARILY_REJECTED. The profile asks again ARM_RETRY_S
    later: with the stream back by then, both vehicles arm; without it, the refusal names
    each vehicle's reason after ARM_ATTEMPTS."""
    net, sysids = network
    profile = Px4()
    net.on_idle = lambda: _idle_setpoints(net, sysids)
    net.wait_for(lambda: False, 0.3)
    profile.engage(net, sysids)
    net.on_idle = None
    net.wait_for(lambda: False, 1.2)  # COM_OF_LOSS_T = 1 s without a setpoint
    start = time.monotonic()
    with pytest.raises(LinkError, match=r"arming refused 4 times by vehicle 4: Arming denied: "
                       r"no offboard setpoints, vehicle 7: Arming denied: no offboard"):
        profile.arm(net, sysids)
    assert (profile.ARM_ATTEMPTS - 0.5) * profile.ARM_RETRY_S < time.monotonic() - start < 5.0
    # the first answer is a refusal; the stream is back before the next request
    seen: list[int] = []

    def resume() -> None:
        if any(net[s].latest.get("COMMAND_ACK") is not None for s in sysids):
            seen.append(1)
            _idle_setpoints(net, sysids)

    for s in sysids:
        net[s].latest.pop("COMMAND_ACK", None)
    net.on_idle = resume
    lines: list[str] = []
    profile.report = lines.append
    profile.arm(net, sysids)
    assert seen and len(lines) == 1 and lines[0].endswith("; asking again"), lines
    net.on_idle = lambda: _idle_setpoints(net, sysids)
    profile.disarm(net, sysids, force=True)
