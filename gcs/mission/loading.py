"""Loading mission files: YAML reading, cross checks, and one-line errors.

``load_mission`` checks, in order: YAML syntax (duplicate keys refused), the schema of
:mod:`gcs.mission.schema` and its blocks, the cross references (unique sysids, the leader is a
vehicle, every vehicle is in the formation graph), the formation graph (Definition 1), the
trajectory (a user's kind imported, built and sampled once), the closed-loop stability of the
gains (45), and the law (built and commanded once, `gcs.control.kinds`). A failure is a
:class:`MissionError` with every problem of the failing stage (all schema errors at once, or
all cross-check failures at once), each one line ``<file>: <field.path>: <what was
expected>``; its str() is the first line and how many more.
"""

from __future__ import annotations

import difflib
from pathlib import Path
from typing import Annotated, Any, get_args, get_origin

import yaml
from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails

from gcs.constants import PAPER_MASS, G
from gcs.control.formation import FormationError
from gcs.control.kinds import FormationSetup, KindError, checked_law, law_kind
from gcs.control.stability import check_stability
from gcs.mission.safety import safety_problem
from gcs.mission.schema import Mission
from gcs.mission.trajectory import DOTTED_TAG, KIND_MODELS, TRAJECTORY_KINDS


class MissionError(Exception):
    """A mission that cannot be flown. ``lines``: every problem found, each one line
    ``<file>: <where>: <what>``; str() is the first of them, and how many more."""

    def __init__(self, message: str, *more: str) -> None:
        self.lines = [message, *more]
        tail = f" (and {len(more)} more)" if more else ""
        super().__init__(message + tail)

    @classmethod
    def at(cls, source: str, problems: list[tuple[str, str]]) -> MissionError:
        """The error of ``problems`` (field path, what; at least one) in file ``source``."""
        lines = [f"{source}: {where}: {what}" for where, what in problems]
        return cls(*lines)


class _UniqueKeyLoader(yaml.SafeLoader):
    """safe_load that refuses duplicate keys (PyYAML would silently keep the last one)."""


def _mapping_without_duplicates(loader: yaml.SafeLoader, node: yaml.MappingNode) -> dict:
    seen: set[Any] = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node)
        try:
            hash(key)
        except TypeError:  # a mapping or a list as a key (`{a: 1}: x`)
            raise yaml.constructor.ConstructorError(
                None, None, f"a key must be a name, got {type(key).__name__} {key!r}",
                key_node.start_mark) from None
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark
            )
        seen.add(key)
    return loader.construct_mapping(node)


_UniqueKeyLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping_without_duplicates
)


def read_yaml(path: Path, what: str = "mission") -> Any:
    """A YAML file parsed as safe_load does, duplicate keys refused; MissionError (one line)
    for a missing, unreadable or malformed file (``what``: the kind of file, for the line)."""
    if not path.exists():
        raise MissionError(f"{path}: no such {what} file")
    if not path.is_file():
        raise MissionError(f"{path}: not a file (expected a {what} YAML file)")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise MissionError(f"{path}: not UTF-8 text (expected a {what} YAML file)") from None
    except OSError as exc:
        raise MissionError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        # yaml.safe_load with duplicate keys refused: the loader is a SafeLoader subclass.
        return yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "YAML"
        problem = getattr(exc, "problem", None) or str(exc)
        raise MissionError(f"{path}: {where}: invalid YAML: {' '.join(problem.split())}") from None


def _location(loc: tuple[int | str, ...]) -> str:
    parts = [str(p) for p in loc]
    # A discriminated union puts the chosen kind in the path: trajectory.circle.radius.
    if len(parts) >= 2 and parts[0] == "trajectory" and parts[1] in (*TRAJECTORY_KINDS,
                                                                     DOTTED_TAG):
        del parts[1]
    parts = [p for p in parts if p != "[key]"]
    return ".".join(parts) or "mission"


