"""One campaign run, as a Dask worker executes it: the ``formation run`` command in its own
process on a mission file of its own, bounded in wall time, its summary read back as a row.

The run is the same command a user types (``python -m gcs.cli run MISSION --out DIR --quiet
--no-figures``): it picks its own free loopback ports and starts its own simulator, so runs
on one machine never share a socket or a process. By default the run's process is forked
from the worker's warmed interpreter (`gcs.run.warm`: no start-up cost per run); with
``fresh`` in the job, or on a worker that may not have children of its own, it is a new
interpreter. A run that outlives its timeout gets SIGTERM (``formation run`` then stops its
vehicles and closes its record), SIGKILL 10 s later, and is recorded ``timeout``; a run that
ends without a summary is recorded ``error`` with its last line of stderr. Paths are the
client's: with a remote scheduler, the output folder must be on a file system the workers
share.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path
from typing import Any

import yaml

from gcs.campaign.figures import collect, figures
from gcs.record.summary import read_summary
from gcs.run.command import formation_command
from gcs.run.warm import Completed, can_fork, run_forked
from gcs.sitl.processes import die_with_parent

__all__ = ["MISSION_FILE", "fly_run"]

MISSION_FILE = "campaign_mission.yaml"
"""The run's mission as the campaign wrote it (the record's mission.yaml is the resolved one)."""
KEEP_WITH_SUMMARY = ("summary.json", "mission.yaml", MISSION_FILE, "events.log")
def _stop(proc: subprocess.Popen[str]) -> None:
    proc.terminate()
    try:
        proc.communicate(timeout=10.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()


def _last_line(text: str) -> str:
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return lines[-1] if lines else ""


def _reason(stderr: str, status: str) -> str:
    """The run's one-line reason from its last stderr line (``status: reason; record in``)."""
    line = _last_line(stderr)
    line = line.split("; record in ")[0]
    return line.removeprefix(f"{status}: ").removeprefix("formation: ")


def _fly_fresh(args: list[str], timeout_s: float, env: dict[str, str]) -> Completed:
    """``formation ARGS`` as a new process, as `gcs.run.warm.run_forked` forks it."""
    proc = subprocess.Popen(formation_command(*args), stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=env, preexec_fn=die_with_parent)
    try:
        _, stderr = proc.communicate(timeout=timeout_s)
        return Completed(proc.returncode, "", stderr, False)
    except subprocess.TimeoutExpired:
        _stop(proc)
        return Completed(proc.returncode, "", "", True)
    except BaseException:
        _stop(proc)
        raise


def fly_run(job: dict[str, Any]) -> dict[str, Any]:
    """Fly one run; returns its row (status, reason, exit code, wall time, figures). Keys of
    ``job``: run_dir, mission (plain data), duration (s or None), timeout_s, keep ('all' or
    'summary'), collect (column -> summary path), fresh (true: a new process, not forked from
    the worker's warmed one: `gcs.run.warm`)."""
    run_dir = Path(job["run_dir"])
    if run_dir.exists():  # what an interrupted attempt left
        shutil.rmtree(run_dir)
    run_dir.mkdir(parents=True)
    mission_file = run_dir / MISSION_FILE
    mission_file.write_text(yaml.safe_dump(job["mission"], sort_keys=False), encoding="utf-8")
    args = ["run", str(mission_file), "--out", str(run_dir), "--quiet", "--no-figures"]
    if job.get("duration") is not None:
        args += ["--duration", repr(float(job["duration"]))]
    timeout_s = float(job["timeout_s"])
    start = time.perf_counter()
    env = dict(os.environ, MPLBACKEND="Agg")
    fly = _fly_fresh if job.get("fresh") or not can_fork() else run_forked
    done = fly(args, timeout_s, env)
    returncode, timed_out = done.returncode, done.timed_out
    stderr = "" if timed_out else done.stderr
    wall = time.perf_counter() - start
    summary = read_summary(run_dir)
    if timed_out:
        status = "timeout"
        reason = f"stopped after {float(job['timeout_s']):g} s of wall time"
    elif "status" in summary:
        status = str(summary["status"])
        reason = _reason(stderr, status) or status
        if status == "finished" and returncode != 0:
            status, reason = "error", f"exit code {returncode} after a finished flight"
    else:
        status = "error"
        reason = _reason(stderr, "") or f"exit code {returncode}, no summary.json"
    if job.get("keep") == "summary":
        for item in run_dir.iterdir():
            if item.name not in KEEP_WITH_SUMMARY:
                shutil.rmtree(item) if item.is_dir() else item.unlink()
    row: dict[str, Any] = {"status": status, "reason": reason, "exit_code": returncode,
                           "wall_s": wall, "worker_host": os.uname().nodename}
    row |= figures(summary)
    row |= collect(summary, job.get("collect", {}))
    return row
