"""Where the benchmarks find the mission and campaign files they fly.

The files are the project's ``missions/`` and ``campaigns/`` folders, which the installed
package also ships (`gcs.examples`); the folder is looked up, first found wins:

1. ``--missions DIR`` on the command line;
2. the environment variable ``FORMATION_MISSIONS``;
3. the checkout's ``missions/`` when the package runs from a checkout (a ``pyproject.toml``
   beside it, two levels above this file);
4. the missions shipped with the installed package (``gcs/examples/missions``).

Campaign files are looked up in the ``campaigns/`` folder beside the missions folder, as the
project lays them out (a campaign names its mission as ``../missions/NAME``). Nothing found is
`MissionsNotFound`, whose text is the one line a command prints before exiting with 2.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Iterable
from pathlib import Path

from gcs.examples import missions_folder

__all__ = ["ENV", "MissionsNotFound", "add_missions_option", "campaign_file", "checkout_missions",
           "mission_file", "missions_dir", "require"]

ENV = "FORMATION_MISSIONS"
HINT = f"pass --missions DIR or set {ENV} to the project's missions/ folder"


class MissionsNotFound(Exception):
    """No missions folder, or no such file in it; str() is one line naming what to give."""


def add_missions_option(parser: argparse.ArgumentParser) -> None:
    """The ``--missions DIR`` option every benchmark that flies mission files takes."""
    parser.add_argument("--missions", metavar="DIR", default=None,
                        help=f"folder of the project's mission files (default ${ENV}, then the "
                        "checkout's missions/, then the shipped ones)")


def checkout_missions() -> Path | None:
    """The checkout's missions/ folder when this package runs from a checkout, else None."""
    root = Path(__file__).resolve().parents[2]
    folder = root / "missions"
    return folder if (root / "pyproject.toml").is_file() and folder.is_dir() else None


def missions_dir(given: str | Path | None = None) -> Path:
    """The missions folder: ``given`` (``--missions``), else $FORMATION_MISSIONS, else the
    checkout's, else the shipped ones; MissionsNotFound when none is, or the one named is
    not a folder."""
    env = os.environ.get(ENV)
    if given is not None:
        where, folder = "--missions", Path(given)
    elif env:
        where, folder = ENV, Path(env)
    else:
        found = checkout_missions() or missions_folder()
        if found is None:
            raise MissionsNotFound("no missions folder (not running from a checkout, none "
                                   f"shipped with the package): {HINT}")
        return found
    if not folder.is_dir():
        raise MissionsNotFound(f"{where} {folder}: not a folder; {HINT}")
    return folder


def mission_file(name: str, given: str | Path | None = None) -> Path:
    """``name`` (e.g. ``paper_lemniscate.yaml``) in the missions folder; MissionsNotFound if
    the folder or the file is missing."""
    path = missions_dir(given) / name
    if not path.is_file():
        raise MissionsNotFound(f"{path}: no such mission file; {HINT}")
    return path


def require(names: Iterable[str], given: str | Path | None = None) -> None:
    """MissionsNotFound unless every mission file of ``names`` is there: a benchmark checks
    before its first flight rather than stopping after some."""
    for name in names:
        mission_file(name, given)


def campaign_file(name: str, given: str | Path | None = None) -> Path:
    """``name`` in the ``campaigns/`` folder beside the missions folder; MissionsNotFound if
    it is not there."""
    path = missions_dir(given).resolve().parent / "campaigns" / name
    if not path.is_file():
        raise MissionsNotFound(f"{path}: no such campaign file; pass --campaign FILE, or "
                               f"--missions DIR (or {ENV}) with campaigns/ beside it")
    return path
