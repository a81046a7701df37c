"""A usage error as the house rules want it: exit code 2 and one line on stderr, no
traceback."""

from __future__ import annotations

from typing import Protocol


class Finished(Protocol):
    """What a finished command left: a `subprocess.CompletedProcess`, or an in-process run."""

    returncode: int
    stderr: str


def _one_line_error(proc: Finished, *fragments: str) -> None:
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
