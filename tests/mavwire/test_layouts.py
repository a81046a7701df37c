"""A datagram read by its layout's generated function gives what the frame-by-frame decoder
gives (`mavwire.layouts`): the same records, of the same types, the same frames, the same
count of bad frames, also for every byte of a learnt datagram corrupted."""

from __future__ import annotations

from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as M

from mavwire.layouts import MAX_LAYOUTS
from mavwire.stream import TelemetryDecoder
from tests.mavwire.test_stream import FAST, fields_of, header

Decoded = tuple[list[Any], list[bytes], list[bytes], int]


def _decoded(decode: Any, data: bytes) -> Decoded:
    records: list[Any] = []
    frames: list[bytes] = []
    others: list[bytes] = []
    bad = decode(data, records, frames, others)
    return records, frames, others, bad


def _typed(decoded: Decoded) -> list[tuple[type, str]]:
    """Each record's class and every item's repr (NaN equal to NaN, -0.0 not to 0.0)."""
    return [(type(r), repr(tuple(r))) for r in decoded[0]]


def _datagram(data: st.DataObject, kinds: list[type[M.MAVLink_message]],
              ids: tuple[int, int, int]) -> bytes:
    seq, sysid, compid = ids
    tx = M.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    tx.seq = seq
    return b"".join(bytes(cls(*data.draw(fields_of(cls))).pack(tx)) for cls in kinds)


kinds_of_a_datagram = st.lists(st.sampled_from(FAST), min_size=1, max_size=8)


@settings(max_examples=60, deadline=None)
@given(data=st.data(), kinds=kinds_of_a_datagram, ids=header)
def test_a_learnt_layout_reads_a_datagram_as_the_frame_by_frame_decoder(
        data: st.DataObject, kinds: list[type[M.MAVLink_message]],
        ids: tuple[int, int, int]) -> None:
    dec = TelemetryDecoder()
    first = _datagram(data, kinds, ids)
    general = _decoded(dec._datagram, first)
    assert general[3] == 0 and len(general[0]) == len(kinds)
    assert _typed(_decoded(dec.datagram, first)) == _typed(general)  # read whole: learnt
    assert dec.layouts.count == 1
    assert dec.layouts.decode(first) is not None  # the layout's own function, from now on
    again = _decoded(dec.datagram, first)
    assert _typed(again) == _typed(general) and again[1:] == general[1:]
    # other values: the same layout where the payloads' lengths are the same, else learnt
    second = _datagram(data, kinds, ids)
    assert _typed(_decoded(dec.datagram, second)) == _typed(_decoded(dec._datagram, second))
    assert _decoded(dec.datagram, second)[1:] == _decoded(dec._datagram, second)[1:]


@settings(max_examples=60, deadline=None)
@given(data=st.data(), kinds=kinds_of_a_datagram, ids=header, at=st.floats(0, 1),
       value=st.integers(0, 255))
def test_a_corrupted_byte_of_a_learnt_layout_is_read_as_the_frame_by_frame_decoder_reads_it(
        data: st.DataObject, kinds: list[type[M.MAVLink_message]], ids: tuple[int, int, int],
        at: float, value: int) -> None:
    dec = TelemetryDecoder()
    good = _datagram(data, kinds, ids)
    dec.datagram(good, [], [], [])  # learnt
    k = min(int(at * len(good)), len(good) - 1)
    corrupt = good[:k] + bytes([value if value != good[k] else value ^ 1]) + good[k + 1:]
    got, ref = _decoded(dec.datagram, corrupt), _decoded(dec._datagram, corrupt)
    assert _typed(got) == _typed(ref) and got[1:] == ref[1:]


def test_a_signed_frame_in_a_learnt_layout_goes_to_the_general_decoder() -> None:
    tx = M.MAVLink(None, srcSystem=1, srcComponent=1)
    frame = bytes(M.MAVLink_system_time_message(1_767_225_600_000_000, 1200).pack(tx))
    dec = TelemetryDecoder()
    dec.datagram(frame, [], [], [])
    signed = frame[:2] + b"\x01" + frame[3:] + bytes(13)  # the incompat flag: signed
    records, frames, others, bad = _decoded(dec.datagram, signed)
    assert (records, frames, bad) == ([], [], 0) and others == [signed]


def test_layouts_are_bounded() -> None:
    dec = TelemetryDecoder()
    tx = M.MAVLink(None, srcSystem=1, srcComponent=1)
    frame = bytes(M.MAVLink_system_time_message(1_767_225_600_000_000, 1200).pack(tx))
    for count in range(1, MAX_LAYOUTS + 10):  # datagrams of 1, 2, 3, ... frames: all distinct
        dec.datagram(frame * count, [], [], [])
    assert dec.layouts.count == MAX_LAYOUTS
    beyond = frame * (MAX_LAYOUTS + 5)
    assert dec.layouts.decode(beyond) is None  # not learnt: frame by frame, as before
    assert len(_decoded(dec.datagram, beyond)[0]) == MAX_LAYOUTS + 5