def _allowed_keys(loc: tuple[int | str, ...]) -> list[str] | None:
    """Keys the block at loc accepts (for an unknown key inside it), if it can be found."""
    node: Any = Mission
    skip_index = False
    for part in loc:
        if skip_index:  # a list index or dict key: stay on the element's model
            skip_index = False
            continue
        if isinstance(node, tuple):  # the trajectory union: the next part is the kind
            node = KIND_MODELS.get(str(part))
            continue
        if not (isinstance(node, type) and issubclass(node, BaseModel)):
            return None
        fields = {f.alias or name: f for name, f in node.model_fields.items()}
        if str(part) not in fields:
            return None
        node, skip_index = _element(fields[str(part)].annotation)
    if isinstance(node, type) and issubclass(node, BaseModel):
        return [f.alias or name for name, f in node.model_fields.items()]
    return None


def _element(annotation: Any) -> tuple[Any, bool]:
    """(model behind an annotation, whether a list index / dict key comes next); the
    trajectory union is returned as a tuple of its models."""
    origin = get_origin(annotation)
    if origin is Annotated:  # a tagged member of a union: the model itself
        return _element(get_args(annotation)[0])
    args = [a for a in get_args(annotation) if a is not type(None)]
    if origin in (list, dict):
        return _element(args[-1])[0], True
    if args and origin is not None and origin not in (list, dict, tuple):
        args = [get_args(a)[0] if get_origin(a) is Annotated else a for a in args]
        models = [a for a in args if isinstance(a, type) and issubclass(a, BaseModel)]
        if len(models) > 1:
            return tuple(models), False
        if len(args) == 1:
            return _element(args[0])
    return annotation, False


def _describe(error: ErrorDetails) -> str:
    kind, msg, ctx = error["type"], error["msg"], error.get("ctx", {})
    got = error.get("input")
    tail = f", got {got!r}" if isinstance(got, int | float | str | bool) else ""
    if kind == "missing":
        return "required"
    if kind in ("extra_forbidden", "invalid_key"):  # invalid_key: a key not a string, 2:
        allowed = _allowed_keys(tuple(error["loc"][:-1]))
        if allowed == []:
            return "unknown key (this block takes no keys yet)"
        if not allowed:
            return "unknown key"
        close = difflib.get_close_matches(str(error["loc"][-1]), allowed, n=1)
        if close:
            return f"unknown key (did you mean {close[0]!r}?)"
        return f"unknown key (expected one of: {', '.join(allowed)})"
    if kind == "union_tag_invalid":
        tag = ctx.get("tag")
        return (f"unknown trajectory kind {tag!r} (expected one of: "
                f"{', '.join(TRAJECTORY_KINDS)}, or a dotted path 'module:Class')")
    if kind == "union_tag_not_found":
        return f"required (one of: {', '.join(TRAJECTORY_KINDS)}, or 'module:Class')"
    if kind == "greater_than":
        return f"must be > {ctx['gt']:g}{tail}"
    if kind == "greater_than_equal":
        return f"must be >= {ctx['ge']:g}{tail}"
    if kind == "less_than_equal":
        return f"must be <= {ctx['le']:g}{tail}"
    if kind in ("float_type", "float_parsing"):
        return f"must be a number{tail}"
    if kind in ("int_type", "int_parsing", "int_from_float"):
        return f"must be an integer{tail}"
    if kind == "finite_number":
        return "must be a finite number"
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        return f"must be a mapping of keys{tail}"
    if kind == "list_type":
        return f"must be a list{tail}"
    if kind == "too_short":
        return f"must have at least {ctx.get('min_length')} items"
    if kind == "string_too_short":
        return "must not be empty"
    if kind == "value_error":
        return msg.removeprefix("Value error, ")
    if kind == "none_required":
        return "must be null"
    return msg.replace("Input should be", "must be", 1) + tail


