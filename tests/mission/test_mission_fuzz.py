"""Bad mission files: every shipped mission, mutated at random (wrong types, missing keys,
out-of-range numbers, unknown keys, broken YAML), is either a valid mission or refused with
one line per problem ``<file>: <field.path>: <what was expected>``, never anything else.

The loader runs in-process for the bulk (hypothesis); a sample goes through the real
``formation check`` and ``formation run`` commands: exit code 2, the loader's lines (one per
problem), no traceback."""

from __future__ import annotations

import math
import random
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from gcs.mission.loading import MissionError, load_mission
from gcs.mission.schema import Mission
from tests.helpers.flight import MISSIONS, formation

SOURCES = sorted(MISSIONS.glob("*.yaml"))
DOCS = {p.name: yaml.safe_load(p.read_text()) for p in SOURCES}
TOP_LEVEL = {f.alias or name for name, f in Mission.model_fields.items()}

WRONG_VALUES: list[Any] = [
    None, True, "seven", "", [], {}, [1, 2], {"a": 1}, -1, 0, 1e308, -1e308, 10**30,
    math.nan, math.inf, -math.inf, 1e-300, 65536, -0.0, "1.5", "nan", [None],
]
"""What a field may be replaced with: other types, and numbers out of any sane range."""


def paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key path into a parsed YAML document (mapping keys and list indices)."""
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for key, value in node.items():
            out += paths(value, (*prefix, key))
    elif isinstance(node, list):
        for k, value in enumerate(node):
            out += paths(value, (*prefix, k))
    return out


def parent(doc: Any, path: tuple[Any, ...]) -> Any:
    for part in path[:-1]:
        doc = doc[part]
    return doc


def mutate(doc: Any, rng: random.Random) -> tuple[Any, str]:
    """One mutation of a deep copy of ``doc`` at a random place: (new document, what)."""
    doc = yaml.safe_load(yaml.safe_dump(doc))
    path = rng.choice(paths(doc))
    holder, key = parent(doc, path), path[-1]
    kind = rng.randrange(5)
    if kind == 0:  # a wrong type or an absurd number
        holder[key] = rng.choice(WRONG_VALUES)
        return doc, f"{path} = {holder[key]!r}"
    if kind == 1:  # a missing key or list element
        del holder[key]
        return doc, f"{path} removed"
    if kind == 2 and isinstance(holder, dict):  # an unknown key beside it
        holder[f"{key}_typo"] = holder[key]
        return doc, f"{path}_typo added"
    old = holder[key]
    if isinstance(old, (int, float)) and not isinstance(old, bool):  # out of range
        holder[key] = old * rng.choice([-1, -1e6, 1e6, 1e12]) + rng.choice([0, -1, 1])
        return doc, f"{path} = {holder[key]!r}"
    holder[key] = [old, old] if kind == 3 else {"value": old}  # a scalar made a container
    return doc, f"{path} = {holder[key]!r}"


def break_yaml(text: str, rng: random.Random) -> str:
    """Text damage: cut short, a stray character, a tab indent, an unclosed bracket."""
    at = rng.randrange(len(text))
    kind = rng.randrange(4)
    if kind == 0:
        return text[:at]
    if kind == 1:
        return text[:at] + rng.choice(":[{]}&*!|>'\"%@`,#\t-?") + text[at:]
    if kind == 2:
        line = text.count("\n", 0, at)
        lines = text.split("\n")
        lines[line] = "\t" + lines[line]
        return "\n".join(lines)
    return text[:at] + "[" + text[at:]


def judge(path: Path) -> list[str] | None:
    """Load ``path``: None if it is a mission, else the refusal's lines (one per problem),
    each checked to be one line naming the file and a field of the mission (or the YAML
    position) first; str() of the refusal is one line too."""
    try:
        load_mission(path)
    except MissionError as exc:
        assert "\n" not in str(exc), str(exc)
        assert exc.lines and str(exc).startswith(exc.lines[0]), str(exc)
        for text in exc.lines:
            assert "\n" not in text and text.strip() == text, text
            assert text.startswith(f"{path}: "), text
            where = text[len(f"{path}: "):].split(": ", 1)
            assert len(where) == 2 and where[1], text  # a place, then what was expected
            place = where[0]
            first = place.split(".", 1)[0].split("[", 1)[0]
            known = first in TOP_LEVEL | {"mission"} or where[1].startswith("unknown key")
            assert known or place.startswith("line "), text
        return exc.lines
    return None


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                    HealthCheck.function_scoped_fixture])
@given(st.sampled_from(sorted(DOCS)), st.integers(0, 2**32 - 1), st.integers(1, 3))
def test_mutated_missions_are_flown_or_refused_in_one_line(
    tmp_path: Path, name: str, seed: int, mutations: int
) -> None:
    rng = random.Random(seed)
    doc, what = DOCS[name], []
    for _ in range(mutations):
        doc, change = mutate(doc, rng)
        what.append(change)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    try:
        judge(path)
    except AssertionError as exc:
        raise AssertionError(f"{name} after {what}: {exc}") from None


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                    HealthCheck.function_scoped_fixture])
@given(st.sampled_from(SOURCES), st.integers(0, 2**32 - 1))
# a stray "!" before "    2: [...]" of formation.offsets: a top-level key 2, not a string
@example(source=MISSIONS / "px4_sitl.yaml", seed=173215)
def test_broken_yaml_is_refused_in_one_line(tmp_path: Path, source: Path, seed: int) -> None:
    path = tmp_path / source.name
    path.write_text(break_yaml(source.read_text(), random.Random(seed)))
    judge(path)


def test_a_key_that_is_not_a_string_is_an_unknown_key(tmp_path: Path) -> None:
    """YAML keys may be numbers or booleans; the mission's blocks take names only."""
    doc = yaml.safe_load((MISSIONS / "paper_lemniscate.yaml").read_text())
    doc[2] = [0.0, 1.0, 0.0]
    doc["vehicles"][0]["start"][5] = 1.0
    path = tmp_path / "keys.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    lines = judge(path)
    assert lines is not None and len(lines) == 2, lines
    top, start = sorted(lines, key=lambda line: ": vehicles.0.start" in line)
    assert top.startswith(f"{path}: 2: unknown key (expected one of: name, "), lines
    assert start == f"{path}: vehicles.0.start.5: unknown key (expected one of: x, y, z, yaw_deg)"


