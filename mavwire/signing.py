"""MAVLink 2 signing as both sides use it: keys, timestamps, and a replay window that a
forger cannot move.

pymavlink's ``MAVLink.check_signature`` records a stream's timestamp *before* it checks the
signature, so a single forged frame stamped in the future makes every later genuine frame of
that (link, system, component) stream look like a replay: anyone on the network can lock a
vehicle away from its own signed station. `guard` replaces that check on one pymavlink
codec with one that verifies the signature first and moves the replay window only for a
frame that passed. Everything else (signing outgoing frames, ``allow_unsigned_callback``) is
pymavlink's.

Timestamps are 10 us units since 2015-01-01T00:00:00Z, 48 bits, per the MAVLink 2 spec.
"""

from __future__ import annotations

import hashlib
import hmac
import struct
import types

from pymavlink.dialects.v20 import common as mavlink

SIGNING_EPOCH_US = 1_420_070_400_000_000
"""2015-01-01T00:00:00Z in Unix us: the origin of signing timestamps."""
NEW_STREAM_SLACK = 6_000_000
"""A new stream may start at most this far (10 us units: one minute) behind our clock, as
pymavlink and the MAVLink spec have it."""
_TIMESTAMP = struct.Struct("<IH")


def timestamp_now(unix_us: int) -> int:
    """Signing timestamp (10 us units since 2015) of a Unix time in us (never negative)."""
    return max(0, (unix_us - SIGNING_EPOCH_US) // 10)


def signature_ok(key: bytes, frame: bytes | bytearray) -> bool:
    """Whether the last 6 bytes of a signed frame are SHA-256(key + frame[:-6])[:6]."""
    digest = hashlib.sha256(key + bytes(frame[:-6])).digest()[:6]
    return hmac.compare_digest(digest, bytes(frame[-6:]))


def check_signature(
    self: mavlink.MAVLink, msgbuf: bytearray, src_system: int, src_component: int
) -> bool:
    """pymavlink's check, in the safe order: signature, then timestamp, then the window."""
    signing = self.signing
    if signing.secret_key is None or not signature_ok(signing.secret_key, msgbuf):
        return False
    tlow, thigh = _TIMESTAMP.unpack(bytes(msgbuf[-12:-6]))
    timestamp = tlow + (thigh << 32)
    stream = (msgbuf[-13], src_system, src_component)
    last = signing.stream_timestamps.get(stream)
    if last is not None and timestamp <= last:
        return False  # a replay (or a genuine frame duplicated on the way)
    if last is None and timestamp + NEW_STREAM_SLACK < signing.timestamp:
        return False  # a new stream that starts too far in the past: a recorded frame
    signing.stream_timestamps[stream] = timestamp
    signing.timestamp = max(signing.timestamp, timestamp)
    return True


def guard(codec: mavlink.MAVLink) -> mavlink.MAVLink:
    """Make ``codec`` check incoming signatures with `check_signature`; returns it."""
    codec.check_signature = types.MethodType(check_signature, codec)  # type: ignore[method-assign]
    return codec


UNSIGNED_ALLOWED = frozenset({0, 109})
"""HEARTBEAT and RADIO_STATUS: what a signed link may still take unsigned (MAVLink spec)."""


def key_from_text(text: str) -> bytes:
    """The 32-byte secret: 64 hex digits as they are, anything else the SHA-256 of it as a
    passphrase (as MAVProxy's ``signing setup``). Raises ValueError on an empty text."""
    text = text.strip()
    if not text:
        raise ValueError("expected 64 hex digits or a passphrase, got nothing")
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    return hashlib.sha256(text.encode()).digest()


def sign_link(codec: mavlink.MAVLink, key: bytes, unix_us: int, link_id: int = 0) -> None:
    """Sign everything ``codec`` sends and accept only signed frames (but HEARTBEAT and
    RADIO_STATUS), with the replay window of `check_signature`."""
    guard(codec)
    signing = codec.signing
    signing.secret_key = key
    signing.sign_outgoing = True
    signing.link_id = link_id
    signing.timestamp = max(signing.timestamp, timestamp_now(unix_us))
    signing.allow_unsigned_callback = lambda _mav, msg_id: msg_id in UNSIGNED_ALLOWED
