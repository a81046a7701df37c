"""The ```python blocks of docs/python-api.md, each with the tag of the
``<!-- example: TAG -->`` line just above it (none: runs with the lockstep examples)."""

from __future__ import annotations

import re

from tests.helpers.flight import ROOT

PAGE = ROOT / "docs" / "python-api.md"
_BLOCK = re.compile(r"(?:<!-- example: (?P<tag>[a-z]+) -->\n)?```python\n(?P<code>.*?)```",
                    re.DOTALL)


def examples(tag: str | None = None) -> list[str]:
    """The page's python blocks marked ``tag`` (None: unmarked), in page order."""
    return [m["code"] for m in _BLOCK.finditer(PAGE.read_text(encoding="utf-8"))
            if m["tag"] == tag]
