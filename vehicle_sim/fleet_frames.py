"""The fleet's stream telemetry, framed in one compiled pass.

ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED and HIGHRES_IMU (50 Hz), ATTITUDE_TARGET and
GLOBAL_POSITION_INT (10 Hz) and EXTENDED_SYS_STATE (5 Hz) are consecutive streams and most of
what the simulator sends; with the lockstep acknowledgement (SYSTEM_TIME) that ends a step's
datagram they are nine of every ten frames. Built one by one in Python they cost a few µs each,
more than the physics; :func:`hot_frames` computes their field values and frames them, for
every vehicle that has them due, as one block of consecutive frames per vehicle. It is the
compiled twin of the ``telemetry`` builders of these messages and of ``codec.FrameEncoder``
(the conversions are `telemetry_kernel`'s, shared with the builders): ``tests/
test_vehicle_fleet_frames.py`` checks the blocks equal, byte for byte, what those give. Message
layouts (field order, types, offsets, CRC extra, id) are read from pymavlink's generated
classes (:class:`FrameTables`), not written here.
"""

from __future__ import annotations

import math
import re

import numba
import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from mavwire.jit_cache import disk_cache_available
from vehicle_sim.telemetry_kernel import attitude_row, geodetic_row, target_row

M = mavlink
HOT_IDS = (M.MAVLINK_MSG_ID_ATTITUDE, M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
           M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, M.MAVLINK_MSG_ID_HIGHRES_IMU,
           M.MAVLINK_MSG_ID_ATTITUDE_TARGET, M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
           M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT)
"""The streams framed here, in the order of their bits in a due mask (and of the streams)."""
ACK_BIT = len(HOT_IDS)
"""The due-mask bit of a SYSTEM_TIME (the lockstep acknowledgement) after a vehicle's block."""
BLOCK_IDS = (*HOT_IDS, M.MAVLINK_MSG_ID_SYSTEM_TIME)
_KINDS = "BbHhIiQqfd"  # struct codes -> kind numbers 0..9
_SIZES = (1, 1, 2, 2, 4, 4, 8, 8, 4, 8)
_MAX_ITEMS = 16
_CACHE = disk_cache_available(__file__)  # on-disk compiled code (mavwire.jit_cache)


class FrameTables:
    """Wire layouts of messages as arrays for compiled framing: per message t and payload item
    j (in wire order), its struct kind, byte offset and index in the message's field values
    flattened in constructor order (arrays spread over their elements)."""

    def __init__(self, msg_ids: tuple[int, ...]) -> None:
        t = len(msg_ids)
        self.kind = np.zeros((t, _MAX_ITEMS), np.int64)
        self.offset = np.zeros((t, _MAX_ITEMS), np.int64)
        self.source = np.zeros((t, _MAX_ITEMS), np.int64)
        self.items = np.zeros(t, np.int64)
        self.size = np.zeros(t, np.int64)
        self.msg_id = np.array(msg_ids, np.int64)
        self.crc_extra = np.zeros(t, np.int64)
        for m, msg_id in enumerate(msg_ids):
            cls = mavlink.mavlink_map[msg_id]
            kinds = [c for count, c in re.findall(r"(\d*)([a-zA-Z])", cls.unpacker.format)
                     for _ in range(int(count or 1))]
            if "s" in kinds or len(kinds) > _MAX_ITEMS:
                raise ValueError(f"{cls.msgname}: not a numeric message of at most "
                                 f"{_MAX_ITEMS} items")
            wire = list(cls.ordered_fieldnames)
            length = {name: cls.lengths[j] for j, name in enumerate(wire)}
            start, flat = {}, 0
            for name in cls.fieldnames:
                start[name] = flat
                flat += length[name]
            sources = [start[name] + e for name in wire for e in range(length[name])]
            at = 0
            for j, c in enumerate(kinds):
                k = _KINDS.index(c)
                self.kind[m, j], self.offset[m, j], self.source[m, j] = k, at, sources[j]
                at += _SIZES[k]
            self.items[m] = len(kinds)
            self.size[m] = at
            assert at == cls.unpacker.size
            self.crc_extra[m] = cls.crc_extra
        self.layout = np.ascontiguousarray(np.stack([self.kind, self.offset, self.source], 1))
        """(T, 3, MAX_ITEMS): kind, offset, source, packed for the compiled framing."""
        self.header = np.ascontiguousarray(
            np.stack([self.items, self.size, self.msg_id, self.crc_extra], 1))
        """(T, 4): items, payload size, message id, CRC extra, packed likewise."""


TABLES = FrameTables(BLOCK_IDS)


@numba.njit(cache=_CACHE)
def _crc_step(crc: int | np.int64, byte: int | np.int64) -> int | np.int64:
    tmp = (byte ^ (crc & 0xFF)) & 0xFF
    tmp = (tmp ^ (tmp << 4)) & 0xFF
    return ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF


@numba.njit(cache=_CACHE)
def _frame(buf: np.ndarray, pos: int | np.int64, values: np.ndarray, m: int, layout: np.ndarray,
           header: np.ndarray, seq: int, sysid: int, compid: int, payload: np.ndarray,
           f4: np.ndarray, u4: np.ndarray, f8: np.ndarray, u8: np.ndarray) -> int:
    """Write message ``m``'s frame of ``values`` at ``buf[pos:]`` (``FrameTables.layout`` and
    ``.header``); the position after it."""
    n = header[m, 1]
    payload[:n] = 0
    for j in range(header[m, 0]):
        v = values[layout[m, 2, j]]
        k = layout[m, 0, j]
        at = layout[m, 1, j]
        if k == 8:  # float32, rounded to nearest as struct.pack does
            f4[0] = v
            bits = np.int64(u4[0])
            width = 4
        elif k == 9:
            f8[0] = v
            bits = np.int64(u8[0])
            width = 8
        else:
            bits = np.int64(v)  # whole numbers; two's complement below for the signed kinds
            width = 1 << (k // 2)  # B b: 1, H h: 2, I i: 4, Q q: 8
        for b in range(width):
            payload[at + b] = (bits >> (8 * b)) & 0xFF
    plen = n
    while plen > 1 and payload[plen - 1] == 0:  # MAVLink 2 cuts trailing zeros
        plen -= 1
    ident = header[m, 2]
    buf[pos] = 0xFD
    buf[pos + 1] = plen
    buf[pos + 2] = 0
    buf[pos + 3] = 0
    buf[pos + 4] = seq & 0xFF
    buf[pos + 5] = sysid
    buf[pos + 6] = compid
    buf[pos + 7] = ident & 0xFF
    buf[pos + 8] = (ident >> 8) & 0xFF
    buf[pos + 9] = (ident >> 16) & 0xFF
    for b in range(plen):
        buf[pos + 10 + b] = payload[b]
    # int64 throughout, never a literal: numba compiles a call with a constant argument
    # (Literal[int]) or a uint8 one as a specialization of its own
    crc: int | np.int64 = np.int64(0xFFFF)
    for b in range(pos + 1, pos + 10 + plen):
        crc = _crc_step(crc, np.int64(buf[b]))
    crc = _crc_step(crc, header[m, 3])
    buf[pos + 10 + plen] = crc & 0xFF
    buf[pos + 11 + plen] = crc >> 8
    return pos + 12 + plen


@numba.njit(cache=_CACHE)
def hot_frames(
    per_vehicle: np.ndarray, compid: int, time_boot_ms: int, time_usec: int,
    quaternion: np.ndarray, rates: np.ndarray, position: np.ndarray, velocity: np.ndarray,
    specific_force: np.ndarray, local_map: np.ndarray, local_offset: np.ndarray,
    origin_alt: np.ndarray, target_eta: np.ndarray, target_eta_dot: np.ndarray,
    target_thrust: np.ndarray, field_ned: np.ndarray, temperature: float,
    ned_to_ecef: np.ndarray, home_ecef: np.ndarray, wgs84: np.ndarray, layout: np.ndarray,
    header: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(bytes, ends): vehicle i's block of frames is ``bytes[ends[i]:ends[i + 1]]``.

    ``per_vehicle`` (7, n) rows: the due bits, the first sequence number, the system id,
    EXTENDED_SYS_STATE's landed_state, the acknowledgement's time_unix_usec and time_boot_ms,
    the origin's altitude mm. Due bit b < ACK_BIT selects stream ``HOT_IDS[b]``, bit ACK_BIT a
    SYSTEM_TIME after them; framed in that order. The rest as the telemetry Snapshot holds
    them: quaternions (w, x, y, z) FRD -> NED, body rates rad/s, world NED position m and
    velocity m/s, accelerometer FRD m/s^2, each vehicle's map to its local NED (local = A p +
    b: ``local_map`` (n, 3, 3), ``local_offset`` (n, 3)) and origin altitude m, the tracked
    attitude, its rates and thrust, the earth field NED gauss, the world frame's tangent plane
    (``geodetic_row``), WGS-84 (a, b, e^2, e'^2, f) and the ``FrameTables`` arrays."""
    due = per_vehicle[0]
    seq0 = per_vehicle[1]
    sysid = per_vehicle[2]
    landed_state = per_vehicle[3]
    ack_unix = per_vehicle[4]
    ack_ms = per_vehicle[5]
    origin_alt_mm = per_vehicle[6]
    size = header[:, 1]
    n = due.shape[0]
    count = 0
    for i in range(n):
        for b in range(ACK_BIT + 1):
            count += (due[i] >> b) & 1
    buf = np.empty(count * (12 + size.max()), np.uint8)
    ends = np.zeros(n + 1, np.int64)
    payload = np.empty(size.max(), np.uint8)
    f4 = np.empty(1, np.float32)
    u4 = f4.view(np.uint32)
    f8 = np.empty(1, np.float64)
    u8 = f8.view(np.uint64)
    values = np.zeros(_MAX_ITEMS)
    att = np.empty(6)
    target = np.empty(7)
    geo = np.empty(3)
    local_p = np.empty(3)
    local_v = np.empty(3)
    # not a literal 0: `_frame` is then compiled once (its crc likewise)
    pos: int | np.int64 = np.int64(0)
    for i in range(n):
        seq = seq0[i]
        if due[i]:
            attitude_row(att, quaternion[i, 0], quaternion[i, 1], quaternion[i, 2],
                         quaternion[i, 3], field_ned[0], field_ned[1], field_ned[2])
            p, q, r = rates[i, 0], rates[i, 1], rates[i, 2]
            # VehicleOrigins' maps, summed in the order numpy's einsum sums them here
            # ((x + z) + y), so that the local position and velocity are its own to the bit.
            for j in range(3):
                a = local_map[i, j]
                local_v[j] = (a[0] * velocity[i, 0] + a[2] * velocity[i, 2]) + a[1] * velocity[i, 1]
                local_p[j] = ((a[0] * position[i, 0] + a[2] * position[i, 2])
                              + a[1] * position[i, 1]) + local_offset[i, j]
            for b in range(ACK_BIT + 1):
                if not (due[i] >> b) & 1:
                    continue
                values[:] = 0.0
                if b == 0:  # ATTITUDE
                    values[0] = time_boot_ms
                    values[1], values[2], values[3] = att[0], att[1], att[2]
                    values[4], values[5], values[6] = p, q, r
                elif b == 1:  # ATTITUDE_QUATERNION (repr_offset_q left zero)
                    values[0] = time_boot_ms
                    for j in range(4):
                        values[1 + j] = quaternion[i, j]
                    values[5], values[6], values[7] = p, q, r
                elif b == 2:  # LOCAL_POSITION_NED
                    values[0] = time_boot_ms
                    for j in range(3):
                        values[1 + j] = local_p[j]
                        values[4 + j] = local_v[j]
                elif b == 3:  # HIGHRES_IMU (telemetry._imu)
                    alt = origin_alt[i] - local_p[2]
                    values[0] = time_usec
                    for j in range(3):
                        values[1 + j] = specific_force[i, j]
                    values[4], values[5], values[6] = p, q, r
                    values[7], values[8], values[9] = att[3], att[4], att[5]
                    values[10] = 1013.25 * (1.0 - 2.25577e-5 * alt) ** 5.25588
                    values[11] = 0.0
                    values[12] = alt
                    values[13] = temperature
                    values[14] = 0x1FFF
                elif b == 4:  # ATTITUDE_TARGET (telemetry._target), type_mask 0
                    target_row(target, target_eta[i, 0], target_eta[i, 1], target_eta[i, 2],
                               target_eta_dot[i, 0], target_eta_dot[i, 1], target_eta_dot[i, 2])
                    values[0] = time_boot_ms
                    for j in range(7):
                        values[2 + j] = target[j]
                    values[9] = target_thrust[i]
                elif b == 5:  # EXTENDED_SYS_STATE: MAV_VTOL_STATE_UNDEFINED, landed_state
                    values[1] = landed_state[i]
                elif b == 6:  # GLOBAL_POSITION_INT (telemetry._gpi)
                    geodetic_row(geo, position[i, 0], position[i, 1], position[i, 2],
                                 ned_to_ecef, home_ecef, wgs84[0], wgs84[1], wgs84[2],
                                 wgs84[3], wgs84[4])
                    alt_mm = round(geo[2] * 1e3)
                    values[0] = time_boot_ms
                    values[1] = round(geo[0] * 1e7)
                    values[2] = round(geo[1] * 1e7)
                    values[3] = alt_mm
                    values[4] = alt_mm - origin_alt_mm[i]
                    for j in range(3):
                        values[5 + j] = round(local_v[j] * 100)
                    values[8] = round(math.degrees(att[2]) * 100.0) % 36000
                else:  # SYSTEM_TIME, the lockstep acknowledgement
                    values[0] = ack_unix[i]
                    values[1] = ack_ms[i]
                pos = _frame(buf, pos, values, b, layout, header, seq, sysid[i], compid, payload,
                             f4, u4, f8, u8)
                seq += 1
        ends[i + 1] = pos
    return buf[:pos], ends


Arrays3 = tuple[np.ndarray, np.ndarray, np.ndarray]
"""Three arrays of the fleet, as ``fleet_blocks`` takes them (see its docstring)."""
Arrays5 = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""Five arrays of the fleet, as ``fleet_blocks`` takes them (see its docstring)."""


def fleet_blocks(per_vehicle: np.ndarray, compid: int, time_boot_ms: int, time_usec: int,
                 state: Arrays5, origin: Arrays3, target: Arrays3, field_ned: np.ndarray,
                 temperature: float, tangent: Arrays3) -> tuple[bytes, list[int]]:
    """:func:`hot_frames` with the tables filled in, the frames as bytes and the block ends.
    ``state``: (quaternion, rates, position, velocity, specific force); ``origin``: (local map,
    local offset, altitude m); ``target``: (eta, eta', thrust); ``tangent``: (R, home ECEF,
    WGS-84 constants)."""
    buf, ends = hot_frames(per_vehicle, compid, time_boot_ms, time_usec, *state, *origin,
                           *target, field_ned, temperature, *tangent, TABLES.layout,
                           TABLES.header)
    return buf.tobytes(), ends.tolist()
