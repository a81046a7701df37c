"""The mission reference page, rendered from the mission schema: every key of a mission file
with its type, default, unit and description, one table per block.

``python -m gcs.mission.reference > docs/mission-reference.md`` writes the documentation's
page; the docs tests hold the committed page equal to what this renders, so the page cannot
drift from `gcs.mission.schema.Mission`. Everything comes from
`gcs.mission.schema.mission_json_schema` (the Field descriptions of the blocks): the unit is
read from the description, which names it after the quantity ("Flight time, s"), in the
mission's frames (ENU world, m, s, rad unless a key says deg).
"""

from __future__ import annotations

import json
import re
import sys
from dataclasses import dataclass, field
from typing import Any

from gcs.mission.schema import mission_json_schema

__all__ = ["Row", "Section", "main", "render", "sections", "unit_of"]

# Units as the descriptions write them, longest first so that "m/s^2" is not read as "m".
_UNITS = (
    "m/s^2/sqrt(Hz)", "rad/s/sqrt(Hz)", "N per (rad/s) per (m/s)", "N per (m/s)^2",
    "N per m/s", "kg m^2", "bytes/s", "vehicle s", "m/s^2", "1/s^3", "1/s^2", "1/s", "m/s",
    "rad/s", "Hz", "ms", "mm", "deg", "rad", "kg", "N", "m", "s",
)
# A unit stands after the quantity and a comma ("Fixed one-way delay, ms.") or opens the
# description ("m/s^2, > 0: ..."), and is followed by punctuation, a space or the end.
_UNIT = re.compile(
    r"(?:^|, )(" + "|".join(re.escape(u) for u in _UNITS) + r")(?=[,.:;) ]|$)"
)
# Where the first unit a description names is not the key's own.
_UNIT_OF_KEY = {
    "vehicle.mass": "kg",  # "m, kg": m is the quantity's symbol
    "vehicle.aerodynamics.induced_inflow": "N per (rad/s) per (m/s)",  # "same units"
}


@dataclass(frozen=True)
class Row:
    """One key: its dotted path in a mission file and what the schema says of it."""

    path: str
    type: str
    default: str
    unit: str
    description: str


@dataclass
class Section:
    """One table of the page: a top-level block (or, for a union of blocks, one member)."""

    title: str
    intro: str
    rows: list[Row] = field(default_factory=list)


_MISSING = object()


def unit_of(path: str, description: str) -> str:
    """The unit of the key at ``path`` as its description names it; '' when it has none."""
    if path in _UNIT_OF_KEY:
        return _UNIT_OF_KEY[path]
    match = _UNIT.search(description)
    return match.group(1) if match else ""


class _Walker:
    """Flattens the JSON schema into rows, resolving ``$ref`` against its ``$defs``."""

    def __init__(self, schema: dict[str, Any]) -> None:
        self.defs: dict[str, Any] = schema.get("$defs", {})

    def resolve(self, node: dict[str, Any]) -> dict[str, Any]:
        """``node`` with a ``$ref`` (or a one-member ``allOf``) replaced by its definition,
        the node's own keys (description, default) kept over the definition's."""
        if "allOf" in node and len(node["allOf"]) == 1:
            node = {**node["allOf"][0], **{k: v for k, v in node.items() if k != "allOf"}}
        if "$ref" in node:
            target = self.resolve(self.defs[node["$ref"].rsplit("/", 1)[1]])
            own = {k: v for k, v in node.items() if k != "$ref"}
            return {**target, **own}
        return node

    def is_block(self, node: dict[str, Any]) -> bool:
        return "properties" in self.resolve(node)

    def members(self, node: dict[str, Any]) -> list[dict[str, Any]]:
        """The non-null members of a union (anyOf/oneOf), resolved; [node] otherwise."""
        node = self.resolve(node)
        union = node.get("anyOf") or node.get("oneOf")
        if union is None:
            return [node]
        return [self.resolve(m) for m in union if m.get("type") != "null"]

    def type_text(self, node: dict[str, Any]) -> str:
        node = self.resolve(node)
        union = node.get("anyOf") or node.get("oneOf")
        if union is not None:
            texts = [self.type_text(m) for m in union]
            if texts.count("block") > 1:
                return "block: one of the kinds below"
            return " or ".join(dict.fromkeys(texts))
        if "const" in node:
            return f"`{node['const']}`"
        if "enum" in node:
            return " or ".join(f"`{v}`" for v in node["enum"])
        kind = node.get("type")
        if "properties" in node:
            return "block"
        if kind == "object":
            values, key = _mapping_values(node)
            inner = self.type_text(values) if values is not None else "value"
            return f"mapping of {key} to {_plural(inner)}"
        if kind == "array":
            return self._array_text(node)
        if kind in ("number", "integer"):
            return ("number" if kind == "number" else "integer") + _bounds(node)
        if kind == "null":
            return "null"
        return str(kind or "any")

    def _array_text(self, node: dict[str, Any]) -> str:
        prefix = node.get("prefixItems")
        if prefix:
            kinds = dict.fromkeys(self.type_text(p) for p in prefix)
            return f"[{len(prefix)} of {' or '.join(kinds)}]"
        items = node.get("items")
        inner = self.type_text(items) if isinstance(items, dict) else "any"
        low, high = node.get("minItems"), node.get("maxItems")
        if low is not None and low == high:
            return f"[{low} of {inner}]"
        count = f", at least {low}" if low else ""
        return f"list of {_plural(inner)}{count}"

    def rows(self, node: dict[str, Any], prefix: str) -> list[Row]:
        """The rows of a block's keys, nested blocks flattened under their path."""
        node = self.resolve(node)
        required = set(node.get("required", ()))
        out: list[Row] = []
        for name, prop in node.get("properties", {}).items():
            path = f"{prefix}{name}"
            resolved = self.resolve(prop)
            description = " ".join(str(resolved.get("description", "")).split())
            if name in required:
                default = "required"
            elif "default" in resolved:
                default = f"`{json.dumps(resolved['default'])}`"
            elif self.is_block(prop):
                default = "its block's defaults"
            else:
                default = "empty"  # a list or mapping made by a factory
            out.append(Row(path, self.type_text(prop), default,
                           unit_of(path, description), description))
            out.extend(self.children(prop, path))
        return out

    def children(self, prop: dict[str, Any], path: str) -> list[Row]:
        """Rows nested under a key: a block's keys, a list's or a mapping's block items."""
        blocks = [m for m in self.members(prop) if "properties" in m]
        if len(blocks) == 1:
            return self.rows(blocks[0], f"{path}.")
        out: list[Row] = []
        for member in self.members(prop):
            if member.get("type") == "array" and isinstance(member.get("items"), dict):
                item = self.resolve(member["items"])
                if "properties" in item:
                    out.extend(self.rows(item, f"{path}[]."))
            values, key = _mapping_values(member)
            if member.get("type") == "object" and values is not None and self.is_block(values):
                out.extend(self.rows(values, f"{path}.<{key}>."))
        return out


