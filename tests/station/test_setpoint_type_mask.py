"""The SET_ATTITUDE_TARGET type_mask each autopilot profile is sent, read back from the wire: a
real UDP socket stands in for the vehicle and pymavlink parses what the station sent, in real
time (one message a tick) and in lockstep (the setpoint beside its grant)."""

from __future__ import annotations

import socket
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs.autopilots.profiles import ArduPilot, AutopilotProfile, Px4, VehicleSim, make_profile
from gcs.control.formation import FormationGraph
from gcs.control.laws import PAPER_GAINS, LeaderTracking
from gcs.control.mapping import AttitudeTarget
from gcs.control.trajectory import Hover
from gcs.link.network import Network
from gcs.run.missions import load_mission
from gcs.station.config import StationConfig
from gcs.station.station import Station
from tests.helpers.flight import MISSIONS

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


def sent_in_real_time(vehicle: socket.socket, profile: AutopilotProfile
                      ) -> mavlink.MAVLink_message:
    """The one message a real-time station with ``profile`` sends ``vehicle`` in a tick."""
    st = station(vehicle, profile, "realtime")
    try:
        st.send()
        [msg] = received(vehicle)
        return msg
    finally:
        st.net.close()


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
    check_setpoint(sent_in_real_time(vehicle, make_profile(name, vehicle_sim=is_sim)), mask)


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


@pytest.mark.parametrize(("made", "rate_mask", "mask"), [
    (("px4", False), 0, 0),  # PX4 with every rate: its rate setpoint as well (measured so)
    (("px4", False), 7, ROLL | PITCH | YAW),
    (("px4", True), 3, ROLL | PITCH),
    (("ardupilot", False), 4, YAW),
])
def test_a_missions_rate_mask_replaces_the_profiles_rate_bits_on_the_wire(
        vehicle: socket.socket, made: tuple[str, bool], rate_mask: int, mask: int) -> None:
    name, is_sim = made
    profile = make_profile(name, vehicle_sim=is_sim, rate_mask=rate_mask)
    check_setpoint(sent_in_real_time(vehicle, profile), mask)
    # the class keeps its own mask: other profiles of the same kind are not changed
    assert make_profile(name, vehicle_sim=is_sim).attitude_type_mask == dict(CASES)[made]


def test_a_mission_flies_with_its_rate_mask_on_the_wire(tmp_path: Path) -> None:
    """The paper mission (vehicle_sim, whose profile sends 0) with setpoint_rate_mask 3, one
    lockstep second: every setpoint in the tlog carries 3; the shipped mission has none."""
    from pymavlink import mavutil

    from tests.helpers.flight import fly, with_changes

    assert load_mission(MISSIONS / "paper_lemniscate.yaml").setpoint_rate_mask is None
    mission = with_changes(tmp_path, "paper_lemniscate.yaml", setpoint_rate_mask=3,
                           clock={"mode": "lockstep"})
    assert fly(mission, tmp_path / "run", "--duration", "1")["status"] == "finished"
    tlog = mavutil.mavlink_connection(str(tmp_path / "run" / "telemetry.tlog"))
    masks = set()
    while (msg := tlog.recv_match(type="SET_ATTITUDE_TARGET")) is not None:
        masks.add(msg.type_mask)
    assert masks == {ROLL | PITCH}
