"""MAVLink 2 frames of the hot messages, packed and unpacked without pymavlink's per-message
objects and checks, from pymavlink's own generated definitions.

At the simulator's message rates (tens of thousands of frames a second for a hundred vehicles;
a few hundred for every simulated second in lockstep) the cost of a frame is its Python work:
pymavlink builds a message object, a header object and a CRC object for each, which is most of
what the simulator does per message. :class:`FrameEncoder` packs the same bytes from a tuple
of field values, and :class:`FrameDecoder` unpacks unsigned frames of chosen types into the same
message objects pymavlink would return. Both read everything about a message (field order,
array lengths, struct format, CRC extra, id) from the generated ``MAVLink_<name>_message``
class and use pymavlink's CRC (MCRF4XX, through fastcrc when installed), so the dialect stays
pymavlink's; signed frames, and anything unusual, go through pymavlink itself.
``tests/mavwire/test_codec.py`` checks both against pymavlink byte for byte and field for field.

Wire format (MAVLink 2): 0xFD, payload length, incompat flags, compat flags, sequence, system
id, component id, 24-bit message id (little-endian), the payload with its trailing zero bytes
cut (at least one byte kept), CRC-16/MCRF4XX over everything after 0xFD plus the message's CRC
extra byte, little-endian.
"""

from __future__ import annotations

import inspect
import struct
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

M = mavlink
MAGIC_V2 = 0xFD
HEADER = struct.Struct("<BBBBBBBHB")
"""The 10 header bytes: magic, length, incompat, compat, seq, sysid, compid, id low 16, high 8."""
_HEAD = struct.Struct("<BBBBBBHB")  # the header after the magic byte
_CRC = struct.Struct("<H")


def _crc16_python(data: bytes) -> int:
    return mavlink.x25crc(data).crc


crc16: Callable[[bytes], int] = (
    (lambda data: M.mcrf4xx(data, 0xFFFF)) if M.mcrf4xx is not None else _crc16_python
)
"""CRC-16/MCRF4XX of ``data`` from 0xFFFF, as pymavlink computes the frame checksum."""


class FrameEncoder:
    """Frames of one message type from field values in the order of its generated constructor
    (``MAVLink_<name>_message(*fields)``; trailing extension fields may be left out and take
    the constructor's defaults), equal to ``message.pack(mav)`` for an unsigned link."""

    def __init__(self, msg_class: type[mavlink.MAVLink_message]) -> None:
        self.msg_class = msg_class
        self.msg_id: int = msg_class.id
        self._struct: struct.Struct = msg_class.unpacker
        self._crc_extra = bytes([msg_class.crc_extra])
        self._id_low, self._id_high = self.msg_id & 0xFFFF, self.msg_id >> 16
        names = list(msg_class.fieldnames)
        params = list(inspect.signature(msg_class.__init__).parameters.values())[1:]
        self._defaults = tuple(p.default for p in params)
        self._count = len(names)
        # Wire position j holds constructor field c_j, spread over length_j struct items. One
        # generated expression packs them all (a loop over the layout costs more than the
        # packing itself).
        args = []
        for name, length in zip(msg_class.ordered_fieldnames, msg_class.lengths, strict=True):
            c = names.index(name)
            args.extend([f"f[{c}]"] if length == 1 else [f"f[{c}][{k}]" for k in range(length)])
        self._pack: Callable[[Sequence[Any]], bytes] = eval(
            f"lambda pack: lambda f: pack({', '.join(args)})")(self._struct.pack)

    def _complete(self, fields: Sequence[Any]) -> Sequence[Any]:
        if len(fields) == self._count:
            return fields
        return (*fields, *self._defaults[len(fields):])

    def payload(self, fields: Sequence[Any]) -> bytes:
        """The full (untruncated) payload of ``fields``."""
        return self._pack(self._complete(fields))

    def frame(self, seq: int, sysid: int, compid: int, fields: Sequence[Any]) -> bytes:
        """One unsigned MAVLink 2 frame with sequence ``seq`` from ``sysid``/``compid``."""
        f = fields if len(fields) == self._count else self._complete(fields)
        payload = self._pack(f).rstrip(b"\x00") or b"\x00"
        core = _HEAD.pack(len(payload), 0, 0, seq, sysid, compid, self._id_low,
                               self._id_high) + payload
        return b"\xfd" + core + _CRC.pack(crc16(core + self._crc_extra))

    def message(self, fields: Sequence[Any]) -> mavlink.MAVLink_message:
        """The pymavlink message object of ``fields`` (for signed links and callers that
        want one)."""
        return self.msg_class(*fields)


_ENCODERS: dict[int, FrameEncoder] = {}


def encoder(msg_id: int) -> FrameEncoder:
    """The (shared) encoder of message ``msg_id`` of the common dialect."""
    enc = _ENCODERS.get(msg_id)
    if enc is None:
        enc = _ENCODERS[msg_id] = FrameEncoder(mavlink.mavlink_map[msg_id])
    return enc


