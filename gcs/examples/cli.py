"""``formation examples [--copy DIR]``: list the shipped missions and campaigns, or copy them
into DIR (``DIR/missions``, ``DIR/campaigns``) to fly and edit."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from gcs.errors import fail
from gcs.examples import ExamplesError, copy_examples, list_examples

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The command's options."""
    parser.add_argument("--copy", metavar="DIR", default=None,
                        help="copy them to DIR/missions and DIR/campaigns (files already "
                        "there are kept; a changed one stops the copy)")


def _shown(path: Path) -> str:
    """``path`` relative to the working folder when it is inside it (shorter to type)."""
    try:
        return os.path.relpath(path) if path.is_relative_to(Path.cwd()) else str(path)
    except ValueError:
        return str(path)


def run(args: argparse.Namespace) -> int:
    """List or copy; one line and exit code 2 when there is nothing to list or copy."""
    try:
        if args.copy is None:
            return _list()
        copied = copy_examples(Path(args.copy))
    except ExamplesError as exc:
        return fail(str(exc))
    missions = [p for p in copied if p.parent.name == "missions"]
    paper = next((p for p in missions if p.name == "paper_lemniscate.yaml"), missions[0])
    print(f"{len(missions)} missions in {_shown(missions[0].parent)}{os.sep}, "
          f"{len(copied) - len(missions)} campaigns in "
          f"{_shown(Path(args.copy) / 'campaigns')}{os.sep}; "
          f"fly one: formation run {_shown(paper)}")
    return 0


def _list() -> int:
    examples = list_examples()
    for kind in ("missions", "campaigns"):
        mine = [e for e in examples if e.kind == kind]
        if not mine:
            continue
        print(f"{kind} ({mine[0].path.parent}):")
        width = max(len(e.name) for e in mine)
        for e in mine:
            text = e.description if len(e.description) <= 78 else e.description[:75] + "..."
            print(f"  {e.name:<{width}}  {text}".rstrip())
    print("copy them to a folder: formation examples --copy DIR")
    return 0
