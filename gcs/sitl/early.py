"""A simulator started before its mission is read.

``formation run`` spends about 0.5 s importing the station and loading the mission before it
knows the simulator's options, and the simulator then spends about 0.8 s importing its
modules and loading its compiled code before it is ready. `started_early` overlaps the two:
first thing, it starts ``python -m vehicle_sim --args-fd FD``, which loads everything and then
waits for its options on FD (`vehicle_sim.cli`); the runner's first simulator start
(`gcs.sitl.vehicle_sim.start_simulator`) hands them to it instead of starting a new process.
One left unused (the mission is refused, or flies another backend) is stopped on leaving.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

from gcs.sitl.processes import die_with_parent, stop_process

__all__ = ["EarlySimulator", "flies_vehicle_sim", "started_early", "take_early"]


@dataclass
class EarlySimulator:
    """The process, the write end of its options' pipe, and the read end of its readiness
    pipe with the number the write end has in the child."""

    proc: subprocess.Popen[bytes]
    options: int
    ready: int
    ready_in_child: int

    def hand(self, argv: Sequence[str], env: dict[str, str] | None) -> None:
        """Send the simulator its options (``--ready-fd`` added) and extra environment."""
        message = {"argv": [*argv, "--ready-fd", str(self.ready_in_child)], "env": env or {}}
        try:
            os.write(self.options, (json.dumps(message) + "\n").encode())
        except OSError:
            pass  # it died: the readiness wait says so, with its own error line
        finally:
            os.close(self.options)

    def stop(self) -> None:
        """Unused: closed and stopped (its options' pipe at end of file ends it too)."""
        for fd in (self.options, self.ready):
            with contextlib.suppress(OSError):
                os.close(fd)
        stop_process(self.proc)
        if self.proc.stderr is not None:
            self.proc.stderr.close()


_pending: EarlySimulator | None = None


def flies_vehicle_sim(path: str) -> bool:
    """Whether the mission file, as written, has its vehicles simulated by vehicle_sim in one
    process (the default): then it is worth starting early. An unreadable file: no (loading it
    says why)."""
    import yaml

    try:
        with open(path, encoding="utf-8") as f:
            data = yaml.safe_load(f)
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return False
    vehicle = data.get("vehicle") if isinstance(data, dict) else None
    if not isinstance(vehicle, dict):
        return isinstance(data, dict)
    return (vehicle.get("simulator", "vehicle_sim") == "vehicle_sim"
            and vehicle.get("processes", "fleet") == "fleet")


def take_early() -> EarlySimulator | None:
    """The simulator started early, once (None: none, or taken already)."""
    global _pending
    early, _pending = _pending, None
    return early


@contextlib.contextmanager
def started_early(wanted: bool) -> Iterator[None]:
    """Start a simulator now if ``wanted``, for `take_early` while inside; stop it on leaving
    if nobody took it."""
    global _pending
    if not wanted or _pending is not None:
        yield
        return
    options_read, options_write = os.pipe()
    ready_read, ready_write = os.pipe()
    proc = None
    try:
        proc = subprocess.Popen(
            [sys.executable, "-m", "vehicle_sim", "--args-fd", str(options_read)],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            pass_fds=(options_read, ready_write), preexec_fn=die_with_parent)
    except OSError:
        pass  # the runner starts one itself
    finally:
        os.close(options_read)
        os.close(ready_write)
    if proc is None:
        os.close(options_write)
        os.close(ready_read)
        yield
        return
    _pending = EarlySimulator(proc, options_write, ready_read, ready_write)
    try:
        yield
    finally:
        left = take_early()
        if left is not None:
            left.stop()