class FrameDecoder:
    """Unsigned MAVLink 2 datagrams that are exactly one frame of one of ``msg_ids``, decoded
    into the message object pymavlink's parser returns for them; ``decode`` gives None for
    anything else (other types, signed or malformed frames, several frames, a bad CRC), which
    the caller hands to pymavlink's parser to be handled and counted as it always is."""

    def __init__(self, msg_ids: Iterable[int]) -> None:
        self._types: dict[int, tuple[Any, ...]] = {}
        for msg_id in msg_ids:
            cls = mavlink.mavlink_map[msg_id]
            unpacker: struct.Struct = cls.unpacker
            spans = []
            start = 0
            for length in cls.lengths:
                spans.append((start, length))
                start += length
            # Constructor field i is wire field orders[i], at struct items spans[orders[i]].
            layout = [spans[o] for o in cls.orders]
            flat = all(length == 1 for _, length in layout)
            probe = unpacker.unpack(bytes(unpacker.size))
            strings = [i for i, (at, length) in enumerate(layout)
                       if length == 1 and isinstance(probe[at], bytes)]
            self._types[msg_id] = (cls, unpacker, bytes([cls.crc_extra]), layout, flat,
                                   [at for at, _ in layout], strings)

    def _unpack(self, data: bytes) -> tuple[int, tuple[Any, ...], tuple[Any, ...]] | None:
        """(message id, its spec, the payload's struct items) of a one-frame unsigned MAVLink 2
        datagram of a chosen type with a good CRC, else None."""
        n = len(data)
        if n < 12 or data[0] != MAGIC_V2 or data[2] != 0 or n != 12 + data[1]:
            return None
        msg_id = data[7] | data[8] << 8 | data[9] << 16
        spec = self._types.get(msg_id)
        if spec is None:
            return None
        unpacker = spec[1]
        if _CRC.unpack_from(data, n - 2)[0] != crc16(data[1:n - 2] + spec[2]):
            return None
        size = unpacker.size
        if n - 12 < size:  # MAVLink 2 cuts trailing zeros
            return msg_id, spec, unpacker.unpack(data[10:n - 2] + bytes(size - (n - 12)))
        return msg_id, spec, unpacker.unpack_from(data, 10)

    def wire(self, data: bytes) -> tuple[int, int, int, tuple[Any, ...]] | None:
        """(message id, source system, source component, the payload's struct items in wire
        order, arrays spread) of a one-frame datagram ``data``, or None (see the class); see
        :func:`wire_index` for where a field sits."""
        hit = self._unpack(data)
        if hit is None:
            return None
        return hit[0], data[5], data[6], hit[2]

    def wire_each(self, data: bytes) -> list[tuple[int, int, int, tuple[Any, ...]]] | None:
        """:meth:`wire` of every frame of a datagram of consecutive unsigned MAVLink 2 frames
        (a sender may put several in one datagram, as the lockstep master does with a
        setpoint and its grant), or None if any of them is not one :meth:`wire` decodes."""
        n = len(data)
        if n >= 12 and n == 12 + data[1]:
            hit = self.wire(data)
            return None if hit is None else [hit]
        hits = []
        i = 0
        while i < n:
            if n - i < 12 or data[i] != MAGIC_V2:
                return None
            end = i + 12 + data[i + 1]
            hit = self.wire(data[i:end])
            if hit is None:
                return None
            hits.append(hit)
            i = end
        return hits

    def fields(self, data: bytes) -> tuple[int, int, int, list[Any]] | None:
        """(message id, source system, source component, field values in constructor order)
        of a one-frame datagram ``data``, or None (see the class): what the message object
        of :meth:`decode` holds, without building it."""
        hit = self._unpack(data)
        if hit is None:
            return None
        msg_id, spec, t = hit
        _cls, _unpacker, _crc_extra, layout, flat, at, strings = spec
        if flat:
            values: list[Any] = [t[a] for a in at]
        else:
            values = [t[a] if length == 1 else list(t[a:a + length]) for a, length in layout]
        for i in strings:
            values[i] = values[i].rstrip(b"\x00")
        return msg_id, data[5], data[6], values

    def decode(self, data: bytes) -> mavlink.MAVLink_message | None:
        """The message of a one-frame datagram ``data``, or None (see the class)."""
        hit = self.fields(data)
        if hit is None:
            return None
        msg_id, _, _, values = hit
        n = len(data)
        msg = self._types[msg_id][0](*values)
        msg._msgbuf = bytearray(data)
        msg._payload = bytearray(data[6:n - 2])
        msg._crc = _CRC.unpack_from(data, n - 2)[0]
        msg._header = mavlink.MAVLink_header(msg_id, 0, data[3], data[1], data[4], data[5],
                                             data[6])
        return msg


def wire_index(msg_class: type[mavlink.MAVLink_message], field: str) -> int:
    """Where field ``field`` (its first element, for an array) of ``msg_class`` sits among the
    payload's struct items (what :meth:`FrameDecoder.wire` returns)."""
    at = 0
    for name, length in zip(msg_class.ordered_fieldnames, msg_class.lengths, strict=True):
        if name == field:
            return at
        at += length
    raise KeyError(f"{msg_class.msgname} has no field {field!r}")
