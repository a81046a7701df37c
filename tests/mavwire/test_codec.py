"""The simulator's lean frame codec equals pymavlink, byte for byte and field for field."""

from __future__ import annotations

import random
import struct
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as M

from mavwire.codec import FrameDecoder, FrameEncoder, crc16

INT_RANGES = {"int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767),
              "uint16_t": (0, 65535), "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1),
              "int64_t": (-2**63, 2**63 - 1), "uint64_t": (0, 2**64 - 1)}
ALL_TYPES = sorted(M.mavlink_map.items())


def _value(rng: random.Random, kind: str, zero: bool) -> Any:
    if kind in ("float", "double"):
        # Values a float32 holds exactly, so that what is compared is the framing.
        return 0.0 if zero else struct.unpack("<f", struct.pack("<f", rng.uniform(-1e4, 1e4)))[0]
    if kind == "char":
        return b"" if zero else bytes(rng.randrange(33, 127) for _ in range(1))
    lo, hi = INT_RANGES[kind]
    return 0 if zero else rng.randint(lo, hi)


def random_fields(cls: type[M.MAVLink_message], rng: random.Random, zeros: float) -> list[Any]:
    """Constructor-ordered values for every field of ``cls``; a share ``zeros`` of them zero
    (so that trailing zeros are cut, down to a one-byte payload)."""
    fields: list[Any] = []
    for i, kind in enumerate(cls.fieldtypes):
        length = cls.array_lengths[cls.orders[i]]
        if kind == "char":
            n = 0 if rng.random() < zeros else rng.randint(1, max(1, length))
            fields.append(bytes(rng.randrange(33, 127) for _ in range(n)))
        elif length:
            fields.append([_value(rng, kind, rng.random() < zeros) for _ in range(length)])
        else:
            fields.append(_value(rng, kind, rng.random() < zeros))
    return fields


@pytest.mark.parametrize("zeros", [0.0, 0.5, 1.0])
def test_frames_equal_pymavlinks_for_every_message_of_the_dialect(zeros: float) -> None:
    rng = random.Random(5)
    mav = M.MAVLink(None, srcSystem=7, srcComponent=1)
    for _msg_id, cls in ALL_TYPES:
        encoder = FrameEncoder(cls)
        for _ in range(5):
            fields = random_fields(cls, rng, zeros)
            mav.seq = rng.randrange(256)
            expected = cls(*fields).pack(mav)
            assert encoder.frame(mav.seq, 7, 1, fields) == expected, cls.msgname


def test_extension_fields_left_out_take_the_constructors_defaults() -> None:
    mav = M.MAVLink(None, srcSystem=3, srcComponent=1)
    enc = FrameEncoder(M.MAVLink_sys_status_message)
    base = [1, 2, 3, 4, 16200, -1, 100, 0, 5, 1, 2, 3, 4]  # no *_extended fields
    assert enc.frame(0, 3, 1, base) == M.MAVLink_sys_status_message(*base).pack(mav)
    assert enc.message(base).onboard_control_sensors_present_extended == 0


def _same_message(got: M.MAVLink_message, ref: M.MAVLink_message) -> None:
    assert got.get_type() == ref.get_type()
    assert (got.get_srcSystem(), got.get_srcComponent(), got.get_seq()) == (
        ref.get_srcSystem(), ref.get_srcComponent(), ref.get_seq())
    assert got.get_msgbuf() == ref.get_msgbuf() and got.get_crc() == ref.get_crc()
    assert got.get_payload() == ref.get_payload()
    assert got.get_header().mlen == ref.get_header().mlen
    assert not got.get_signed()
    for name in ref.get_fieldnames():
        assert getattr(got, name) == getattr(ref, name), (ref.get_type(), name)


@pytest.mark.parametrize("zeros", [0.0, 0.5, 1.0])
def test_decoded_frames_equal_pymavlinks_for_every_message_of_the_dialect(zeros: float) -> None:
    rng = random.Random(9)
    tx = M.MAVLink(None, srcSystem=255, srcComponent=190)
    decoder = FrameDecoder(M.mavlink_map)
    for _msg_id, cls in ALL_TYPES:
        for _ in range(5):
            tx.seq = rng.randrange(256)
            frame = cls(*random_fields(cls, rng, zeros)).pack(tx)
            ref = M.MAVLink(None, 1, 1).parse_buffer(frame)
            assert ref is not None and len(ref) == 1
            got = decoder.decode(frame)
            assert got is not None, cls.msgname
            _same_message(got, ref[0])


