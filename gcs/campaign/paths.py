"""Mission field paths, as a campaign names them: ``gains.position.kp``,
``vehicles[1].start.x``, ``formation.offsets.1``, ``link.loss``.

A path is dot-separated keys, each optionally followed by list indices ``[k]`` (0-based).
A key of digits also names an integer key of a mapping (``gains.per_agent.2.position.kp``,
``formation.offsets.1``), since mission files key agents by their integer ids. Paths work on
the plain data a mission file parses into (mappings, lists, numbers), before validation:
setting a value never checks it, the mission loader does.
"""

from __future__ import annotations

import copy
import re
from typing import Any

__all__ = ["PathError", "get_path", "parse_path", "same_or_nested", "set_path", "with_values"]

Part = str | int
"""A mapping key (str) or a list index (int)."""

_SEGMENT = re.compile(r"^(?P<key>[A-Za-z_][A-Za-z0-9_]*|\d+)(?P<indices>(?:\[\d+\])*)$")


class PathError(ValueError):
    """A path that is malformed or does not fit the data; str() says what was expected."""


def parse_path(path: str) -> list[Part]:
    """``'vehicles[1].start.x'`` -> ``['vehicles', 1, 'start', 'x']``."""
    if not isinstance(path, str) or not path:
        raise PathError("a mission field path must be a non-empty string like gains.position.kp")
    parts: list[Part] = []
    for segment in path.split("."):
        match = _SEGMENT.match(segment)
        if match is None:
            raise PathError(
                f"{path!r} is not a mission field path (expected keys joined by dots, list "
                "items as [k], like vehicles[1].start.x)"
            )
        parts.append(match["key"])
        parts.extend(int(k) for k in re.findall(r"\[(\d+)\]", match["indices"]))
    return parts


def _key(container: dict, key: str) -> Any:
    """The mapping's own key for ``key``: an integer key when the mission keys by id."""
    if key in container:
        return key
    if key.isdigit() and (int(key) in container or key not in container):
        return int(key)
    return key


def get_path(data: Any, path: str) -> Any:
    """The value at ``path`` in plain mission data; PathError if it is not there."""
    node = data
    for part in parse_path(path):
        if isinstance(part, int) and not isinstance(node, dict):
            if not isinstance(node, list) or part >= len(node):
                raise PathError(f"{path}: no item [{part}] there")
            node = node[part]
        elif isinstance(node, dict) and _key(node, str(part)) in node:
            node = node[_key(node, str(part))]
        else:
            raise PathError(f"{path}: no field {part!r} there")
    return node


def set_path(data: dict, path: str, value: Any) -> None:
    """Set ``path`` to ``value`` in place, making the mappings on the way that are missing
    (a mission file may leave a block out); a list item must exist."""
    parts = parse_path(path)
    node: Any = data
    for k, part in enumerate(parts):
        last = k == len(parts) - 1
        nxt = None if last else parts[k + 1]
        if isinstance(part, int):
            if not isinstance(node, list):
                raise PathError(f"{path}: [{part}] needs a list there, got {type(node).__name__}")
            if part >= len(node):
                raise PathError(f"{path}: no item [{part}] (the list has {len(node)})")
            if last:
                node[part] = value
            else:
                if node[part] is None:
                    node[part] = [] if isinstance(nxt, int) else {}
                node = node[part]
            continue
        if not isinstance(node, dict):
            raise PathError(f"{path}: {part!r} needs a mapping there, got {type(node).__name__}")
        key = _key(node, part)
        if last:
            node[key] = value
        else:
            if node.get(key) is None:
                if isinstance(nxt, int):
                    raise PathError(f"{path}: no list {part!r} to index")
                node[key] = {}
            node = node[key]


def with_values(data: dict, values: dict[str, Any]) -> dict:
    """A deep copy of ``data`` with every path of ``values`` set."""
    out = copy.deepcopy(data)
    for path, value in values.items():
        set_path(out, path, value)
    return out


def same_or_nested(a: str, b: str) -> bool:
    """Whether one of two loader locations (dot paths, list items as .k) contains the other:
    ``gains`` and ``gains.position.kp``, ``vehicles.1.start.x`` and ``vehicles[1].start``."""
    pa = [str(p) for p in parse_path(a)]
    pb = [str(p) for p in parse_path(b)]
    n = min(len(pa), len(pb))
    return pa[:n] == pb[:n]

