"""A campaign's runs forked from a warmed interpreter: no start-up cost per run.

A run started as a new ``formation run`` process spends about 2 s of CPU before it flies
(two interpreters: the station's imports and compiled kernels, then the simulator's), a
fifth of a paper flight's CPU. Here each worker keeps one warmed process, multiprocessing's
fork server, which has imported the station and the simulator and loaded their compiled code
once (`gcs.campaign.warmup`). Each run is a child forked from it: the same ``formation run``
command line (`gcs.cli.main`) in its own process, which starts its simulator by forking
itself (`gcs.sitl.forked`). The record is the same byte for byte as a fresh process's
(``tests/campaign/test_warm_runs.py``).

The child dies with the fork server, which ends with its worker; a run that outlives its
timeout gets SIGTERM (``formation run`` then stops its vehicles and closes its record) and
SIGKILL 10 s later, as a fresh process does.
"""

from __future__ import annotations

import multiprocessing
import os
import runpy
import sys
from pathlib import Path
from typing import Any

__all__ = ["PRELOAD", "can_fork", "fly_forked"]

PRELOAD = ["gcs.cli", "gcs.api", "gcs.view.cli", "gcs.view.progress", "gcs.campaign.warmup"]
"""The modules the fork server imports once: the command line's, then the warm-up's."""

_context: Any = None


def can_fork() -> bool:
    """Whether this process may start runs from a fork server: a POSIX system, and not a
    daemonic process (a Dask worker is one unless ``distributed.worker.daemon`` is false, as
    `gcs.campaign.workers.cluster_client` sets it; a worker that is runs fresh processes)."""
    return hasattr(os, "fork") and not multiprocessing.current_process().daemon


def _fork_server() -> Any:
    """This worker's fork-server context, preloading `PRELOAD` (started on first use)."""
    global _context
    if _context is None:
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(PRELOAD)
        _context = context
    return _context


def _run(argv: list[str], stderr_path: str, env: dict[str, str]) -> None:
    """In the forked child: ``formation ARGV`` with stdout to /dev/null and stderr to
    ``stderr_path``, run as ``python -m gcs.cli ARGV`` runs it; its exit code is the child's."""
    from gcs.sitl.forked import fork_simulators
    from gcs.sitl.processes import die_with_parent

    die_with_parent()
    err = os.open(stderr_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(err, 2)
    os.close(err)
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.close(null)
    os.environ.update(env)
    fork_simulators()
    sys.argv = ["formation", *argv]
    runpy.run_module("gcs.cli", run_name="__main__", alter_sys=True)


def fly_forked(argv: list[str], env: dict[str, str], timeout_s: float,
               stderr_path: Path) -> tuple[int | None, str, bool]:
    """Run ``formation ARGV`` in a child of the warmed fork server, at most ``timeout_s`` wall
    s; returns (exit code, its stderr, whether it was stopped at the timeout). ``env``:
    variables added to its environment; ``stderr_path``: a scratch file, removed after."""
    process = _fork_server().Process(target=_run, args=(argv, str(stderr_path), env),
                                     name="formation-run")
    process.start()
    timed_out = False
    try:
        process.join(timeout_s)
        if process.exitcode is None:
            timed_out = True
            _stop(process)
    except BaseException:
        _stop(process)
        raise
    try:
        stderr = "" if timed_out else stderr_path.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:  # died before it opened the file
        stderr = ""
    stderr_path.unlink(missing_ok=True)
    return process.exitcode, stderr, timed_out


def _stop(process: Any) -> None:
    process.terminate()
    process.join(10.0)
    if process.exitcode is None:
        process.kill()
        process.join()