def _format_validation(error: ValidationError) -> list[tuple[str, str]]:
    """Every schema error pydantic found, as (field path, what)."""
    found: list[tuple[str, str]] = []
    for e in error.errors():
        loc = tuple(e["loc"])
        if e["type"] in ("union_tag_invalid", "union_tag_not_found"):
            loc = (*loc, "kind")  # the tag is the field at fault
        problem = (_location(loc), _describe(e))
        if problem not in found:  # a union's members may each report the same field
            found.append(problem)
    return found


def _check(mission: Mission) -> list[tuple[str, str]]:
    """Every cross check the schema cannot see that fails, as (field path, what), all at
    once. The graph, trajectory, gains and law are built only once the references hold: a
    graph on a vehicle that does not exist would only repeat the reference's problem."""
    found = _references(mission)
    if found:
        return found
    try:
        graph = mission.graph()
    except FormationError as exc:
        return [("formation", " ".join(str(exc).split()))]
    try:
        trajectory = mission.build_trajectory()
    except KindError as exc:
        return [("trajectory.kind" if exc.naming else "trajectory", str(exc))]
    except ValueError as exc:
        return [("trajectory", " ".join(str(exc).split()))]
    gains = {i: mission.gains_for(i)[0] for i in mission.ids}
    try:
        check_stability(graph, gains)
    except ValueError as exc:
        found.append(("gains", " ".join(str(exc).split())))
    try:
        checked_law(law_kind(mission.law), FormationSetup(graph, trajectory, gains), mission.law)
    except KindError as exc:
        found.append(("law", str(exc)))
    return found


def _references(mission: Mission) -> list[tuple[str, str]]:
    """The cross references and cross-field rules, each failure one (field path, what)."""
    found: list[tuple[str, str]] = []
    first: dict[int, int] = {}
    for k, v in enumerate(mission.vehicles):
        if v.id in first:
            found.append((f"vehicles.{k}.id",
                          f"duplicate sysid {v.id} (also vehicles.{first[v.id]})"))
        else:
            first[v.id] = k
    ids = mission.ids
    if mission.leader not in ids:
        found.append(("leader", f"{mission.leader} is not a vehicle id (vehicles: {ids})"))
    used: dict[str, int] = {}
    for k, v in enumerate(mission.vehicles):
        if v.connection != "spawn":
            if v.connection in used:
                found.append((f"vehicles.{k}.connection",
                              f"{v.connection} is already used by vehicle {used[v.connection]}"))
            used[v.connection] = v.id
    if mission.leader in ids:  # else every vehicle's place in the graph is unknown too
        found += _graph_references(mission)
    for i in mission.gains.per_agent:
        if i not in ids:
            found.append((f"gains.per_agent.{i}", f"{i} is not a vehicle id ({ids})"))
    for i in mission.link.vehicles:
        if i not in ids:
            found.append((f"link.vehicles.{i}", f"{i} is not a vehicle id ({ids})"))
    for k, outage in enumerate(mission.link.outages):
        if outage.vehicle not in ids:
            found.append((f"link.outages.{k}.vehicle",
                          f"{outage.vehicle} is not a vehicle id ({ids})"))
    if mission.link.active(ids):
        for k, v in enumerate(mission.vehicles):
            if v.connection != "spawn" and not v.connection.startswith("udpin:"):
                found.append((f"vehicles.{k}.connection",
                              f"a simulated radio (link:) needs udpin: connections, got "
                              f"{v.connection}"))
    cutoff = mission.estimation.filter_hz
    if cutoff is not None and cutoff >= mission.rate_hz / 2.0:
        found.append(("estimation.filter_hz",
                      f"must be below half the outer-loop rate ({mission.rate_hz / 2.0:g} Hz), "
                      f"got {cutoff:g}"))
    expect = mission.expect
    if expect is not None and expect.from_s is not None and expect.from_s >= mission.duration:
        found.append(("expect.from_s",
                      f"must be before the end of the flight (duration {mission.duration:g} s), "
                      f"got {expect.from_s:g}"))
    found += _vehicle_rules(mission)
    problem = safety_problem(mission.safety, mission.vehicles, mission.leader)
    if problem is not None:
        found.append(problem)
    return found


