"""The motion-capture bridge for PX4 SIH (gcs.sitl.px4_mocap), against a UDP peer playing PX4's SIH
display link: the EKF origin first, then every ground-truth sample answered with a pose."""

from __future__ import annotations

import socket
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs.sitl.px4_mocap import MocapBridge, display_ports
from mavwire.geodesy import ned_to_geodetic

HOME = (47.397742, 8.545594, 0.0)
SYSID = 9  # instance 8: ports 19458 (PX4) and 19418 (the bridge)


def _receive(sock: socket.socket, parser: mavlink.MAVLink, kind: str, timeout: float = 3.0
             ) -> mavlink.MAVLink_message:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            data = sock.recv(2048)
        except TimeoutError:
            continue
        for msg in parser.parse_buffer(data) or []:
            if msg.get_type() == kind:
                return msg
    raise AssertionError(f"no {kind} from the bridge")


def test_the_bridge_sets_the_origin_then_answers_the_truth_with_a_pose() -> None:
    local, remote = display_ports(SYSID - 1)
    px4 = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    px4.bind(("127.0.0.1", local))
    px4.settimeout(0.2)
    codec = mavlink.MAVLink(None, srcSystem=SYSID, srcComponent=1)
    parser = mavlink.MAVLink(None)
    bridge = MocapBridge({SYSID: HOME})
    bridge.start()
    try:
        # the truth 1.5 m up, 2 m north and 3 m east of home, moving
        lat, lon, alt = (float(x) for x in np.ravel(ned_to_geodetic([2.0, 3.0, -1.5], *HOME)))
        truth = mavlink.MAVLink_hil_state_quaternion_message(
            123456, [0.9238795, 0.0, 0.0, 0.3826834], 0.1, -0.2, 0.3,
            round(lat * 1e7), round(lon * 1e7), round(alt * 1000), 50, -40, 10, 0, 0, 0, 0, 0)
        px4.sendto(truth.pack(codec), ("127.0.0.1", remote))
        asked = _receive(px4, parser, "COMMAND_LONG")  # the truth at 50 Hz
        assert asked.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
        assert asked.param1 == mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION
        assert asked.param2 == 20000
        origin = _receive(px4, parser, "SET_GPS_GLOBAL_ORIGIN")
        assert (origin.latitude, origin.longitude, origin.altitude) == (473977420, 85455940, 0)
        # no pose before PX4 reports the origin
        px4.sendto(truth.pack(codec), ("127.0.0.1", remote))
        time.sleep(0.3)
        assert bridge.poses() == {SYSID: 0}
        px4.sendto(mavlink.MAVLink_gps_global_origin_message(
            473977420, 85455940, 0, 0).pack(codec), ("127.0.0.1", remote))
        px4.sendto(truth.pack(codec), ("127.0.0.1", remote))
        pose = _receive(px4, parser, "ODOMETRY")
    finally:
        bridge.stop()
        px4.close()
    assert pose.estimator_type == mavlink.MAV_ESTIMATOR_TYPE_VISION  # what PX4's EKF takes
    assert pose.frame_id == pose.child_frame_id == mavlink.MAV_FRAME_LOCAL_NED
    # the 1e-7 deg integers round to 5.6 mm north, 3.8 mm east; the altitude to 0.5 mm
    np.testing.assert_allclose([pose.x, pose.y, pose.z], [2.0, 3.0, -1.5], atol=6e-3)
    np.testing.assert_allclose([pose.vx, pose.vy, pose.vz], [0.5, -0.4, 0.1], atol=1e-6)
    np.testing.assert_allclose(pose.q, [0.9238795, 0.0, 0.0, 0.3826834], atol=1e-6)
    assert pose.time_usec == 123456
    assert bridge.origins_set() == [SYSID]