def _bounds(node: dict[str, Any]) -> str:
    parts = []
    for key, sign in (("exclusiveMinimum", ">"), ("minimum", ">="),
                      ("exclusiveMaximum", "<"), ("maximum", "<=")):
        if key in node:
            value = node[key]
            parts.append(f"{sign} {value}" if isinstance(value, int) else f"{sign} {value:g}")
    return (" " + ", ".join(parts)) if parts else ""


def _mapping_values(node: dict[str, Any]) -> tuple[dict[str, Any] | None, str]:
    """A mapping's value schema and what its keys are: vehicle ids, or names matching a
    pattern (autopilot parameters)."""
    values = node.get("additionalProperties")
    if isinstance(values, dict):
        return values, "id"
    patterns = node.get("patternProperties")
    if isinstance(patterns, dict) and len(patterns) == 1:
        return next(iter(patterns.values())), "name"
    return None, "id"


def _plural(text: str) -> str:
    return "blocks" if text == "block" else text


def _member_title(member: dict[str, Any]) -> str:
    kind = member.get("properties", {}).get("kind", {})
    if "const" in kind:
        return f"kind `{kind['const']}`"
    if "enum" in kind and len(kind["enum"]) == 1:
        return f"kind `{kind['enum'][0]}`"
    return "a kind of your own, `module:Class`"


def sections() -> list[Section]:
    """The page's tables: the top-level keys, then each block (each member of a union)."""
    schema = mission_json_schema()
    walker = _Walker(schema)
    top = Section("Top level", "Keys of the mission mapping itself; each block has its own "
                  "table below.")
    blocks: list[Section] = []
    required = set(schema.get("required", ()))
    for name, prop in schema["properties"].items():
        row = walker.rows({"properties": {name: prop},
                           "required": [name] if name in required else []}, "")[0]
        top.rows.append(row)
        members = [m for m in walker.members(prop) if "properties" in m]
        others = walker.children(prop, name)
        if len(members) > 1:
            for member in members:
                title = f"`{name}`: {_member_title(member)}"
                intro = " ".join(str(member.get("description", "")).split())
                blocks.append(Section(title, intro, walker.rows(member, f"{name}.")))
        elif members or others:
            resolved = walker.resolve(prop)
            intro = " ".join(str(resolved.get("description", "")).split())
            blocks.append(Section(f"`{name}`", intro, others))
    return [top, *blocks]


def _cell(text: str) -> str:
    # a table cell: pipes would split it, angle brackets would read as HTML
    return text.replace("|", "\\|").replace("<", "&lt;").replace(">", "&gt;")


def _code_cell(text: str) -> str:
    return text.replace("|", "\\|")


def render() -> str:
    """The reference page as Markdown."""
    lines = [
        "# Mission reference",
        "",
        "Every key of a mission file, generated from the mission schema "
        "(`gcs.mission.schema.Mission`): run `python -m gcs.mission.reference > "
        "docs/mission-reference.md` after changing a block; a test holds this page equal to "
        "that output. How to write a mission, block by block, is on "
        "[Writing a mission](writing-a-mission.md); `formation schema` prints the same schema "
        "as JSON Schema for editors.",
        "",
        "Frames and units: positions in the mission's ENU frame (x east, y north, z up), "
        "metres; times in seconds; angles in radians unless a key says `deg`; yaw "
        "counter-clockwise from east. `[]` in a path is any item of a list, `<id>` a vehicle "
        "id. Unknown keys are errors anywhere.",
        "",
    ]
    for section in sections():
        lines += [f"## {section.title}", ""]
        if section.intro:
            lines += [_cell(section.intro), ""]
        lines += ["| key | type | default | unit | description |",
                  "| --- | --- | --- | --- | --- |"]
        for row in section.rows:
            lines.append(f"| `{_code_cell(row.path)}` | {_code_cell(row.type)} | "
                         f"{_code_cell(row.default)} | {_cell(row.unit)} | "
                         f"{_cell(row.description)} |")
        lines.append("")
    return "\n".join(lines)


def main() -> int:
    """Print the page."""
    sys.stdout.write(render())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
