"""Bad input on the wire: a vehicle survives random bytes, truncated frames, bad CRCs, valid
frames with absurd values and floods on its UDP port, with no crash and no change of state,
and counts what it dropped. A few thousand datagrams here; 100,000 with --runslow."""

from __future__ import annotations

import os
import random
import socket
import time

os.environ.setdefault("MAVLINK20", "1")

import pytest
from pymavlink.dialects.v20 import common as M

from tests.helpers.fuzz import ABSURD, NAN, _param, garbage
from tests.helpers.simproc import HOST, spawn_vehicles, wait_message


def _station_codec(rng: random.Random) -> M.MAVLink:
    mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
    mav.seq = rng.randrange(256)
    return mav


def absurd_frames(rng: random.Random, mav: M.MAVLink) -> bytes:
    """A valid frame for vehicle 1 whose values no vehicle should act on."""
    kind = rng.randrange(4)
    if kind == 0:  # a setpoint with NaN/inf/huge values or a non-unit quaternion
        q = [rng.choice([*ABSURD, rng.uniform(-3, 3)]) for _ in range(4)]
        msg = M.MAVLink_set_attitude_target_message(
            rng.randrange(2**32), 1, 1, rng.randrange(256), q,
            rng.choice(ABSURD), rng.choice(ABSURD), rng.choice(ABSURD), rng.choice(ABSURD))
    elif kind == 1:  # a command nobody defined, with absurd parameters
        cmd = rng.randrange(40000, 65535)
        msg = M.MAVLink_command_long_message(
            1, 1, cmd, rng.randrange(256), *(rng.choice(ABSURD) for _ in range(7)))
    elif kind == 2:  # a parameter set to a non-finite or out-of-range value
        name = rng.choice([b"MPC_THR_HOVER", b"COM_OF_LOSS_T", b"SIM_MASS", b"NO_SUCH_PARAM"])
        msg = M.MAVLink_param_set_message(1, 1, name, rng.choice(ABSURD[:5]), 9)
    else:  # arm/mode commands with NaN where a number must be
        cmd = rng.choice([M.MAV_CMD_COMPONENT_ARM_DISARM, M.MAV_CMD_DO_SET_MODE,
                          M.MAV_CMD_SET_MESSAGE_INTERVAL])
        msg = M.MAVLink_command_long_message(1, 1, cmd, 0, NAN, NAN, NAN, 0, 0, 0, 0)
    return bytes(msg.pack(mav))


def _state(conn) -> tuple[int, int, float, float, tuple[float, float, float]]:
    hb = wait_message(conn, "HEARTBEAT", 3.0, lambda m: m.get_srcComponent() == 1)
    lp = wait_message(conn, "LOCAL_POSITION_NED")
    return (hb.base_mode, hb.custom_mode, _param(conn, b"MPC_THR_HOVER"),
            _param(conn, b"COM_OF_LOSS_T"), (round(lp.x, 3), round(lp.y, 3), round(lp.z, 3)))


@pytest.mark.parametrize("count", [pytest.param(4000, id="ci"),
                                   pytest.param(100_000, id="long", marks=pytest.mark.slow)])
def test_a_vehicle_survives_bad_datagrams_unchanged(count: int) -> None:
    rng = random.Random(20261216)
    with spawn_vehicles(count=1) as sim:
        conn = sim.connect(0)
        before = _state(conn)
        errors_before = _param(conn, b"SIM_RX_BAD")
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        raw.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
        mav = _station_codec(rng)
        sent_bad = 0
        t0 = time.monotonic()
        for k in range(count):
            valid = absurd_frames(rng, mav)
            if rng.random() < 0.7:
                data, _ = garbage(rng, valid)
                sent_bad += 1
            else:
                data = valid
            raw.sendto(data, (HOST, sim.ports[0]))
            if k % 200 == 199:
                time.sleep(0.01)  # a flood, but one the kernel's buffer can hold
        flood_s = time.monotonic() - t0
        raw.close()
        time.sleep(0.5)
        assert sim.process.poll() is None, "the simulator died"
        after = _state(conn)
        assert after == before
        errors = _param(conn, b"SIM_RX_BAD") - errors_before
        print(f"{count} datagrams in {flood_s:.1f} s; {sent_bad} malformed; "
              f"{count - sent_bad} valid but absurd; rejected input grew by {errors:.0f}")
        # every datagram is dropped and counted (one datagram may hold several bad frames;
        # a few may be lost in the kernel's buffer under the flood)
        assert errors >= 0.95 * count
