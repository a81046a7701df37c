"""The worked example of docs/custom_law.md, read from the page itself: its one Python block
is the module ``my_formation`` and its one YAML block the mission that flies it."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "custom_law.md"
MODULE = "my_formation"
"""The module name the page's mission names its classes by."""


def blocks(language: str) -> list[str]:
    """Every fenced block of ``language`` in the page, in order."""
    text = DOC.read_text(encoding="utf-8")
    return re.findall(rf"^```{language}\n(.*?)^```$", text, flags=re.DOTALL | re.MULTILINE)


def only_block(language: str) -> str:
    found = blocks(language)
    assert len(found) == 1, f"{DOC.name}: expected one ```{language} block, found {len(found)}"
    return found[0]


def write_module(folder: Path) -> Path:
    """The page's Python block as ``folder/my_formation.py``."""
    path = folder / f"{MODULE}.py"
    path.write_text(only_block("python"), encoding="utf-8")
    return path


def load_module(folder: Path) -> ModuleType:
    """The page's module, imported from ``folder`` under its own name (so that dotted paths
    ``my_formation:...`` resolve to it in this process too)."""
    spec = importlib.util.spec_from_file_location(MODULE, write_module(folder))
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[MODULE] = module
    spec.loader.exec_module(module)
    return module
