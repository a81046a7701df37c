"""Exit codes of every `formation` command, and the one-line failure a user's mistake gets.

0 the command did what was asked; 1 it ran and failed (a flight out of tolerance, a lost
vehicle, failed campaign runs); 2 the input was refused (bad mission, port in use, a vehicle
that never answers): one line on stderr, no traceback; 130 interrupted (SIGINT); 141 its
reader went away (SIGPIPE).
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from typing import NoReturn

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what a shell reports for a command its reader left


EXIT_CODES_HELP = (
    "exit codes: 0 done as asked; 1 ran and failed (a flight out of tolerance, a lost vehicle, "
    "failed campaign runs); 2 input refused (one line on stderr); 130 interrupted; 141 the "
    "reader of the output went away"
)
"""The codes above as one paragraph, the epilog of every `formation` command's --help."""


def missing_extra(command: str, extra: str, *modules: str) -> int | None:
    """None when every module can be imported; else the one line ``formation: <command>
    needs the <extra> extra: pip install 'formation-sitl[<extra>]'`` on stderr and
    `EXIT_USAGE` (looked up, not imported: the check costs nothing when they are there)."""
    if all(importlib.util.find_spec(name) is not None for name in modules):
        return None
    return fail(f"{command} needs the {extra} extra: pip install 'formation-sitl[{extra}]'")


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


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (``<prog>: <what> (<prog> --help)``)
    and `EXIT_USAGE`, as every other refused input; its subcommands' parsers are the same."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: {message} (see {self.prog} --help)\n")
