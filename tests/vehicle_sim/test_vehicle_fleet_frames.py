"""The compiled fleet framing equals the telemetry builders framed by the codec, byte for byte."""

from __future__ import annotations

import numpy as np
from pymavlink.dialects.v20 import common as M

from mavwire.codec import FrameEncoder
from vehicle_sim.clock import StepTime
from vehicle_sim.fleet_frames import ACK_BIT, HOT_IDS, FrameTables, _frame
from vehicle_sim.messages import BUILDERS
from vehicle_sim.origins import DEFAULT_HOME, VehicleOrigins
from vehicle_sim.snapshot import CommandState, Snapshot


class _Autopilot:
    """What EXTENDED_SYS_STATE's builder asks of the autopilot: a given landed_state."""

    def __init__(self, state: int) -> None:
        self.state = state

    def landed_state(self, landed: bool) -> int:
        return self.state


class _Status:
    def __init__(self, state: int) -> None:
        self.autopilot = _Autopilot(state)
        self.rx = None


def test_fleet_blocks_equal_the_builders_frames() -> None:
    """Every combination of due streams (and the acknowledgement after them), shared and
    distinct origins, a few km around, level and tilted, with a tracked attitude (unwrapped
    yaw) and thrust."""
    rng = np.random.default_rng(4)
    n = 60
    state = np.zeros((n, 13))
    state[:, 0:3] = rng.uniform(-3000, 3000, (n, 3))
    state[:, 3:6] = rng.normal(size=(n, 3)) * 5.0
    state[:, 6:10] = rng.normal(size=(n, 4))
    state[:, 6:10] /= np.linalg.norm(state[:, 6:10], axis=1, keepdims=True)
    state[:, 10:13] = rng.normal(size=(n, 3))
    state[:3, 6:10] = [1.0, 0.0, 0.0, 0.0]  # level: +0.0 angles, zeros cut from payloads
    state[:3, 3:6] = state[:3, 10:13] = 0.0
    specific_force = rng.normal(size=(n, 3))
    command = CommandState(rng.normal(size=(n, 3)) * [0.3, 0.3, 9.0], rng.normal(size=(n, 3)),
                           rng.uniform(0, 1, n))
    ack = ACK_BIT
    for k, distinct in ((0, True), (1234, False), (987_654, True)):
        origins = VehicleOrigins(DEFAULT_HOME, state[:, 0:3] * [1, 1, 0], distinct=distinct)
        snap = Snapshot(k, StepTime(500), state[:, 0:3], state[:, 3:6], state[:, 6:10],
                        state[:, 10:13], specific_force, np.zeros(n, bool), origins, command)
        due = rng.integers(0, 1 << (ack + 1), n)
        seq0 = rng.integers(0, 256, n)
        sysid = rng.integers(1, 255, n)
        landed_state = rng.integers(0, 5, n)
        unix = rng.integers(0, 2**53, n)
        t_ms = rng.integers(0, 2**32, n)
        data, ends = snap.hot_blocks(due.tolist(), seq0.tolist(), sysid.tolist(), 1,
                                     landed_state.tolist(), (unix.tolist(), t_ms.tolist()))
        for i in range(n):
            expected = b""
            seq = int(seq0[i])
            for b, msg_id in enumerate((*HOT_IDS, M.MAVLINK_MSG_ID_SYSTEM_TIME)):
                if due[i] >> b & 1:
                    if b == ack:
                        fields = (int(unix[i]), int(t_ms[i]))
                    else:
                        fields = BUILDERS[msg_id](snap, i, _Status(int(landed_state[i])))
                    expected += FrameEncoder(M.mavlink_map[msg_id]).frame(
                        seq % 256, int(sysid[i]), 1, fields)
                    seq += 1
            assert data[ends[i]:ends[i + 1]] == expected, (k, i, int(due[i]))


def test_tables_follow_pymavlinks_layouts() -> None:
    """Every numeric message of the dialect frames as pymavlink packs it (whole numbers up
    to 2^53, which the float64 values carry exactly)."""
    rng = np.random.default_rng(8)
    mav = M.MAVLink(None, srcSystem=9, srcComponent=1)
    limits = {"int8_t": 2**7, "uint8_t": 2**8, "int16_t": 2**15, "uint16_t": 2**16,
              "int32_t": 2**31, "uint32_t": 2**32, "int64_t": 2**53, "uint64_t": 2**53}
    checked = 0
    for msg_id, cls in sorted(M.mavlink_map.items()):
        try:
            tables = FrameTables((msg_id,))
        except ValueError:
            continue  # strings or more than 16 items: not for this path
        fields, flat = [], []
        for i, kind in enumerate(cls.fieldtypes):
            length = cls.array_lengths[cls.orders[i]] or 1
            if kind in ("float", "double"):
                vals = [float(np.float32(v)) for v in rng.uniform(-1e3, 1e3, length)]
            else:
                top = limits[kind]
                low = -top if kind.startswith("int") else 0
                hi = top if kind.startswith("int") else top - 1
                vals = [int(v) for v in rng.integers(low, hi, length)]
            vals = [0 * v if rng.random() < 0.3 else v for v in vals]
            fields.append(vals if cls.array_lengths[cls.orders[i]] else vals[0])
            flat += vals
        values = np.array(flat, dtype=float)
        buf = np.zeros(12 + 255, np.uint8)
        payload = np.zeros(255, np.uint8)
        f4 = np.zeros(1, np.float32)
        f8 = np.zeros(1, np.float64)
        end = _frame(buf, 0, values, 0, tables.layout, tables.header, 77, 9, 1, payload, f4,
                     f4.view(np.uint32), f8, f8.view(np.uint64))
        mav.seq = 77
        assert buf[:end].tobytes() == cls(*fields).pack(mav), cls.msgname
        checked += 1
    assert checked > 100
