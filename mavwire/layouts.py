"""A telemetry datagram decoded by one generated function per layout.

In lockstep a vehicle's datagram repeats the same frames tick after tick (ATTITUDE,
ATTITUDE_QUATERNION, LOCAL_POSITION_NED, HIGHRES_IMU, the SYSTEM_TIME acknowledgement, the
slower streams at their ticks), with the same payload lengths. :class:`Layouts` learns each
such sequence of (message id, payload length) once, from a datagram that
`mavwire.stream.TelemetryDecoder` read whole into records, and generates straight-line code
for it: one struct call reads every frame's header bytes (magic, length, flags, message id)
and one comparison checks them against the layout's; then each frame's payload is unpacked
and its CRC checked at offsets known in advance. Any difference (other header bytes, a
signed frame, a bad CRC) gives None, and the general decoder reads the datagram as before:
the records and frames are the same either way (``tests/mavwire/test_layouts.py``), in about
three quarters of the time.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

from mavwire.codec import MAGIC_V2, crc16

__all__ = ["MAX_LAYOUTS", "Layouts", "Spec"]

MAX_LAYOUTS = 64
"""Layouts learnt per decoder; later ones go through the general decoder (bounded memory)."""


class Spec(Protocol):
    """How one message type is read (`mavwire.stream`'s, which imports this module)."""

    @property
    def record(self) -> type[tuple[Any, ...]]:
        """The record class: a tuple of the frame's header items, fields and CRC."""

    @property
    def unpack(self) -> Callable[[bytes], tuple[Any, ...]]:
        """The struct of a whole frame with its full payload."""

    @property
    def crc_extra(self) -> bytes: ...

    @property
    def size(self) -> int:
        """The full payload's size, bytes."""

    @property
    def pad(self) -> bytes:
        """``size`` zero bytes."""

    @property
    def groups(self) -> Callable[[tuple[Any, ...]], tuple[Any, ...]] | None:
        """Gathers each array's struct items into a list (types with arrays)."""


Decoded = tuple[list[Any], list[bytes]]
"""A datagram's records and their frames, index for index."""
Decode = Callable[[bytes], Decoded | None]
Key = tuple[int, int, int]


def _key(data: bytes) -> Key:
    """A datagram's length and its first frame's payload length and id byte: where to look."""
    return len(data), data[1], data[7]


class Layouts:
    """The layouts learnt so far, each with its generated decode (module docstring)."""

    def __init__(self, specs: Mapping[int, Spec]) -> None:
        """specs: how each fast-path message type is read, by message id."""
        self._specs = specs
        self._decoders: dict[Key, list[tuple[tuple[tuple[int, int], ...], Decode]]] = {}
        self.count = 0
        """Layouts learnt."""

    def decode(self, data: bytes) -> Decoded | None:
        """``data``'s records and frames if it has a learnt layout and every frame checks out,
        else None (the general decoder's turn)."""
        if len(data) < 12:
            return None
        for _, decode in self._decoders.get(_key(data), ()):
            got = decode(data)
            if got is not None:
                return got
        return None

    def learn(self, data: bytes, frames: Sequence[bytes]) -> None:
        """Learn ``data``'s layout: ``frames`` are all of it, each decoded into a record by the
        general decoder (unsigned MAVLink 2 frames of fast-path types, back to back)."""
        if self.count >= MAX_LAYOUTS or sum(len(f) for f in frames) != len(data):
            return
        layout = tuple((f[7] | f[8] << 8 | f[9] << 16, f[1]) for f in frames)
        known = self._decoders.setdefault(_key(data), [])
        if any(seen == layout for seen, _ in known):
            return
        known.append((layout, _generate(layout, self._specs)))
        self.count += 1


def _generate(layout: Sequence[tuple[int, int]], specs: Mapping[int, Spec]) -> Decode:
    """The straight-line decode of one layout (module docstring)."""
    header = "<"
    expected: list[int] = []
    namespace: dict[str, Any] = {"_new": tuple.__new__, "_crc16": crc16}
    unpacks, crc_checks, records, frames = [], [], [], []
    at = 0
    for j, (msg_id, length) in enumerate(layout):
        spec = specs[msg_id]
        end = at + 12 + length
        # magic, length, incompat flags; compat flags, sequence, system, component skipped;
        # the message id's low 16 and high 8 bits; the payload and CRC skipped
        header += f"BBB4xHB{length}x2x"
        expected += [MAGIC_V2, length, 0, msg_id & 0xFFFF, msg_id >> 16]
        namespace.update({f"U{j}": spec.unpack, f"R{j}": spec.record, f"X{j}": spec.crc_extra})
        if length == spec.size:
            unpacks.append(f"    t{j} = U{j}(data[{at}:{end}])")
        elif length < spec.size:  # MAVLink 2 cuts the payload's trailing zeros
            namespace[f"P{j}"] = spec.pad[length:]
            unpacks.append(f"    t{j} = U{j}(data[{at}:{end - 2}] + P{j} + data[{end - 2}:{end}])")
        else:  # a longer payload is a newer message's: its known fields
            unpacks.append(f"    t{j} = U{j}(data[{at}:{at + 10 + spec.size}] + "
                           f"data[{end - 2}:{end}])")
        crc_checks.append(f"_crc16(data[{at + 1}:{end - 2}] + X{j}) != t{j}[-1]")
        if spec.groups is not None:
            namespace[f"G{j}"] = spec.groups
            records.append(f"_new(R{j}, G{j}(t{j}))")
        else:
            records.append(f"_new(R{j}, t{j})")
        frames.append(f"data[{at}:{end}]")
        at = end
    namespace["H"] = struct.Struct(header).unpack
    namespace["E"] = tuple(expected)
    source = "\n".join([
        "def decode(data):",
        "    if H(data) != E:",
        "        return None",
        *unpacks,
        f"    if {' or '.join(crc_checks)}:",
        "        return None",
        f"    return [{', '.join(records)}], [{', '.join(frames)}]",
    ])
    exec(compile(source, f"<layout of {len(layout)} frames>", "exec"), namespace)
    decode: Decode = namespace["decode"]
    return decode
