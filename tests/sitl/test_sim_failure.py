"""A simulator that dies mid-flight: the run ends ``vehicle_lost`` (exit 1) and its line says
what the simulator left behind, not only that the vehicles fell silent."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from tests.helpers.flight import MISSIONS, ROOT


def _children(pid: int) -> list[int]:
    text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    return [int(p) for p in text.split()]


def test_a_simulator_killed_in_flight_is_named_in_the_status_line(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "gcs.cli", "run", str(MISSIONS / "paper_lemniscate.yaml"),
         "--out", str(out), "--quiet", "--duration", "100"],  # seconds of wall time at 30x
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
        env={**os.environ, "MAVLINK20": "1"},
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 300
        log = out / "log.csv"
        # flying: a few rows logged (the simulator is the station's only child)
        while not (log.exists() and log.read_text().count("\n") > 20):
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.02)
        (sim,) = _children(proc.pid)
        os.kill(sim, signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 1, stderr
    assert json.loads((out / "summary.json").read_text())["status"] == "vehicle_lost"
    line = (stdout + stderr).strip().splitlines()[-1]
    assert line.startswith("vehicle_lost: "), line
    assert "the simulator reported: vehicle_sim exited with code -9" in line, line
