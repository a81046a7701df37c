"""Exit codes of every `formation` command, and the one-line failure a user's mistake gets.

0 the command did what was asked; 1 it ran and failed (a flight out of tolerance, a lost
vehicle, failed campaign runs); 2 the input was refused (bad mission, port in use, a vehicle
that never answers): one line on stderr, no traceback; 130 interrupted (SIGINT); 141 its
reader went away (SIGPIPE).
"""

from __future__ import annotations

import sys

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what a shell reports for a command its reader left


def fail(message: str) -> int:
    """Print ``formation: <message>`` as one line on stderr; return `EXIT_USAGE`."""
    print(f"formation: {message}", file=sys.stderr)
    return EXIT_USAGE


class StationStop(Exception):
    """The mission ended early for a reason a user should read (status, one-line reason)."""

    def __init__(self, status: str, reason: str, action: str | None = None) -> None:
        super().__init__(reason)
        self.status = status
        self.reason = reason
        self.action = action
        """hold | land: what the vehicles still flying are told to do; None: nothing."""
