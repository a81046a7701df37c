"""The station's fast path equals pymavlink: records field for field, setpoint and grant frames
byte for byte; bad datagrams are counted, never raised."""

from __future__ import annotations

import math
import struct
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as M

from mavwire.codec import FrameEncoder, encoder
from mavwire.stream import STATION_TELEMETRY, TelemetryDecoder

INT_RANGES = {"int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767),
              "uint16_t": (0, 65535), "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1),
              "int64_t": (-2**63, 2**63 - 1), "uint64_t": (0, 2**64 - 1)}


def _scalar(kind: str) -> st.SearchStrategy[Any]:
    if kind == "float":
        return st.floats(width=32)  # NaN and inf included: they are on the wire too
    if kind == "double":
        return st.floats()
    lo, hi = INT_RANGES[kind]
    # zeros often, so that MAVLink 2 cuts trailing zero bytes of the payload
    return st.one_of(st.just(0), st.integers(lo, hi))


def fields_of(cls: type[M.MAVLink_message]) -> st.SearchStrategy[list[Any]]:
    """Constructor-ordered values of every field of ``cls``."""
    parts = []
    for i, kind in enumerate(cls.fieldtypes):
        length = cls.array_lengths[cls.orders[i]]
        scalar = _scalar(kind)
        parts.append(st.lists(scalar, min_size=length, max_size=length) if length else scalar)
    return st.tuples(*parts).map(list)


def same_value(got: Any, ref: Any) -> bool:
    if isinstance(ref, list):
        return isinstance(got, list) and len(got) == len(ref) and all(
            same_value(g, r) for g, r in zip(got, ref, strict=True))
    if isinstance(ref, float) and math.isnan(ref):
        return isinstance(got, float) and math.isnan(got)
    return type(got) is type(ref) and got == ref


FAST = [M.mavlink_map[i] for i in STATION_TELEMETRY]
header = st.tuples(st.integers(0, 255), st.integers(1, 255), st.integers(0, 255))
DECODER = TelemetryDecoder()


@pytest.mark.parametrize("cls", FAST, ids=lambda c: c.msgname)
@settings(max_examples=60, deadline=None)
@given(data=st.data(), ids=header)
def test_records_equal_pymavlinks_messages_field_by_field(
    cls: type[M.MAVLink_message], data: st.DataObject, ids: tuple[int, int, int]
) -> None:
    seq, sysid, compid = ids
    tx = M.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    tx.seq = seq
    frame = bytes(cls(*data.draw(fields_of(cls))).pack(tx))
    ref = M.MAVLink(None, 255, 190).parse_buffer(frame)
    assert ref is not None and len(ref) == 1
    msg = ref[0]
    records: list[Any] = []
    frames: list[bytes] = []
    others: list[bytes] = []
    assert DECODER.datagram(frame, records, frames, others) == 0
    assert others == [] and frames == [frame] and len(records) == 1
    rec = records[0]
    assert rec.get_type() == msg.get_type() and rec.get_msgId() == msg.get_msgId()
    assert (rec.get_srcSystem(), rec.get_srcComponent(), rec.get_seq()) == (sysid, compid, seq)
    assert rec.get_crc() == msg.get_crc() and rec.get_fieldnames() == msg.get_fieldnames()
    for name in msg.get_fieldnames():
        assert same_value(getattr(rec, name), getattr(msg, name)), name
    assert list(rec.to_dict()) == list(msg.to_dict())


@pytest.mark.parametrize("msg_id", [M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET,
                                    M.MAVLINK_MSG_ID_SYSTEM_TIME, M.MAVLINK_MSG_ID_HEARTBEAT])
@settings(max_examples=100, deadline=None)
@given(data=st.data(), seq=st.integers(0, 255))
def test_station_frames_equal_pymavlinks_byte_for_byte(
    msg_id: int, data: st.DataObject, seq: int
) -> None:
    cls = M.mavlink_map[msg_id]
    fields = data.draw(fields_of(cls))
    mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
    mav.seq = seq
    assert encoder(msg_id).frame(seq, 255, 190, fields) == bytes(cls(*fields).pack(mav))


def _frames(*messages: M.MAVLink_message, sysid: int = 1) -> list[bytes]:
    tx = M.MAVLink(None, srcSystem=sysid, srcComponent=1)
    return [bytes(m.pack(tx)) for m in messages]


