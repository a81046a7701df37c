"""The ground station's fast path: telemetry decoded from raw datagrams into light records.

A station reads a vehicle's telemetry streams every tick (tens of frames per vehicle per
simulated second in lockstep, several hundred a wall second in real time). Through
pymavlink each frame costs a parser pass, a CRC object, a header object and a message object
whose constructor sets every field; here a frame costs one struct unpack and one tuple.

:class:`TelemetryDecoder` walks a datagram frame by frame (several MAVLink 2 frames may share
one datagram) and turns every unsigned frame of its message types into a *record*: a tuple
subclass, one class per message type, with the field names, values and types pymavlink's
message object has (``rec.time_boot_ms``, ``rec.x``, arrays as lists) and the few methods
station code calls on messages (``get_type``, ``get_srcSystem``, ``get_srcComponent``,
``get_msgbuf``, ``to_dict``). Everything else — other types, MAVLink 1, signed frames — comes
back as raw frames for pymavlink's parser, so that pymavlink keeps handling (and signing
checks) what the fast path does not. Layouts (field order, struct format, CRC extra, id) are
read from pymavlink's generated ``MAVLink_<name>_message`` classes, the CRC is pymavlink's
(`mavwire.codec.crc16`); ``tests/mavwire/test_stream.py`` checks records against pymavlink's
messages
field by field. Encoding the station's setpoints is `mavwire.codec.FrameEncoder`'s.

A datagram is a whole number of frames: a frame cut short, a bad CRC or bytes that start no
frame are counted as bad and skipped, never raised.
"""

from __future__ import annotations

import struct
from collections import namedtuple
from collections.abc import Callable, Iterable
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from mavwire.codec import MAGIC_V2, crc16
from mavwire.layouts import Layouts

M = mavlink
MAGIC_V1 = 0xFE
SIGNATURE_LEN = 13

STATION_TELEMETRY: tuple[int, ...] = (
    M.MAVLINK_MSG_ID_HEARTBEAT,
    M.MAVLINK_MSG_ID_SYS_STATUS,
    M.MAVLINK_MSG_ID_SYSTEM_TIME,
    M.MAVLINK_MSG_ID_ATTITUDE,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    M.MAVLINK_MSG_ID_HIGHRES_IMU,
    M.MAVLINK_MSG_ID_ATTITUDE_TARGET,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    M.MAVLINK_MSG_ID_HOME_POSITION,
    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    M.MAVLINK_MSG_ID_GPS_RAW_INT,
    M.MAVLINK_MSG_ID_BATTERY_STATUS,
)
"""The streams a PX4-like vehicle sends by default (MAVLINK.md, Telemetry): the station's
fast path. The last three are only kept and logged, but ATTITUDE_QUATERNION comes with every
ATTITUDE: through pymavlink's parser it took a quarter of a lockstep tick's decoding."""


HEADER_ITEMS = 9
"""Items of the MAVLink 2 header at the start of a record: magic, payload length, incompat
and compat flags, sequence, source system, source component, message id low 16 and high 8
bits. The message's fields follow (wire order), then the frame's CRC."""
SRC_SYSTEM_ITEM = 5
"""The record's item that is its source system (``get_srcSystem``)."""


class Record(tuple):  # type: ignore[type-arg]
    """Base of the record classes: one frame's header items, its fields in the wire's order
    (each array as one list) and its CRC."""

    __slots__ = ()
    # class attributes, underscored so that no MAVLink field name can hide them
    _type = ""
    _id = -1
    _fieldnames: tuple[str, ...] = ()

    def get_type(self) -> str:
        return self._type

    def get_msgId(self) -> int:
        return self._id

    def get_seq(self) -> int:
        return self[4]  # type: ignore[no-any-return]

    def get_srcSystem(self) -> int:
        return self[SRC_SYSTEM_ITEM]  # type: ignore[no-any-return]

    def get_srcComponent(self) -> int:
        return self[6]  # type: ignore[no-any-return]

    def get_crc(self) -> int:
        return self[-1]  # type: ignore[no-any-return]

    def get_fieldnames(self) -> list[str]:
        return list(self._fieldnames)

    def get_signed(self) -> bool:
        return False

    def to_dict(self) -> dict[str, Any]:
        """As pymavlink's ``to_dict``: the type under ``mavpackettype``, then the fields."""
        d: dict[str, Any] = {"mavpackettype": self._type}
        for name in self._fieldnames:
            d[name] = getattr(self, name)
        return d

    def __repr__(self) -> str:
        fields = ", ".join(f"{name} : {getattr(self, name)}" for name in self._fieldnames)
        return f"{self._type} {{{fields}}}"