def test_shipped_missions_load() -> None:
    for source in SOURCES:
        assert judge(source) is None, source


def test_the_real_commands_refuse_a_sample_with_exit_2(tmp_path: Path) -> None:
    """Two refused mutations through ``formation check`` and ``formation run``:
    exit code 2, the loader's lines on stderr, no traceback, no run folder written."""
    rng = random.Random(7)
    sample: list[tuple[Path, list[str]]] = []
    while len(sample) < 2:
        name = rng.choice(sorted(DOCS))
        path = tmp_path / f"m{len(sample)}_{name}"
        if rng.random() < 0.3:
            path.write_text(break_yaml((MISSIONS / name).read_text(), rng))
        else:
            path.write_text(yaml.safe_dump(mutate(DOCS[name], rng)[0], sort_keys=False))
        refusal = judge(path)
        if refusal is not None:
            sample.append((path, refusal))
    for k, (path, refusal) in enumerate(sample):
        command = "check" if k % 2 == 0 else "run"
        out = tmp_path / f"run{k}"
        proc = formation(command, str(path), *(["--out", str(out), "--quiet"]
                                                if command == "run" else []), timeout=60)
        lines = [line for line in proc.stderr.splitlines() if line.strip()]
        assert proc.returncode == 2, (command, path, proc.stderr)
        assert lines == [f"formation: {line}" for line in refusal], (command, proc.stderr)
        assert not out.exists()


if __name__ == "__main__":
    pytest.main([__file__])
