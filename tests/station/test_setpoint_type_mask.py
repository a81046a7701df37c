"""The SET_ATTITUDE_TARGET type_mask each autopilot profile is sent, read back from the wire: a
real UDP socket stands in for the vehicle and pymavlink parses what the station sent, in real
time (one message a tick) and in lockstep (the setpoint beside its grant)."""

from __future__ import annotations

import socket
from collections.abc import Iterator

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs.autopilots.profiles import ArduPilot, AutopilotProfile, Px4, VehicleSim, make_profile
from gcs.control.formation import FormationGraph
from gcs.control.laws import PAPER_GAINS, LeaderTracking
from gcs.control.mapping import AttitudeTarget
from gcs.control.trajectory import Hover
from gcs.link.network import Network
from gcs.station.config import StationConfig
from gcs.station.station import Station

ROLL, PITCH, YAW = (mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE,
                    mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE,
                    mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)
THRUST_BITS = (mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
               | mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE | 32)  # 32: THRUST_BODY_SET
TARGET = AttitudeTarget(q=np.array([0.99, 0.1, -0.05, 0.02]) / np.linalg.norm([0.99, 0.1, -0.05,
                                                                               0.02]),
                        body_rates=np.array([0.01, -0.02, 0.03]), thrust=0.55, roll=0.0,
                        pitch=0.0, yaw=0.0)

# profile as the runner makes it -> the mask its autopilot's source asks for
CASES = [
    (("px4", False), ROLL | PITCH),  # PX4 v1.16: roll/pitch rates would be a rate setpoint
    (("px4", True), 0),  # vehicle_sim: all three rates are its attitude loop's feed-forward
    (("ardupilot", False), 0),  # ArduCopter: all three rates as input_quaternion feed-forward
]


@pytest.fixture
def vehicle() -> Iterator[socket.socket]:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(2.0)
    try:
        yield sock
    finally:
        sock.close()


def station(vehicle: socket.socket, profile: AutopilotProfile, clock: str) -> Station:
    """A one-vehicle station whose link sends to ``vehicle``, its tick's target set."""
    net = Network({1: f"udpout:127.0.0.1:{vehicle.getsockname()[1]}"})
    graph = FormationGraph.tree(1, {})
    st = Station(StationConfig(clock=clock), graph, {1: LeaderTracking(Hover(), PAPER_GAINS)},
                 net, profile)
    st.control.targets = {1: TARGET}
    return st


def received(vehicle: socket.socket) -> list[mavlink.MAVLink_message]:
    return mavlink.MAVLink(None).parse_buffer(vehicle.recv(65535)) or []


def check_setpoint(msg: mavlink.MAVLink_message, mask: int) -> None:
    assert msg.get_type() == "SET_ATTITUDE_TARGET"
    assert (msg.target_system, msg.target_component, msg.type_mask) == (1, 1, mask)
    # the fields stay filled whatever the mask: the receiver decides what it uses
    assert np.allclose(msg.q, TARGET.q, atol=1e-7)
    assert np.allclose([msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate],
                       TARGET.body_rates, atol=1e-7)
    assert abs(msg.thrust - TARGET.thrust) < 1e-7


@pytest.mark.parametrize(("made", "mask"), CASES)
def test_realtime_setpoint_carries_the_profiles_type_mask(
        vehicle: socket.socket, made: tuple[str, bool], mask: int) -> None:
    name, is_sim = made
    st = station(vehicle, make_profile(name, vehicle_sim=is_sim), "realtime")
    try:
        st.send()
        [msg] = received(vehicle)
        check_setpoint(msg, mask)
    finally:
        st.net.close()


@pytest.mark.parametrize(("made", "mask"), CASES)
def test_lockstep_setpoint_beside_its_grant_carries_the_profiles_type_mask(
        vehicle: socket.socket, made: tuple[str, bool], mask: int) -> None:
    name, is_sim = made
    st = station(vehicle, make_profile(name, vehicle_sim=is_sim), "lockstep")
    try:
        assert st.lockstep is not None
        st.send_and_grant(st.lockstep)
        sp, grant = received(vehicle)
        check_setpoint(sp, mask)
        assert grant.get_type() == "SYSTEM_TIME"
    finally:
        st.net.close()


def test_the_masks_keep_attitude_and_thrust_and_the_rates_all_or_none_where_required() -> None:
    """Every profile uses the attitude and the collective thrust (never THROTTLE_IGNORE,
    ATTITUDE_IGNORE or THRUST_BODY_SET); ArduPilot holds on a mix of rate bits, vehicle_sim
    drops all its rates on any one of them, so theirs are 0; PX4 keeps its yaw-rate
    feed-forward (bit 4 clear) and drops roll and pitch together (its rate setpoint is
    published only when both are clear)."""
    assert Px4.attitude_type_mask == ROLL | PITCH
    assert VehicleSim.attitude_type_mask == 0 and ArduPilot.attitude_type_mask == 0
    for cls in (Px4, VehicleSim, ArduPilot):
        assert cls.attitude_type_mask & THRUST_BITS == 0
    assert isinstance(make_profile("px4", vehicle_sim=True), VehicleSim)
    assert type(make_profile("px4")) is Px4
    # vehicle_sim's flag changes nothing but PX4's profile
    assert type(make_profile("ardupilot", vehicle_sim=True)) is ArduPilot
