"""`gcs.station.lockstep.interrupts_held`: SIGINT and SIGTERM sent inside arrive on leaving,
not inside (a grant and its row are not split by an interrupt). Run in a process of its own:
signals are the main thread's, and a test runner's worker may run tests on another."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.helpers.flight import ROOT

HELD = """
import os, signal, sys
from gcs.station.lockstep import interrupts_held

def interrupt(signum, frame):
    raise KeyboardInterrupt

signum = int(sys.argv[1])
signal.signal(signum, interrupt)
done = []
try:
    with interrupts_held():
        os.kill(os.getpid(), signum)
        done.append("on")  # not cut short by the signal
        done.append("to its end")
except KeyboardInterrupt:
    done.append("interrupted on leaving")
try:
    os.kill(os.getpid(), signum)  # outside, at once
    for _ in range(1000):
        pass
    done.append("not interrupted")
except KeyboardInterrupt:
    done.append("interrupted at once")
print(done)
"""


@pytest.mark.parametrize("signum", [2, 15])  # SIGINT, SIGTERM
def test_an_interrupt_inside_arrives_on_leaving(signum: int) -> None:
    done = subprocess.run([sys.executable, "-c", HELD, str(signum)], capture_output=True,
                          text=True, timeout=60, cwd=ROOT)
    assert done.stdout.strip() == str(["on", "to its end", "interrupted on leaving",
                                       "interrupted at once"]), done.stderr
