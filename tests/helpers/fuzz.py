"""Bad input for the fuzz tests: values no field should be acted on with, a valid frame made
invalid in one of four ways, and a vehicle's parameter read back over MAVLink."""

from __future__ import annotations

import random
import struct
from typing import Any

from pymavlink.dialects.v20 import common as M

from tests.helpers.simproc import wait_message

NAN, INF = float("nan"), float("inf")
ABSURD = [NAN, INF, -INF, 1e38, -1e38, 0.0, -0.0]
"""Values no field should be acted on with (the first five: no parameter either; 0 is a
legal value of some)."""


def garbage(rng: random.Random, valid: bytes) -> tuple[bytes, str]:
    """``valid`` made invalid at random: random bytes, truncated, a bad CRC or a length that
    lies; the bytes and the kind."""
    kind = rng.randrange(4)
    if kind == 0:
        return rng.randbytes(rng.randrange(1, 300)), "random"
    if kind == 1:
        return valid[: rng.randrange(1, len(valid))], "truncated"
    if kind == 2:
        broken = bytearray(valid)
        broken[-1] ^= 1 + rng.randrange(255)  # CRC high byte
        return bytes(broken), "bad_crc"
    # a valid header with a length that lies
    broken = bytearray(valid)
    broken[1] = rng.randrange(256)
    return bytes(broken), "bad_length"


def _param(conn: Any, name: bytes) -> float:
    """Vehicle 1's parameter ``name`` read over ``conn`` (PX4's integers decoded bytewise)."""
    conn.mav.param_request_read_send(1, 1, name, -1)
    msg = wait_message(conn, "PARAM_VALUE", 2.0, lambda m: m.param_id == name.decode())
    if msg.param_type == M.MAV_PARAM_TYPE_INT32:  # PX4 carries integers bytewise
        return float(struct.unpack("<i", struct.pack("<f", msg.param_value))[0])
    return msg.param_value
