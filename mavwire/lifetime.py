"""A child process's lifetime, shared by the station's spawns and the simulator's: it dies
with the process that started it.

Linux's prctl PR_SET_PDEATHSIG sends a child SIGTERM when its parent dies (a station killed
outright, SIGKILL or a crash; a simulator stopped while it compiles), so that no simulator,
autopilot or compile helper runs on alone. Elsewhere the parent's own clean-up must do.
"""

from __future__ import annotations

import ctypes
import signal
from typing import Any

__all__ = ["die_with_parent"]

_PR_SET_PDEATHSIG = 1
try:  # looked up here, not in the forked child (a lookup there could wait on a lock forever)
    _PRCTL: Any = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):  # not Linux
    _PRCTL = None


def die_with_parent() -> None:
    """In a spawned child (``preexec_fn``): die with the parent (SIGTERM). The signal follows
    the thread that started the child, not its process (PR_SET_PDEATHSIG's rule)."""
    if _PRCTL is not None:
        _PRCTL(_PR_SET_PDEATHSIG, int(signal.SIGTERM))