LPN = M.MAVLink_local_position_ned_message(1200, 1.0, 2.0, -3.0, 0.1, 0.2, 0.3)
ATT = M.MAVLink_attitude_message(1200, 0.1, -0.2, 0.3, 0.0, 0.0, 0.01)
TEXT = M.MAVLink_statustext_message(6, b"Takeoff detected")
ACK = M.MAVLink_command_ack_message(400, 0)


def _decode(data: bytes) -> tuple[list[Any], list[bytes], list[bytes], int]:
    records: list[Any] = []
    frames: list[bytes] = []
    others: list[bytes] = []
    bad = DECODER.datagram(data, records, frames, others)
    return records, frames, others, bad


def test_a_datagram_of_several_frames_splits_in_order() -> None:
    lpn, text, att, ack = _frames(LPN, TEXT, ATT, ACK)
    v1 = bytes(M.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(
        M.MAVLink(None, 1, 1, use_native=False), force_mavlink1=True))
    assert v1[0] == 0xFE
    signer = M.MAVLink(None, srcSystem=1, srcComponent=1)
    signer.signing.secret_key = bytes(range(32))
    signer.signing.sign_outgoing = True
    signed = bytes(LPN.pack(signer))
    assert signed[2] & 1
    records, frames, others, bad = _decode(lpn + text + att + v1 + signed + ack)
    assert bad == 0
    assert [r.get_type() for r in records] == ["LOCAL_POSITION_NED", "ATTITUDE"]
    assert frames == [lpn, att]
    assert others == [text, v1, signed, ack]  # left to pymavlink, signatures and all
    assert records[0].x == pytest.approx(1.0) and records[1].pitch == pytest.approx(-0.2)


def test_bad_crc_truncated_and_garbage_are_counted_not_raised() -> None:
    lpn, att = _frames(LPN, ATT)
    corrupt = bytearray(lpn)
    corrupt[14] ^= 0x01  # a payload bit: the CRC no longer matches
    records, _, _, bad = _decode(bytes(corrupt) + att)
    assert bad == 1 and [r.get_type() for r in records] == ["ATTITUDE"]
    records, _, _, bad = _decode(att + lpn[:-3])  # the last frame cut short
    assert bad == 1 and [r.get_type() for r in records] == ["ATTITUDE"]
    records, _, _, bad = _decode(att + lpn[:5])  # cut inside the header
    assert bad == 1 and len(records) == 1
    records, _, _, bad = _decode(b"\x00\x01garbage" + lpn)
    assert bad == 1 and [r.get_type() for r in records] == ["LOCAL_POSITION_NED"]
    assert _decode(b"") == ([], [], [], 0)
    assert _decode(b"\x17" * 30)[3] == 1


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=120), st.integers(0, 2))
def test_any_bytes_decode_without_raising_and_only_checked_frames_become_records(
    noise: bytes, where: int
) -> None:
    lpn, att = _frames(LPN, ATT)
    data = [noise + lpn + att, lpn + noise + att, lpn + att + noise][where]
    records, frames, _, bad = _decode(data)
    assert bad >= 0 and len(records) == len(frames)
    for frame in frames:  # every record's frame carries a good CRC
        crc_extra = M.mavlink_map[frame[7] | frame[8] << 8 | frame[9] << 16].crc_extra
        body = frame[1:-2] + bytes([crc_extra])
        assert struct.unpack("<H", frame[-2:])[0] == M.x25crc(body).crc
    if where == 2:  # noise after whole frames never loses them
        assert frames[:2] == [lpn, att]


def test_text_fields_stay_with_pymavlink() -> None:
    with pytest.raises(ValueError, match="STATUSTEXT"):
        TelemetryDecoder([M.MAVLINK_MSG_ID_STATUSTEXT])


def test_setpoint_extension_left_out_takes_the_default() -> None:
    """The station sends SET_ATTITUDE_TARGET without thrust_body, as pymavlink's *_send."""
    enc = FrameEncoder(M.MAVLink_set_attitude_target_message)
    mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
    fields = [1200, 3, 1, 0, [0.9, 0.1, -0.1, 0.4], 0.01, -0.02, 0.03, 0.61]
    assert enc.frame(0, 255, 190, fields) == bytes(
        M.MAVLink_set_attitude_target_message(*fields).pack(mav))