def record_class(msg_class: type[mavlink.MAVLink_message]) -> type[Record]:
    """The record class of one message type: attributes named as pymavlink's fields."""
    if any(t == "char" for t in msg_class.fieldtypes):
        raise ValueError(f"{msg_class.msgname}: text fields stay with pymavlink")
    wire_names = list(msg_class.ordered_fieldnames)
    header = [f"h{k}" for k in range(HEADER_ITEMS)]
    items = namedtuple(f"_{msg_class.msgname}_items", [*header, *wire_names, "crc"])  # type: ignore[misc]
    attrs: dict[str, Any] = {name: items.__dict__[name] for name in wire_names}  # C getters
    attrs.update(__slots__=(), _type=msg_class.msgname, _id=msg_class.id,
                 _fieldnames=tuple(msg_class.fieldnames))
    return type(f"{msg_class.msgname}_record", (Record,), attrs)


class _Spec:
    """How one message type is read: its record class, the struct of a whole frame (header,
    full payload, CRC), the CRC extra, the full payload size and, for types with arrays, the
    function that gathers each array's struct items into a list."""

    __slots__ = ("crc_extra", "groups", "pad", "record", "size", "unpack")

    def __init__(self, msg_class: type[mavlink.MAVLink_message]) -> None:
        self.record = record_class(msg_class)
        payload: struct.Struct = msg_class.unpacker
        self.size = payload.size
        self.pad = bytes(self.size)
        self.unpack = struct.Struct("<BBBBBBBHB" + payload.format.lstrip("<") + "H").unpack
        self.crc_extra = bytes([msg_class.crc_extra])
        self.groups: Callable[[tuple[Any, ...]], tuple[Any, ...]] | None = None
        if any(length > 1 for length in msg_class.lengths):
            # One generated expression regroups the spread struct items into lists (a loop
            # over the layout costs more than the rest of the decode).
            items = [f"t[{k}]" for k in range(HEADER_ITEMS)]
            at = HEADER_ITEMS
            for length in msg_class.lengths:
                items.append(f"t[{at}]" if length == 1 else f"list(t[{at}:{at + length}])")
                at += length
            items.append(f"t[{at}]")
            self.groups = eval(f"lambda t: ({', '.join(items)})")


class TelemetryDecoder:
    """Datagrams -> records of ``msg_ids`` (default :data:`STATION_TELEMETRY`) plus the
    frames left to pymavlink; see the module."""

    def __init__(self, msg_ids: Iterable[int] = STATION_TELEMETRY) -> None:
        self._specs: dict[int, _Spec] = {i: _Spec(M.mavlink_map[i]) for i in msg_ids}
        self.layouts = Layouts(self._specs)
        """The datagram layouts seen whole, each read by one generated function
        (`mavwire.layouts`)."""

    def record_type(self, msg_id: int) -> type[Record]:
        return self._specs[msg_id].record

    def datagram(
        self, data: bytes, records: list[Record], frames: list[bytes], others: list[bytes]
    ) -> int:
        """Append the records of ``data``'s fast-path frames to ``records`` (and their bytes
        to ``frames``, index for index), every other whole frame to ``others``; return how
        many bad frames (cut short, bad CRC, no frame start) were skipped. A layout seen
        before is read by its generated function; a datagram read whole into records teaches
        its layout (`mavwire.layouts`)."""
        fast = self.layouts.decode(data)
        if fast is not None:
            records.extend(fast[0])
            frames.extend(fast[1])
            return 0
        first, others_before = len(frames), len(others)
        bad = self._datagram(data, records, frames, others)
        if not bad and len(others) == others_before and len(frames) > first:
            self.layouts.learn(data, frames[first:])
        return bad

    def _datagram(
        self, data: bytes, records: list[Record], frames: list[bytes], others: list[bytes]
    ) -> int:
        """`datagram`, frame by frame."""
        n = len(data)
        i = 0
        bad = 0
        specs = self._specs
        while i < n:
            magic = data[i]
            if magic == MAGIC_V2:
                if n - i < 12:
                    return bad + 1
                incompat = data[i + 2]
                length = data[i + 1]
                end = i + 12 + length
                if incompat & 1:
                    end += SIGNATURE_LEN
                if end > n:
                    return bad + 1
                spec = specs.get(data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16)
                frame = data[i:end]
                i = end
                if spec is None or incompat:
                    others.append(frame)
                    continue
                if length == spec.size:
                    t = spec.unpack(frame)
                else:  # MAVLink 2 cuts the payload's trailing zeros (and a longer one is newer)
                    t = spec.unpack(frame[:-2] + spec.pad[length:] + frame[-2:]
                                    if length < spec.size else frame[:10 + spec.size] + frame[-2:])
                if crc16(frame[1:-2] + spec.crc_extra) != t[-1]:
                    bad += 1
                    continue
                if spec.groups is not None:
                    t = spec.groups(t)
                records.append(tuple.__new__(spec.record, t))
                frames.append(frame)
            elif magic == MAGIC_V1:
                if n - i < 8:
                    return bad + 1
                end = i + 8 + data[i + 1]
                if end > n:
                    return bad + 1
                others.append(data[i:end])
                i = end
            else:
                # not a frame start: skip to the next one, as one bad run
                bad += 1
                starts = [s for s in (data.find(MAGIC_V2, i + 1), data.find(MAGIC_V1, i + 1))
                          if s >= 0]
                if not starts:
                    return bad
                i = min(starts)
        return bad
