"""Nothing lost: a station stopped by SIGTERM or SIGKILL, a vehicle process that crashes, a disk
that fills up under the record: the run says how it ended where it can (exit code, one line,
summary.json) and what was recorded before is intact and readable, log.csv and the tlog up to
within a second of the end. (SIGINT: tests/run/test_flight.py.)"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

from gcs.errors import EXIT_FAILED
from gcs.mission.loading import load_mission
from gcs.record import files as record_files
from gcs.record.log_csv import load_log
from gcs.run.fly import fly
from tests.helpers.flight import MISSIONS, ROOT

PAPER = MISSIONS / "paper_lemniscate.yaml"


def start(out: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "gcs.cli", "run", str(PAPER), "--out", str(out), "--quiet",
         "--no-figures", *extra],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "MAVLINK20": "1"})


def wait_rows(out: Path, rows: int, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        log = out / "log.csv"
        if log.exists() and log.read_text().count("\n") > rows:
            return
        time.sleep(0.05)
    raise AssertionError(f"no {rows} rows in {out / 'log.csv'}")


def children(pid: int) -> list[int]:
    with open(f"/proc/{pid}/task/{pid}/children") as f:
        return [int(p) for p in f.read().split()]


def alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def tlog_frames(path: Path) -> list[Any]:
    """Every message of a tlog (pymavlink reads it to its end or to a cut-off last frame)."""
    log = mavutil.mavlink_connection(str(path))
    out = []
    while (msg := log.recv_match()) is not None:
        if msg.get_type() != "BAD_DATA":
            out.append(msg)
    return out


def one_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    return lines[0]


def readable(out: Path) -> tuple[dict[str, Any], list[Any]]:
    """log.csv and the tlog parse; summary.json is whole JSON. Returns (log, tlog messages)."""
    log = load_log(out)
    assert len(log["t"]) > 0
    json.loads((out / "summary.json").read_text())
    msgs = tlog_frames(out / "telemetry.tlog")
    assert any(m.get_type() == "LOCAL_POSITION_NED" for m in msgs)
    return log, msgs


@pytest.mark.serial  # a real-time flight: alone on quiet cores
def test_sigterm_ends_the_run_interrupted_with_its_record(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = start(out, "--clock", "realtime", "--speed", "2")
    wait_rows(out, 50)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130
    assert one_line(err).startswith("interrupted: ")
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"
    log, _ = readable(out)
    assert len(log["t"]) >= 50


@pytest.mark.serial  # a real-time flight: alone on quiet cores
def test_sigkill_of_the_station_leaves_the_record_to_the_last_second(tmp_path: Path) -> None:
    """No status can be written by a killed process: summary.json stays "running" (the honest
    word for a run that never ended), the files hold everything up to within a second of the
    kill, and the simulator dies with its station."""
    out = tmp_path / "run"
    proc = start(out, "--clock", "realtime")
    wait_rows(out, 150)
    sims = children(proc.pid)
    assert sims, "no simulator process under the station"
    proc.kill()
    killed = time.time()
    proc.communicate(timeout=10)
    log, msgs = readable(out)
    assert json.loads((out / "summary.json").read_text())["status"] == "running"
    last_frame = max(m._timestamp for m in msgs)
    print(f"\nrows {len(log['t'])} (t up to {log['t'][-1]:.2f} s); last tlog frame "
          f"{killed - last_frame:.3f} s before the kill, log.csv written "
          f"{killed - (out / 'log.csv').stat().st_mtime:.3f} s before")
    assert killed - last_frame < 1.0
    assert killed - (out / "log.csv").stat().st_mtime < 1.0
    deadline = time.monotonic() + 5
    while any(alive(p) for p in sims) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(alive(p) for p in sims), "the simulator outlived its station"


@pytest.mark.serial  # a real-time flight: alone on quiet cores
def test_a_crashed_vehicle_process_ends_the_run_in_one_line(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = start(out, "--clock", "realtime", "--speed", "2")
    wait_rows(out, 100)
    for pid in children(proc.pid):
        os.kill(pid, signal.SIGKILL)
    _, err = proc.communicate(timeout=60)
    line = one_line(err)
    summary = json.loads((out / "summary.json").read_text())
    assert proc.returncode == EXIT_FAILED, err
    assert summary["status"] in ("vehicle_lost", "degraded") and line.startswith(
        summary["status"] + ": "), line
    assert "the simulator reported: vehicle_sim exited with code -9" in line, line
    assert "vehicle 1" in line, line
    print("\n" + line)
    log, _ = readable(out)
    assert len(log["t"]) >= 100


def _tiny_disk(path: Path, size_kb: int) -> bool:
    path.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_kb}k", "tmpfs",
                           str(path)], capture_output=True)
    return done.returncode == 0


@pytest.mark.slow
def test_a_full_disk_stops_the_run_and_keeps_what_was_written(tmp_path: Path) -> None:
    """The record on a 256 kB tmpfs: the lockstep flight fills it within seconds (with
    --runslow; the injected error below is the same test in CI)."""
    disk = tmp_path / "tiny"
    if not _tiny_disk(disk, 256):
        pytest.skip("cannot mount a tmpfs here (needs root): the injected error test covers it")
    try:
        out = disk / "run"
        proc = start(out, "--duration", "60")
        _, err = proc.communicate(timeout=120)
        line = one_line(err)
        assert proc.returncode == EXIT_FAILED, err
        assert line.startswith("record_failed: cannot write the record: ") and (
            "No space left on device" in line), line
        print("\n" + line)
        log, _ = readable(out)
        assert log["t"][-1] > 1.0
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)


class _FillingFile:
    """A file that takes ``budget`` bytes, then fails as a full disk does."""

    def __init__(self, f: Any, budget: list[int]) -> None:
        self._f, self._budget = f, budget

    def write(self, data: Any) -> int:
        self._budget[0] -= len(data)
        if self._budget[0] < 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return self._f.write(data)  # type: ignore[no-any-return]

    def __getattr__(self, name: str) -> Any:
        return getattr(self._f, name)


def test_an_injected_write_error_stops_the_run_and_keeps_what_was_written(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The same, with ENOSPC injected at the record's file layer after 300 kB (in-process;
    the vehicles are a real vehicle_sim process)."""
    budget = [300_000]
    real_open = open

    def filling_open(path: Any, mode: str = "r", **kwargs: Any) -> Any:
        return _FillingFile(real_open(path, mode, **kwargs), budget)

    monkeypatch.setattr(record_files, "open", filling_open, raising=False)
    out = tmp_path / "run"
    result = fly(load_mission(PAPER), out, duration=60.0)
    assert (result.status, result.exit_code) == ("record_failed", EXIT_FAILED)
    assert "No space left on device" in result.reason and "\n" not in result.reason
    log, _ = readable(out)
    assert log["t"][-1] > 1.0
    print(f"\n{result.reason}; {len(log['t'])} rows kept")


def test_an_out_folder_that_cannot_be_made_is_one_line_and_exit_2(tmp_path: Path) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder\n")
    proc = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "run", str(PAPER), "--out", str(blocker / "run"),
         "--quiet"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    line = one_line(proc.stderr)
    assert f"--out {blocker / 'run'}: cannot write the record" in line, line