def test_what_the_decoder_leaves_to_pymavlink() -> None:
    """Other types, two frames, cut or corrupted frames, signed frames: None, so that the
    parser handles (and counts) them as it always has."""
    tx = M.MAVLink(None, srcSystem=255, srcComponent=190)
    decoder = FrameDecoder([M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET, M.MAVLINK_MSG_ID_SYSTEM_TIME])
    setpoint = M.MAVLink_set_attitude_target_message(5, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.5)
    frame = setpoint.pack(tx)
    assert decoder.decode(frame) is not None
    assert decoder.decode(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(tx)) is None
    time_frame = M.MAVLink_system_time_message(0, 20).pack(tx)
    assert decoder.decode(frame + time_frame) is None
    assert decoder.decode(frame[:-1]) is None
    bad = bytearray(frame)
    bad[12] ^= 0x40
    assert decoder.decode(bytes(bad)) is None
    assert decoder.decode(b"\x00" + frame[1:]) is None
    signer = M.MAVLink(None, srcSystem=255, srcComponent=190)
    signer.signing.secret_key = bytes(32)
    signer.signing.sign_outgoing = True
    signed = setpoint.pack(signer)
    assert signed[2] & 1 and decoder.decode(signed) is None


def test_crc_is_pymavlinks_x25() -> None:
    data = bytes(range(200))
    assert crc16(data) == M.x25crc(data).crc


def test_wire_items_and_indices_match_pymavlinks_fields() -> None:
    """``wire`` gives the payload's struct items; ``wire_index`` finds each field among them
    where pymavlink's decoded message has it, for every message of the dialect."""
    from mavwire.codec import wire_index

    rng = random.Random(3)
    tx = M.MAVLink(None, srcSystem=255, srcComponent=190)
    decoder = FrameDecoder(M.mavlink_map)
    for _msg_id, cls in ALL_TYPES:
        frame = cls(*random_fields(cls, rng, 0.3)).pack(tx)
        ref = M.MAVLink(None, 1, 1).parse_buffer(frame)[0]
        hit = decoder.wire(frame)
        assert hit is not None and hit[:3] == (cls.id, 255, 190)
        items = hit[3]
        for name in cls.fieldnames:
            at = wire_index(cls, name)
            value = getattr(ref, name)
            if isinstance(value, list):
                assert list(items[at:at + len(value)]) == value, (cls.msgname, name)
            elif isinstance(value, (bytes, str)):  # char arrays (str in recent pymavlink)
                text = items[at].rstrip(b"\x00")
                assert value in (text, text.decode("ascii")), (cls.msgname, name)
            else:
                assert items[at] == value, (cls.msgname, name)


def test_every_frame_of_a_shared_datagram_is_decoded_or_none_is() -> None:
    """``wire_each``: a setpoint and its grant in one datagram give both, in order, as
    ``wire`` gives each alone; one frame it cannot decode (another type, a cut or corrupted
    frame, garbage between) leaves the whole datagram to pymavlink's parser."""
    tx = M.MAVLink(None, srcSystem=255, srcComponent=190)
    decoder = FrameDecoder([M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET, M.MAVLINK_MSG_ID_SYSTEM_TIME])
    setpoint = M.MAVLink_set_attitude_target_message(5, 1, 1, 7, [1, 0, 0, 0], 0.1, 0, 0, 0.5)
    frame = setpoint.pack(tx)
    grant = M.MAVLink_system_time_message(1_767_225_600_000_000, 20).pack(tx)
    both = decoder.wire_each(frame + grant)
    assert both == [decoder.wire(frame), decoder.wire(grant)]
    assert both is not None and [hit[0] for hit in both] == [82, 2]
    assert decoder.wire_each(frame) == [decoder.wire(frame)]
    heartbeat = M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(tx)
    assert decoder.wire_each(frame + heartbeat) is None
    assert decoder.wire_each(frame + grant[:-1]) is None
    assert decoder.wire_each(frame + b"\x00" + grant) is None
    bad = bytearray(grant)
    bad[12] ^= 0x40
    assert decoder.wire_each(frame + bytes(bad)) is None
