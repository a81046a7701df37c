"""vehicle_sim started by forking a process that has it loaded, instead of a new interpreter.

A fresh ``python -m vehicle_sim`` spends about a second of CPU before ``ready``: the
interpreter, numpy, pymavlink, numba and its compiled code from the cache. A command forked
from a warmed interpreter (`gcs.run.warm`: a campaign's runs, the tests' flights) has all of
that loaded already, and starts its simulator the same way, by forking itself
(`fork_simulators` is called in it). The child runs the simulator's own command line (its
``main``, handed over by `gcs.sitl.vehicle_sim`) with the arguments, standard streams,
environment and signal dispositions ``python -m vehicle_sim`` would have, and dies with its
parent like a spawned one (`gcs.sitl.processes.die_with_parent`). Off by default: a
``formation run`` a user starts starts a new interpreter.

Forking is only safe in a process with one thread (another thread may hold a lock the child
then waits on forever), so `forking` says no while any other thread runs, and the start falls
back to a new interpreter.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Callable, Sequence
from typing import IO

from gcs.sitl.processes import die_with_parent

__all__ = ["ForkedSimulator", "fork_simulators", "forking", "start_forked"]

_enabled = False


def fork_simulators(enabled: bool = True) -> None:
    """From now on, start vehicle_sim by forking this process (see the module doc)."""
    global _enabled
    _enabled = enabled


def forking() -> bool:
    """Whether a simulator started now is forked: enabled, and this process has one thread."""
    return _enabled and hasattr(os, "fork") and threading.active_count() == 1


class ForkedSimulator:
    """A forked simulator, with the part of `subprocess.Popen`'s interface the runner uses:
    ``pid``, ``returncode``, ``poll``, ``wait``, ``terminate``, ``kill``, and ``stderr`` (the
    child's standard error, binary, readable once it exited)."""

    def __init__(self, process: multiprocessing.process.BaseProcess, stderr: IO[bytes]) -> None:
        assert process.pid is not None, "a started process has its pid"
        self._process = process
        self.stderr = stderr
        self.pid: int = process.pid

    @property
    def returncode(self) -> int | None:
        """Exit code, -N after signal N, None while it runs (as Popen's)."""
        return self._process.exitcode

    def poll(self) -> int | None:
        return self._process.exitcode

    def wait(self, timeout: float | None = None) -> int:
        self._process.join(timeout)
        code = self._process.exitcode
        if code is None:
            raise subprocess.TimeoutExpired("vehicle_sim (forked)", timeout or 0.0)
        return code

    def terminate(self) -> None:
        if self._process.exitcode is None:
            self._process.terminate()

    def kill(self) -> None:
        if self._process.exitcode is None:
            self._process.kill()


def _simulate(main: Callable[[list[str]], int], argv: list[str], stderr_w: int, stderr_r: int,
              env: dict[str, str]) -> None:
    """In the child: the streams, environment and signals of ``python -m vehicle_sim ARGV``,
    then ``main(ARGV)``; its return value is the exit code."""
    os.close(stderr_r)
    os.dup2(stderr_w, 2)
    os.close(stderr_w)
    null = os.open(os.devnull, os.O_RDWR)
    os.dup2(null, 0)
    os.dup2(null, 1)
    os.close(null)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # the station's handler is not the child's
    signal.signal(signal.SIGINT, signal.default_int_handler)
    os.environ.update(env)
    die_with_parent()
    sys.exit(main(argv))


def start_forked(main: Callable[[list[str]], int], argv: Sequence[str],
                 env: dict[str, str] | None = None) -> ForkedSimulator:
    """Fork a simulator running ``main(ARGV)``, the simulator's command line; file descriptors
    named in ``argv`` (``--ready-fd``) are inherited as they are by any fork. ``env``: variables
    added to its environment."""
    for stream in (sys.stdout, sys.stderr):  # else the child would write this buffer again
        stream.flush()
    stderr_r, stderr_w = os.pipe()
    process = multiprocessing.get_context("fork").Process(
        target=_simulate, args=(main, list(argv), stderr_w, stderr_r, dict(env or {})),
        name="vehicle_sim", daemon=True)  # daemon: stopped if this process exits without it
    try:
        process.start()
    finally:
        os.close(stderr_w)
    return ForkedSimulator(process, os.fdopen(stderr_r, "rb"))
