"""The `formation` command as a subprocess from the checkout's root, a flight's summary.json,
and a shipped mission with some of its top-level keys changed (written to a test's folder)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import yaml

from gcs.run.warm import can_fork, run_forked

ROOT = Path(__file__).resolve().parents[2]
"""The checkout: tests/helpers/flight.py is two folders below it."""
MISSIONS = ROOT / "missions"


def formation(*args: str, timeout: float = 900, figures: bool = False,
              fresh: bool = False) -> subprocess.CompletedProcess[str]:
    """`formation ARGS...` run to its end (timeout in wall seconds), output captured. A
    `run` draws no figures unless ``figures`` (``--no-figures``: drawing them costs about 6 s
    of CPU a flight, which only the tests of the figures need; `tests/run/test_flight.py`
    checks that a run draws them).

    The command is a process of its own, forked from a warmed interpreter (`gcs.run.warm`:
    the same command line, environment and working folder, without the 1-2 s of CPU a new
    interpreter spends importing and loading compiled code); ``fresh``: a new interpreter,
    ``python -m gcs.cli ARGS``, as a user starts it (every call so with FORMATION_TESTS_FRESH=1
    in the environment)."""
    if args and args[0] == "run" and not figures and "--no-figures" not in args:
        args = (*args, "--no-figures")
    command = [sys.executable, "-m", "gcs.cli", *args]
    env = {**os.environ, "MAVLINK20": "1"}
    if fresh or os.environ.get("FORMATION_TESTS_FRESH") == "1" or not can_fork():
        return subprocess.run(command, capture_output=True, text=True, timeout=timeout,
                              cwd=ROOT, env=env)
    done = run_forked(list(args), timeout, env, ROOT)
    if done.timed_out:
        raise subprocess.TimeoutExpired(command, timeout, done.stdout, done.stderr)
    code = done.returncode if done.returncode is not None else -9
    return subprocess.CompletedProcess(command, code, done.stdout, done.stderr)


def python_module(module: str, *args: str, timeout: float = 300
                  ) -> subprocess.CompletedProcess[str]:
    """`python -m MODULE ARGS...` from the checkout's root, run to its end, output captured."""
    return subprocess.run([sys.executable, "-m", module, *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT,
                          env={**os.environ, "MAVLINK20": "1"})


def fly(mission: Path, out: Path, *extra: str, figures: bool = False) -> dict:
    """`formation run MISSION --out OUT --quiet EXTRA...`, which must succeed; its summary
    (figures drawn only if asked, see `formation`)."""
    proc = formation("run", str(mission), "--out", str(out), "--quiet", *extra,
                     figures=figures)
    assert proc.returncode == 0, proc.stderr
    return json.loads((out / "summary.json").read_text())


def processes_in(folder: Path) -> list[int]:
    """Process ids whose working folder is ``folder`` or inside it (Linux /proc): what a
    run started there (an autopilot runs in its vehicle's folder of the run)."""
    top = folder.resolve()
    pids = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cwd = (proc / "cwd").resolve(strict=True)
        except OSError:  # gone, or not ours to read
            continue
        if cwd.is_relative_to(top):
            pids.append(int(proc.name))
    return pids


def failure_context(out: Path, lines: int = 12) -> str:
    """What a failed flight's record says about it, for an assertion's message (the run
    folder goes with the test's temporary folder): events.log's last ``lines`` and the
    summary's timing (late and missed ticks, every vehicle's oldest telemetry)."""
    parts = []
    events = out / "events.log"
    if events.is_file():
        parts.append("events.log, last lines:\n" + "\n".join(
            events.read_text(errors="replace").splitlines()[-lines:]))
    summary = out / "summary.json"
    if summary.is_file():
        try:
            timing = json.loads(summary.read_text()).get("timing") or {}
        except ValueError:
            timing = {}
        keep = ("late_ticks", "missed_ticks", "max_telemetry_age_ms_per_vehicle")
        parts.append("timing: " + json.dumps({k: timing.get(k) for k in keep}))
    return "\n".join(parts)


def with_changes(tmp_path: Path, name: str, **changes: object) -> Path:
    """The shipped mission ``name`` with top-level keys replaced, as tmp_path/name."""
    data = yaml.safe_load((MISSIONS / name).read_text())
    data.update(changes)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path
