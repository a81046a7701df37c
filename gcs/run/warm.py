"""``formation`` commands forked from a warmed interpreter: no start-up cost per command.

A new ``formation run`` process spends about 2 s of CPU before it flies (two interpreters:
the station's imports and compiled kernels, then the simulator's), a fifth of a paper
flight's CPU. Here a process keeps one warmed process, multiprocessing's fork server, which
has imported the command line, the station and the simulator and loaded their compiled code
once (`PRELOAD`, `gcs.run.warmup`). Each command is a child forked from it: the same command
line (`gcs.cli.main`, as ``python -m gcs.cli ARGS`` runs it) in its own process, with the
environment and working folder given and its output captured; a ``run`` starts its simulator by
forking itself (`gcs.sitl.forked`). A campaign's runs are started so (`gcs.campaign.task`),
and the tests' flights; the record is the same byte for byte as a new process's
(``tests/campaign/test_warm_runs.py``).

As with any multiprocessing start, a script that calls `run_forked` at its top level needs the
``if __name__ == "__main__":`` guard: each child imports the caller's main module first.

The child dies with the fork server, which ends with the process that started it; a command
that outlives its timeout gets SIGTERM (``formation run`` then stops its vehicles and closes
its record) and SIGKILL 10 s later, as a new process does.
"""

from __future__ import annotations

import importlib
import multiprocessing
import os
import sys
import tempfile
from pathlib import Path
from typing import Any, NamedTuple

__all__ = ["PRELOAD", "Completed", "can_fork", "run_forked"]

PRELOAD = ["gcs.cli", "gcs.api", "gcs.view.cli", "gcs.view.progress", "gcs.run.warmup"]
"""The modules the fork server imports once: the command line's, then the warm-up's."""

_context: Any = None


def can_fork() -> bool:
    """Whether this process may start commands from a fork server: a POSIX system, and not a
    daemonic process (a Dask worker is one unless ``distributed.worker.daemon`` is false, as
    `gcs.campaign.workers.cluster_client` sets it; a worker that is runs new processes)."""
    return hasattr(os, "fork") and not multiprocessing.current_process().daemon


def _fork_server() -> Any:
    """This process's fork-server context, preloading `PRELOAD` (started on first use)."""
    global _context
    if _context is None:
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(PRELOAD)
        _context = context
    return _context


def _redirect(fd: int, path: str) -> None:
    target = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(target, fd)
    os.close(target)


def _run(argv: list[str], env: dict[str, str], cwd: str, stdout_path: str,
         stderr_path: str) -> None:
    """In the forked child: ``python -m gcs.cli ARGV`` in ``cwd`` with the environment
    ``env``, standard output and error to the files named; the command's exit code is the
    child's."""
    from gcs.sitl.forked import fork_simulators
    from gcs.sitl.processes import die_with_parent

    die_with_parent()
    _redirect(1, stdout_path)
    _redirect(2, stderr_path)
    os.chdir(cwd)
    os.environ.clear()
    os.environ.update(env)
    fork_simulators()
    # The command line sits above this package; it is named here as `formation_command` names
    # it for a new interpreter (``-m gcs.cli``), and is in this process already (`PRELOAD`).
    command_line = importlib.import_module("gcs.cli")
    sys.argv = [command_line.__file__ or "formation", *argv]
    sys.exit(command_line.main(argv))


class Completed(NamedTuple):
    """How a forked command ended: exit code (-N after signal N), its output, and whether it
    was stopped at its timeout (then its output is what it wrote until then)."""

    returncode: int | None
    stdout: str
    stderr: str
    timed_out: bool


def run_forked(argv: list[str], timeout_s: float | None = None, env: dict[str, str] | None = None,
               cwd: Path | None = None) -> Completed:
    """Run ``formation ARGV`` in a child of the warmed fork server, for at most ``timeout_s``
    wall s (None: no bound), its standard output and error captured. ``env``: its whole
    environment (default this process's); ``cwd``: its working folder (default this
    process's)."""
    with tempfile.TemporaryDirectory(prefix="formation-") as scratch:
        out, err = Path(scratch) / "stdout", Path(scratch) / "stderr"
        process = _fork_server().Process(
            target=_run, name="formation",
            args=(argv, dict(os.environ if env is None else env), str(cwd or Path.cwd()),
                  str(out), str(err)))  # fmt: skip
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
        text = [f.read_text(errors="replace") if f.exists() else "" for f in (out, err)]
    return Completed(process.exitcode, text[0], text[1], timed_out)


def _stop(process: Any) -> None:
    process.terminate()
    process.join(10.0)
    if process.exitcode is None:
        process.kill()
        process.join()
