"""The simulator started before its mission is read (`gcs.sitl.early`): handed its options
and environment by the runner's first start, or stopped unused. Real subprocesses, real UDP."""

from __future__ import annotations

import os
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

import gcs.sitl.early as early
from gcs.sitl.vehicle_sim import HOST, SimStartError, free_port_range, start_simulator
from tests.helpers.flight import ROOT
from tests.helpers.simproc import STATION_COMPID, STATION_SYSID, wait_message


def _options(count: int) -> list[str]:
    listen = free_port_range(count)
    target = free_port_range(count, avoid=[range(listen, listen + count)])
    return ["--count", str(count), "--quiet", "--listen-base", str(listen),
            "--target-base", str(target)]


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        proc.wait(10)


def test_the_first_start_takes_the_early_simulator_which_then_answers() -> None:
    from pymavlink import mavutil

    options = _options(2)
    with early.started_early(True):
        proc = start_simulator(options)
        try:
            assert isinstance(proc, subprocess.Popen)
            assert "--args-fd" in proc.args  # the early process, not a new one
            assert early.take_early() is None  # taken once
            target = int(options[-1])
            conn = mavutil.mavlink_connection(f"udpin:{HOST}:{target + 1}",
                                              source_system=STATION_SYSID,
                                              source_component=STATION_COMPID)
            try:
                assert wait_message(conn, "HEARTBEAT", timeout=3.0).get_srcSystem() == 2
            finally:
                conn.close()
        finally:
            _stop(proc)
    assert proc.poll() is not None


def test_the_early_simulator_gets_the_environment_of_its_start() -> None:
    """The signing key travels in the environment (`--signing-key-env`): without it the
    simulator would refuse to start."""
    name = f"FORMATION_TEST_KEY_{uuid.uuid4().hex[:8]}"
    assert name not in os.environ
    with early.started_early(True):
        proc = start_simulator([*_options(1), "--signing-key-env", name],
                               env={name: "11" * 32})
        try:
            assert "--args-fd" in proc.args and proc.poll() is None
        finally:
            _stop(proc)
    with early.started_early(True), pytest.raises(SimStartError) as refused:
        start_simulator([*_options(1), "--signing-key-env", name])
    assert name in str(refused.value)


def test_an_early_simulator_nobody_takes_is_stopped() -> None:
    with early.started_early(True):
        pending = early._pending
        assert pending is not None and pending.proc.poll() is None
    assert pending.proc.poll() is not None
    assert early._pending is None


def _marked(mark: str) -> list[int]:
    """Processes whose environment holds ``mark``."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if mark.encode() in (entry / "environ").read_bytes():
                    found.append(int(entry.name))
            except OSError:
                continue
    return found


@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs /proc")
def test_a_refused_run_leaves_no_simulator_behind() -> None:
    mark = f"FORMATION_TEST_MARK={uuid.uuid4().hex}"
    env = {**os.environ, mark.split("=")[0]: mark.split("=")[1]}
    done = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "run", "missions/paper_lemniscate.yaml", "--duration",
         "-1"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == ["formation: --duration: expected > 0 s, got -1"]
    deadline = time.monotonic() + 5.0
    while _marked(mark) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _marked(mark) == []


@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs /proc")
def test_formation_run_flies_on_the_simulator_it_started_first(tmp_path: Path) -> None:
    mark = f"FORMATION_TEST_MARK={uuid.uuid4().hex}"
    env = {**os.environ, mark.split("=")[0]: mark.split("=")[1]}
    run = subprocess.Popen(
        [sys.executable, "-m", "gcs.cli", "run", "missions/paper_lemniscate.yaml", "--duration",
         "3", "--no-figures", "--quiet", "--out", str(tmp_path / "run")], cwd=ROOT, env=env,
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    simulators: set[bytes] = set()
    while run.poll() is None:
        for pid in _marked(mark):
            if pid != run.pid:
                try:
                    cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
                except OSError:
                    continue
                if b"vehicle_sim" in cmdline.split(b"\0"):  # not git, nor a fork's instant
                    simulators.add(cmdline)
        time.sleep(0.02)
    assert run.wait() == 0, run.stderr.read() if run.stderr else ""
    assert simulators and all(b"--args-fd" in cmd for cmd in simulators), simulators
    assert _marked(mark) == []


@pytest.mark.parametrize(("text", "wanted"), [
    ("name: a\n", True),  # vehicle_sim in one process is the default
    ("vehicle: {simulator: vehicle_sim}\n", True),
    ("vehicle: {simulator: px4}\n", False),
    ("vehicle: {simulator: ardupilot}\n", False),
    ("vehicle: {processes: per_vehicle}\n", False),
    ("[1, 2\n", False),  # not YAML: the loader says why, nothing is started
    ("- a list\n", False),
])
def test_a_simulator_is_started_early_only_for_missions_vehicle_sim_flies(
        tmp_path: Path, text: str, wanted: bool) -> None:
    mission = tmp_path / "m.yaml"
    mission.write_text(text)
    assert early.flies_vehicle_sim(str(mission)) is wanted
    assert early.flies_vehicle_sim(str(tmp_path / "missing.yaml")) is False


@pytest.mark.parametrize(("args", "given", "line"), [
    (["--args-fd", "99"], "", "vehicle_sim: --args-fd 99: Bad file descriptor"),
    (["--args-fd", "0"], "not json\n",
     'vehicle_sim: --args-fd 0: expected one line of JSON {"argv": [...], "env": {...}}'),
    (["--args-fd", "0"], '{"argv": ["--count", "0"], "env": {}}\n',
     "vehicle_sim: --count: expected at least 1 vehicle, got 0"),
])
def test_bad_options_on_the_descriptor_are_one_line_and_exit_2(
        args: list[str], given: str, line: str) -> None:
    done = subprocess.run([sys.executable, "-m", "vehicle_sim", *args], input=given,
                          capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [line]
