"""The station's MAVLink network against a real simulated vehicle over loopback UDP."""

from __future__ import annotations

import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs.autopilots import Px4
from gcs.link import LinkError, Network, decode_param, encode_param
from gcs.sitl import free_port_range
from tests.simproc import spawn_vehicles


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
