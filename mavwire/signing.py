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
from dataclasses import dataclass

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


@dataclass
class SigningCounts:
    """Frames a signed link refused, by why (what a vehicle or station reports)."""

    unsigned: int = 0
    """Unsigned frames of a type that must be signed."""
    bad_signature: int = 0
    """Signatures that do not verify: the wrong key, a forgery, a corrupted frame."""
    replayed: int = 0
    """Genuine signatures with a timestamp not newer than the stream's last: a replay of a
    frame captured earlier (or a stale one from an earlier connection)."""
    stale: int = 0
    """Genuine signatures starting a new stream more than a minute behind our clock."""
    failed_check: bool = False
    """The frame being parsed failed `check_signature` (so the unsigned callback that
    pymavlink calls next must not count it again)."""

    @property
    def total(self) -> int:
        return self.unsigned + self.bad_signature + self.replayed + self.stale


def counts(codec: mavlink.MAVLink) -> SigningCounts:
    """The refusals of a codec `guard` watches (zeros for one never guarded)."""
    found = getattr(codec.signing, "counts", None)
    return found if isinstance(found, SigningCounts) else SigningCounts()


def check_signature(
    self: mavlink.MAVLink, msgbuf: bytearray, src_system: int, src_component: int
) -> bool:
    """pymavlink's check, in the safe order: signature, then timestamp, then the window;
    every refusal counted by cause (`SigningCounts`)."""
    signing = self.signing
    tally: SigningCounts = signing.counts
    if signing.secret_key is None or not signature_ok(signing.secret_key, msgbuf):
        tally.bad_signature += 1
        tally.failed_check = True
        return False
    tlow, thigh = _TIMESTAMP.unpack(bytes(msgbuf[-12:-6]))
    timestamp = tlow + (thigh << 32)
    stream = (msgbuf[-13], src_system, src_component)
    last = signing.stream_timestamps.get(stream)
    if last is not None and timestamp <= last:
        tally.replayed += 1  # a replay (or a genuine frame duplicated on the way)
        tally.failed_check = True
        return False
    if last is None and timestamp + NEW_STREAM_SLACK < signing.timestamp:
        tally.stale += 1  # a new stream that starts too far in the past: a recorded frame
        tally.failed_check = True
        return False
    signing.stream_timestamps[stream] = timestamp
    signing.timestamp = max(signing.timestamp, timestamp)
    return True


def guard(codec: mavlink.MAVLink) -> mavlink.MAVLink:
    """Make ``codec`` check incoming signatures with `check_signature` (counting refusals in
    ``codec.signing.counts``); returns it."""
    if not isinstance(getattr(codec.signing, "counts", None), SigningCounts):
        codec.signing.counts = SigningCounts()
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
    tally: SigningCounts = signing.counts

    def allow_unsigned(_mav: mavlink.MAVLink, msg_id: int) -> bool:
        # pymavlink asks this for unsigned frames and for frames that failed the check
        failed, tally.failed_check = tally.failed_check, False
        if msg_id in UNSIGNED_ALLOWED:
            return True
        if not failed:
            tally.unsigned += 1
        return False

    signing.allow_unsigned_callback = allow_unsigned
