"""Giving an autopilot the mission's signing key the way ArduPilot takes it: SETUP_SIGNING.

ArduPilot (GCS_Signing.cpp, ``handle_setup_signing``) stores the key and initial timestamp of
a SETUP_SIGNING message and signs on every MAVLink channel at once; it refuses while armed
(STATUSTEXT "ERROR: Won't setup signing when armed"), so the station keys each vehicle right
after discovery, long before arming. Its first outgoing timestamp is the initial one plus a
minute (a margin against replays after a reboot). From then on it signs everything and takes
only signed frames, except on its SERIAL0 (channel 0, "assumed to be secure", USB on a
flight controller: it accepts unsigned frames there whatever the key). The SITL spawner
therefore connects signed missions to SERIAL1 (`gcs.sitl.autopilot`).

The station sends SETUP_SIGNING once, unsigned (an unkeyed vehicle takes nothing else),
never into the telemetry log (the message carries the key in clear), then signs the link and
waits for a frame of the vehicle that verifies with the key: one line names a vehicle that is
armed, refuses, or never signs with it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from pymavlink.dialects.v20 import common as mavlink

from gcs.link.network import VEHICLE_COMPID, LinkError, Network
from mavwire.signing import counts, sign_link, timestamp_now

KEY_TIMEOUT = 5.0
"""Wall s for a keyed vehicle's first frame signed with the key."""
REFUSALS = ("Won't setup signing", "Failed to save signing key")
"""ArduPilot's STATUSTEXT when it does not take a key."""


def give_keys(net: Network, sysids: Sequence[int], key: bytes,
              report: Callable[[str], None] | None = None, timeout: float = KEY_TIMEOUT) -> None:
    """SETUP_SIGNING with ``key`` to each (disarmed) vehicle, then a signed link to it; raises
    LinkError (one line) naming each vehicle that is armed, refused or never signed."""
    armed = [s for s in sysids if _armed(net, s)]
    if armed:
        raise LinkError("signing: ArduPilot takes a key only while disarmed, and "
                        + ", ".join(f"vehicle {s} at {net.links[s].url}" for s in armed)
                        + " is armed")
    marks = {s: len(net.links[s].statustext) for s in sysids}
    good = {}
    for sysid in sysids:
        link = net.links[sysid]
        now_us = int(time.time() * 1e6)
        msg = mavlink.MAVLink_setup_signing_message(sysid, VEHICLE_COMPID, key,
                                                    timestamp_now(now_us))
        mav = link.mav
        frame = msg.pack(mav)  # framed here and written past the send callback: no tlog copy
        mav.seq = (mav.seq + 1) % 256
        link.conn.write(frame)
        link.stats.tx += 1
        sign_link(mav, key, now_us)
        good[sysid] = mav.signing.goodsig_count

    def signed() -> bool:
        return all(net.links[s].mav.signing.goodsig_count > good[s] for s in sysids)

    net.wait_for(signed, timeout)
    failed = []
    for sysid in sysids:
        link = net.links[sysid]
        if link.mav.signing.goodsig_count > good[sysid]:
            continue
        texts = [t for t in link.statustext[marks[sysid]:] if any(r in t for r in REFUSALS)]
        tally = counts(link.mav)
        why = (f"it refused: {texts[-1]}" if texts else
               f"its signatures do not verify ({tally.bad_signature} refused)"
               if tally.bad_signature else
               f"it still sends unsigned frames ({tally.unsigned} refused)" if tally.unsigned
               else "nothing signed came back")
        failed.append(f"vehicle {sysid} at {link.url}: {why}")
    if failed:
        raise LinkError(f"signing: SETUP_SIGNING not taken within {timeout:g} s by "
                        + "; ".join(failed))
    if report is not None:
        report("station: signing key given (SETUP_SIGNING) to vehicles "
               + ", ".join(map(str, sysids)) + "; every frame signed from here on")
        for sysid in sysids:
            if on_serial0(net.links[sysid].url):
                report(f"station: vehicle {sysid} at {net.links[sysid].url} is on what looks "
                       "like ArduPilot's SERIAL0 (SITL TCP 5760 + 10 N, or USB), where it "
                       "takes unsigned frames whatever its key: connect to a telemetry port "
                       "(SITL SERIAL1, 5762 + 10 N) for signing to protect the vehicle")


def on_serial0(url: str) -> bool:
    """Whether a connection string looks like ArduPilot's SERIAL0: SITL's TCP 5760 + 10 N or
    a USB serial device (a guess from the address alone, for a warning)."""
    parts = url.split(":")
    if parts[0] == "tcp" and len(parts) == 3 and parts[2].isdigit():
        port = int(parts[2])
        return 5760 <= port < 5760 + 10 * 256 and port % 10 == 0
    return "ttyACM" in url or "usbmodem" in url


def _armed(net: Network, sysid: int) -> bool:
    hb = net.links[sysid].latest.get("HEARTBEAT")
    return hb is not None and bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
