"""gcs.record.files on a device that is always full (/dev/full: every write that reaches it
fails with ENOSPC): the error is kept, never raised, and turns into the record_failed stop."""

from __future__ import annotations

from pathlib import Path

import pytest

from gcs.record.events import EventLog
from gcs.record.files import RecordFile, record_failure
from gcs.record.tlog import TlogWriter

FULL = Path("/dev/full")
needs_dev_full = pytest.mark.skipif(not FULL.exists(), reason="no /dev/full on this system")


@needs_dev_full
def test_a_full_device_is_an_error_kept_not_raised() -> None:
    f = RecordFile(FULL)
    assert f.write("buffered, not yet written\n")  # in the buffer: no error yet
    assert f.error is None
    assert not f.write("and flushed\n", flush=True)
    assert f.error == "full: No space left on device"
    assert not f.write("later rows are dropped\n", flush=True)
    f.close()  # no raise either
    stop = record_failure(None, f)
    assert stop is not None and stop.status == "record_failed"
    assert stop.reason == ("cannot write the record: full: No space left on device; what was "
                           "written before it is kept")


@needs_dev_full
def test_the_tlog_and_the_event_log_keep_the_error_too() -> None:
    tlog = TlogWriter(FULL)
    for _ in range(2000):  # 8-byte stamp + frame, past the write buffer
        tlog.write(b"\xfd" + bytes(40))
    tlog.close()
    assert tlog.file.error is not None and tlog.frames < 2000
    events = EventLog(FULL)
    events.write(0.0, "takeoff")
    assert events.file.error == "full: No space left on device"
    events.close()


def test_a_healthy_file_has_no_failure(tmp_path: Path) -> None:
    f = RecordFile(tmp_path / "log.csv")
    assert f.write("t\n", flush=True)
    f.close()
    assert record_failure(f) is None and (tmp_path / "log.csv").read_text() == "t\n"
