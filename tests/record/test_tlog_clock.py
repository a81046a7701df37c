"""The tlog's clocks on known frames: lockstep stamps are the epoch plus the latest SYSTEM_TIME
time_boot_ms seen (never going back), real-time stamps the wall clock; pymavlink reads both."""

from __future__ import annotations

import struct
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink import mavutil  # MAVLINK20 is set by conftest before this import
from pymavlink.dialects.v10 import common as mavlink1
from pymavlink.dialects.v20 import common as mavlink2

from gcs.record.recorder import RunRecorder
from gcs.record.tlog import TlogWriter, lockstep_time_ms

EPOCH = 1_800_000_000.25


def _mav() -> mavlink2.MAVLink:
    return mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)


def system_time(mav: mavlink2.MAVLink, t_ms: int) -> bytes:
    return bytes(mavlink2.MAVLink_system_time_message(1_767_225_600_000_000 + 1000 * t_ms,
                                                      t_ms).pack(mav))


def heartbeat(mav: mavlink2.MAVLink) -> bytes:
    return bytes(mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav))


def _read(path: Path) -> list[tuple[str, float]]:
    conn = mavutil.mavlink_connection(str(path))
    out = []
    while (msg := conn.recv_match()) is not None:
        out.append((msg.get_type(), msg._timestamp))
    conn.close()
    return out


def test_system_time_is_read_from_both_mavlink_versions() -> None:
    mav = _mav()
    assert lockstep_time_ms(system_time(mav, 123_456)) == 123_456
    # time 0 with time_unix_usec 0: MAVLink 2 drops the trailing zeros, payload of 1 byte
    zero = bytes(mavlink2.MAVLink_system_time_message(0, 0).pack(mav))
    assert zero[1] == 1 and lockstep_time_ms(zero) == 0
    v1 = bytes(mavlink1.MAVLink_system_time_message(5, 4321).pack(mavlink1.MAVLink(None)))
    assert v1[0] == 0xFE and lockstep_time_ms(v1) == 4321
    assert lockstep_time_ms(heartbeat(mav)) is None
    signer = _mav()  # a signed frame: the same header and payload, 13 bytes more at its end
    signer.signing.secret_key, signer.signing.sign_outgoing = bytes(range(32)), True
    signer.signing.timestamp, signer.signing.link_id = 1, 0
    signed = system_time(signer, 4242)
    assert signed[2] & 1 and lockstep_time_ms(signed) == 4242
    assert lockstep_time_ms(b"\xfd" + bytes(40)) is None and lockstep_time_ms(b"\xfd") is None


def test_lockstep_frames_are_stamped_on_the_granted_time(tmp_path: Path) -> None:
    mav = _mav()
    tlog = TlogWriter(tmp_path / "telemetry.tlog")
    tlog.stamp_lockstep(EPOCH)
    tlog.write(heartbeat(mav))  # before any grant: the epoch
    for t_ms in (0, 20, 40):
        tlog.write(system_time(mav, t_ms))  # the grant
        tlog.write(heartbeat(mav))  # what follows it
    tlog.write(system_time(mav, 20))  # a late acknowledgement of an older grant
    tlog.write(heartbeat(mav))
    tlog.write(system_time(mav, 100_000))  # 100 s of mission time
    tlog.write(heartbeat(mav))
    tlog.close()
    got = _read(tmp_path / "telemetry.tlog")
    offsets = [round(stamp - EPOCH, 6) for _, stamp in got]
    assert offsets == [0.0, 0.0, 0.0, 0.02, 0.02, 0.04, 0.04, 0.04, 0.04, 100.0, 100.0]
    assert [kind for kind, _ in got][:2] == ["HEARTBEAT", "SYSTEM_TIME"]


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(["grant", "grant v1", "heartbeat", "signed grant"]),
                          st.integers(0, 200_000)), max_size=40),
       st.lists(st.integers(1, 8), min_size=1, max_size=40))
def test_frames_written_together_are_stamped_as_one_by_one(
        tmp_path_factory: pytest.TempPathFactory, kinds: list[tuple[str, int]],
        batches: list[int]) -> None:
    """A datagram's frames in one write are stamped as the module says: the epoch plus the
    latest grant so far, a grant within the batch moving the clock for the frames after it."""
    mav, v1 = _mav(), mavlink1.MAVLink(None)
    signer = _mav()
    signer.signing.secret_key, signer.signing.sign_outgoing = bytes(range(32)), True
    signer.signing.timestamp, signer.signing.link_id = 1, 0
    frames = [system_time(mav, t) if kind == "grant" else system_time(signer, t)
              if kind == "signed grant" else heartbeat(mav) if kind == "heartbeat"
              else bytes(mavlink1.MAVLink_system_time_message(5, t).pack(v1))
              for kind, t in kinds]
    expected, latest = [], 0  # the definition: the epoch plus the latest grant so far
    for (kind, t), frame in zip(kinds, frames, strict=True):
        if kind != "heartbeat":
            latest = max(latest, t)
        expected.append(struct.pack(">Q", round(EPOCH * 1e6) + 1000 * latest) + frame)
    path = tmp_path_factory.mktemp("tlog") / "telemetry.tlog"
    tlog = TlogWriter(path)
    tlog.stamp_lockstep(EPOCH)
    k = 0
    for size in batches * (len(frames) // sum(batches) + 1):
        if k >= len(frames):
            break
        tlog.write_frames(frames[k:k + size])
        k += size
    tlog.close()
    assert path.read_bytes() == b"".join(expected)


def test_real_time_frames_are_stamped_on_the_wall_clock(tmp_path: Path) -> None:
    mav = _mav()
    tlog = TlogWriter(tmp_path / "telemetry.tlog")
    before = time.time()
    tlog.write(system_time(mav, 100_000))  # a vehicle's SYSTEM_TIME is no clock here
    tlog.write(heartbeat(mav))
    after = time.time()
    tlog.close()
    stamps = [stamp for _, stamp in _read(tmp_path / "telemetry.tlog")]
    assert all(before - 1e-6 <= s <= after + 1e-6 for s in stamps)


@pytest.mark.parametrize(("mode", "lockstep"), [("lockstep", True), ("realtime", False)])
def test_the_mission_written_chooses_the_clock(tmp_path: Path, mode: str,
                                               lockstep: bool) -> None:
    rec = RunRecorder(tmp_path, [1], 1, evaluation_window=1.0)
    writer = rec.tlog()
    assert writer.epoch_us is None  # no mission yet: the wall clock
    rec.write_mission({"name": "m", "clock": {"mode": mode, "speed": 1.0}})
    summary = rec.close("finished", {}, [])
    assert summary["clock"] == mode
    assert (writer.epoch_us == round(1e6 * summary["started_unix"])) is lockstep
    assert (writer.epoch_us is None) is not lockstep
