"""The `formation` command as a child process: the one way the benchmarks, campaigns and the
station's own helpers (the radio relay) start it, with the interpreter that runs them."""

from __future__ import annotations

import sys

__all__ = ["formation_command"]


def formation_command(*args: str) -> list[str]:
    """The argument vector of ``formation ARGS...`` for `subprocess` (this interpreter's
    ``-m gcs.cli``, so it runs the same installation, installed or from a checkout)."""
    return [sys.executable, "-m", "gcs.cli", *args]
