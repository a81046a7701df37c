"""What a run was flown with, for summary.json: the software (the installed package's version
and, from a git checkout, its commit) and the mission (the sha256 of mission.yaml's bytes).

The commit is asked only of a checkout the code itself lies in (a ``.git`` beside the
packages): an installed copy inside some other repository must not report that
repository's commit.
"""

from __future__ import annotations

import functools
import hashlib
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["DISTRIBUTION", "sha256_hex", "software"]

DISTRIBUTION = "formation-sitl"
"""The distribution the ground station is installed as (pyproject.toml)."""

_CHECKOUT = Path(__file__).resolve().parents[2]
"""The folder above the gcs package: a git checkout's root when run from one."""

#: Wall s git may take to answer (it is asked once per process).
_GIT_TIMEOUT_S = 5.0


def sha256_hex(data: bytes) -> str:
    """The sha256 of ``data``, as 64 hex digits."""
    return hashlib.sha256(data).hexdigest()


def _git(*args: str) -> str | None:
    try:
        done = subprocess.run(["git", "-C", str(_CHECKOUT), *args], capture_output=True,
                              text=True, timeout=_GIT_TIMEOUT_S, check=False)
    except (OSError, subprocess.SubprocessError):
        return None  # no git on this machine, or it hung
    return done.stdout.strip() if done.returncode == 0 else None


def software() -> dict[str, Any]:
    """``package`` and ``version`` (None when not installed), ``commit`` (40 hex digits) and
    ``modified`` (tracked files changed since it) when run from a git checkout, else None."""
    return dict(_software())


@functools.cache
def _software() -> dict[str, Any]:
    try:
        version: str | None = metadata.version(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        version = None
    commit = modified = None
    if (_CHECKOUT / ".git").exists():
        commit = _git("rev-parse", "HEAD")
        if commit is not None:
            status = _git("status", "--porcelain", "--untracked-files=no")
            modified = None if status is None else bool(status)
    return {"package": DISTRIBUTION, "version": version, "commit": commit,
            "modified": modified}