def _graph_references(mission: Mission) -> list[tuple[str, str]]:
    """Offsets and edges name vehicles, the leader has no offset, every vehicle is in."""
    found: list[tuple[str, str]] = []
    ids = mission.ids
    formation = mission.formation
    in_graph = {mission.leader}
    if formation.offsets is not None:
        for i in formation.offsets:
            if i == mission.leader:
                found.append((f"formation.offsets.{i}", "the leader has no offset"))
            elif i not in ids:
                found.append((f"formation.offsets.{i}", f"{i} is not a vehicle id ({ids})"))
            in_graph.add(i)
    for k, edge in enumerate(formation.edges or []):
        for name, agent in (("from", edge.from_), ("to", edge.to)):
            if agent not in ids:
                found.append((f"formation.edges.{k}.{name}",
                              f"{agent} is not a vehicle id ({ids})"))
            in_graph.add(agent)
    for i in (i for i in ids if i not in in_graph):
        found.append(("formation", f"vehicle {i} is not in the formation graph (give it an "
                      "offset or an edge)"))
    return found


def _vehicle_rules(mission: Mission) -> list[tuple[str, str]]:
    """The vehicle block's cross-field rules: simulator, autopilot, positioning, thrust."""
    found: list[tuple[str, str]] = []
    external = [v.id for v in mission.vehicles if v.connection != "spawn"]
    if mission.vehicle.simulator == "ardupilot":
        if mission.autopilot != "ardupilot":
            found.append(("autopilot",
                          f"must be 'ardupilot' when vehicle.simulator is 'ardupilot', got "
                          f"{mission.autopilot!r}"))
        if len(external) == len(mission.vehicles):
            found.append(("vehicle.simulator", "ardupilot spawns vehicles with connection "
                          "'spawn'; every vehicle is external"))
    if mission.vehicle.positioning == "mocap" and mission.vehicle.simulator != "px4":
        found.append(("vehicle.positioning",
                      "'mocap' feeds PX4 SIH's ground truth to its EKF: needs vehicle.simulator "
                      f"'px4', got {mission.vehicle.simulator!r}"))
    if mission.estimation.position == "mocap" and mission.vehicle.positioning != "mocap":
        found.append(("estimation.position",
                      "'mocap' flies on the motion-capture poses: needs vehicle.positioning "
                      f"'mocap', got {mission.vehicle.positioning!r}"))
    mass = mission.vehicle.mass
    if mass is None and mission.vehicle.airframe == "paper":
        mass = PAPER_MASS
    weight = (mass or 0.0) * G
    if (mission.vehicle.max_thrust is not None and mass is not None
            and mission.vehicle.max_thrust <= weight):
        found.append(("vehicle.max_thrust",
                      f"must exceed the weight m g = {weight:.3f} N, got "
                      f"{mission.vehicle.max_thrust}"))
    return found


def parse_mission(data: Any, source: str = "<mission>") -> Mission:
    """Validate an already parsed mission mapping (as from YAML); errors name `source`."""
    if data is None:
        raise MissionError(f"{source}: mission: the file is empty")
    if not isinstance(data, dict):
        raise MissionError(
            f"{source}: mission: must be a mapping of keys (name: ..., "
            f"vehicles: ...), got a {type(data).__name__}"
        )
    try:
        mission = Mission.model_validate(data)
    except ValidationError as exc:
        raise MissionError.at(source, _format_validation(exc)) from None
    found = _check(mission)
    if found:
        raise MissionError.at(source, found)
    return mission


def load_mission(path: str | Path) -> Mission:
    """Read, validate and cross-check a mission file; raises MissionError (every problem)."""
    path = Path(path)
    return parse_mission(read_yaml(path), str(path))
