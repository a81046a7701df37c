"""Kinds: what a mission's ``law:`` and ``trajectory: {kind: ...}`` name, resolved and checked.

The shipped kinds are named by word (``law: paper``; ``kind: lemniscate``, circle, hover, line,
waypoints); a user's own by dotted path ``module:Name`` (``law: mypackage.laws:MyLaw``), imported
with importlib, so the module must be importable: installed, or its folder on PYTHONPATH. A
kind is checked against its protocol (`gcs.control.protocols`) when the mission loads, by
building it once and sampling or commanding it once, so that a mistake is one line before
anything flies. Every problem is a `KindError`, one line saying what was expected.

A law kind is called with a `FormationSetup`: the graph, the rows' order, the leader's m(t)
and every agent's gains. The station keeps the mission's kind (`MissionLaws`, built by
``gcs.run.fly.build_laws``) and builds its law with `build_law`: at the start, and again for
the repaired graph after a loss (`gcs.safety.graph_repair`; the leader's m(t) is then the
promoted leader's shifted reference).
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from gcs.control.fleet import FormationFleet
from gcs.control.formation import FormationGraph, offset
from gcs.control.integral import PositionIntegral
from gcs.control.laws import FollowerFormation, Gains, LeaderTracking
from gcs.control.protocols import FlatOutput, FleetCommand, FleetState, FormationLaw, Trajectory
from gcs.control.trajectory import TRAJECTORY_KINDS, make_trajectory

AgentLaw = LeaderTracking | FollowerFormation
"""One agent's law as the station keeps it: the description (trajectory or labels, gains)
a law kind is built from."""

DOTTED = re.compile(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*(\.[A-Za-z_]\w*)*", re.ASCII)
"""``package.module:Name`` (Name may be dotted too: ``module:Outer.Inner``)."""


class KindError(ValueError):
    """A kind that cannot be used; str() is one line. ``naming``: the name itself is at fault
    (not importable, not a kind), else what it was given or what it did."""

    def __init__(self, message: str, naming: bool = False) -> None:
        super().__init__(message)
        self.naming = naming


@dataclass(frozen=True)
class FormationSetup:
    """What a law kind is built from. ENU world, m, s, rad."""

    graph: FormationGraph
    """Vertices (agent ids), the leader, and the label c_ji (m, leader-yaw frame) of every
    edge j -> i: agent i reads agent j and belongs at R(psi_n) c_ji from it (11)."""
    trajectory: Trajectory
    """The leader's reference m(t)."""
    gains: Mapping[int, Gains]
    """Every agent's position gains: kp (1/s^2), kd (1/s), the optional ki (1/s^3), per axis."""
    agents: tuple[int, ...] = field(init=False)
    """Row order of every array the law takes and returns: ``graph.order()``, leader first,
    each follower after the neighbours it reads (but on a cycle)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "agents", tuple(self.graph.order()))

    @property
    def leader(self) -> int:
        return self.graph.leader

    def labels(self, i: int) -> dict[int, np.ndarray]:
        """N_i as {j: c_ji} (m, leader-yaw frame), in the graph's neighbour order."""
        return {j: self.graph.labels[(j, i)] for j in self.graph.neighbours(i)}

    def offsets(self) -> dict[int, np.ndarray]:
        """c_ni of every agent (m, leader-yaw frame; 0 for the leader): its slot is
        m(t) + R(psi_n) c_ni."""
        return self.graph.offsets_from_leader()

    def per_agent(self) -> dict[int, AgentLaw]:
        """The paper's per-agent laws: (17) for the leader, (23) for every follower."""
        return {i: LeaderTracking(self.trajectory, self.gains[i]) if i == self.leader
                else FollowerFormation(self.labels(i), self.gains[i]) for i in self.agents}

    @classmethod
    def of(cls, graph: FormationGraph, laws: Mapping[int, AgentLaw]) -> FormationSetup:
        """The setup of the per-agent laws the station keeps for ``graph``."""
        leader = laws[graph.leader]
        if not isinstance(leader, LeaderTracking):
            raise ValueError(f"agent {graph.leader} leads the graph but its law is not the "
                             "leader's tracking law (17)")
        return cls(graph, leader.trajectory, {i: laws[i].gains for i in graph.vertices})


FormationLawKind = Callable[[FormationSetup], FormationLaw]
"""A law kind: a class (or function) building the law from a setup."""
TrajectoryKind = Callable[..., Trajectory]
"""A trajectory kind: a class (or function) building m(t) from keyword parameters."""


def paper_law(setup: FormationSetup) -> FormationFleet:
    """Laws (17) and (23), with the optional integral term: the kind ``law: paper``."""
    return FormationFleet(setup.agents, setup.per_agent())


PAPER = "paper"
LAW_KINDS: dict[str, FormationLawKind] = {PAPER: paper_law}
"""The law kinds a mission names by word."""


def _reason(exc: BaseException) -> str:
    """An exception as a few words on one line."""
    text = " ".join(str(exc).split())
    if isinstance(exc, ImportError | AttributeError | SyntaxError | TypeError | ValueError):
        return text or type(exc).__name__
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def name_problem(name: str, shipped: tuple[str, ...]) -> str | None:
    """What is wrong with a kind's name: neither shipped nor ``module:Name``."""
    if name in shipped or DOTTED.fullmatch(name):
        return None
    return (f"expected one of: {', '.join(shipped)}, or a dotted path 'module:Class', "
            f"got {name!r}")


def import_kind(path: str) -> Any:
    """The object a dotted path ``module:Name`` names (KindError, naming, if none)."""
    if not DOTTED.fullmatch(path):
        raise KindError(f"expected a dotted path 'module:Class', got {path!r}", naming=True)
    module_name, _, attribute = path.partition(":")
    try:
        found: Any = importlib.import_module(module_name)
        for part in attribute.split("."):
            found = getattr(found, part)
    except Exception as exc:  # the user's module may fail in any way: one line says how
        raise KindError(f"cannot import {path!r} ({_reason(exc)})", naming=True) from None
    return found


def _protocol_kind(name: str, protocol: str, methods: tuple[str, ...]) -> Any:
    kind = import_kind(name)
    if not callable(kind):
        raise KindError(f"{name!r} is not a {protocol} kind: not a class or a function "
                        f"(got {type(kind).__name__})", naming=True)
    if isinstance(kind, type):
        for method in methods:
            if not callable(getattr(kind, method, None)):
                raise KindError(f"{name!r} is not a {protocol}: missing {method}()",
                                naming=True)
    return kind


def law_kind(name: str) -> FormationLawKind:
    """The law kind ``name`` names: a shipped one (`LAW_KINDS`) or ``module:Name``."""
    if name in LAW_KINDS:
        return LAW_KINDS[name]
    problem = name_problem(name, tuple(LAW_KINDS))
    if problem is not None:
        raise KindError(problem, naming=True)
    kind: FormationLawKind = _protocol_kind(name, "FormationLaw", ("command", "errors"))
    return kind


def reference_state(setup: FormationSetup, t: float = 0.0) -> FleetState:
    """Every agent on its slot m(t) + R(psi_n) c_ni at t, moving with it, with the
    reference's yaw: the formation as flown perfectly (no measured acceleration)."""
    m = setup.trajectory.sample(t)
    offsets = setup.offsets()
    slots = [offset(offsets[a], m.yaw, m.yaw_rate, m.yaw_acceleration) for a in setup.agents]
    n = len(setup.agents)
    return FleetState(position=np.array([m.position + c for c, _, _ in slots]),
                      velocity=np.array([m.velocity + c1 for _, c1, _ in slots]),
                      yaw=np.full(n, m.yaw), yaw_rate=np.full(n, m.yaw_rate),
                      acceleration=np.full((n, 3), np.nan))


def command_problem(out: Any, rows: int) -> str | None:
    """What is wrong with a law's output for ``rows`` agents (None: a FleetCommand of the
    right shapes, every value finite)."""
    if not isinstance(out, FleetCommand):
        return f"returned a {type(out).__name__}, expected a FleetCommand"
    for f in fields(FleetCommand):
        value = np.asarray(getattr(out, f.name))
        shape = (rows,) if f.name.startswith("yaw") else (rows, 3)
        if value.shape != shape:
            return f"returned {f.name} of shape {value.shape}, expected {shape}"
        if not np.all(np.isfinite(value)):
            return f"returned a {f.name} that is not finite"
    return None


def checked_law(kind: FormationLawKind, setup: FormationSetup, name: str) -> FormationLaw:
    """A law of ``kind`` for ``setup``, checked against `FormationLaw` by one command on
    `reference_state` at t = 0; KindError (one line) saying what is wrong."""
    n = len(setup.agents)
    try:
        law = kind(setup)
    except Exception as exc:  # the user's code: its own words, on one line
        raise KindError(f"{name!r} cannot fly this formation: {_reason(exc)}") from None
    for method in ("command", "errors"):
        if not callable(getattr(law, method, None)):
            raise KindError(f"{name!r} is not a FormationLaw: missing {method}()")
    integral = getattr(law, "integral", None)
    if not isinstance(integral, PositionIntegral) or integral.hold.shape != (n,):
        raise KindError(f"{name!r} is not a FormationLaw: missing integral (a PositionIntegral "
                        f"of {n} rows; PositionIntegral.inactive({n}) for none)")
    # the paper's law answers this one command in its numpy form: numba's load (0.6 s) is
    # left to the flight, which does it while the vehicles start (gcs.run.fly)
    numpy_form = isinstance(law, FormationFleet) and law.compiled
    try:
        if numpy_form:
            law.compiled = False  # type: ignore[attr-defined]
        out = law.command(0.0, reference_state(setup))
    except Exception as exc:
        raise KindError(f"{name!r}: command() failed on the formation at t = 0 "
                        f"({_reason(exc)})") from None
    finally:
        if numpy_form:
            law.compiled = True  # type: ignore[attr-defined]
    problem = command_problem(out, n)
    if problem is not None:
        raise KindError(f"{name!r} is not a FormationLaw: command() {problem}")
    return law


def flat_problem(out: Any) -> str | None:
    """What is wrong with a trajectory's sample (None: a FlatOutput, (3,) vectors, all
    finite)."""
    if not isinstance(out, FlatOutput):
        return f"returned a {type(out).__name__}, expected a FlatOutput"
    for f in fields(FlatOutput):
        value = np.asarray(getattr(out, f.name))
        shape = () if f.name.startswith("yaw") else (3,)
        if value.shape != shape:
            return f"returned {f.name} of shape {value.shape}, expected {shape or 'a number'}"
        if not np.all(np.isfinite(value)):
            return f"returned a {f.name} that is not finite"
    return None


def build_trajectory(kind: str, params: Mapping[str, Any]) -> Trajectory:
    """m(t) of a shipped kind (`make_trajectory`) or of ``module:Name`` with ``params`` as
    keywords, checked by one sample at t = 0; KindError (one line) otherwise."""
    if kind in TRAJECTORY_KINDS:
        return make_trajectory(kind, **params)
    problem = name_problem(kind, TRAJECTORY_KINDS)
    if problem is not None:
        raise KindError(problem, naming=True)
    build: TrajectoryKind = _protocol_kind(kind, "Trajectory", ("sample",))
    try:
        trajectory = build(**params)
    except Exception as exc:  # the user's code: its own words, on one line
        raise KindError(f"{kind!r}: {_reason(exc)}") from None
    if not callable(getattr(trajectory, "sample", None)):
        raise KindError(f"{kind!r} is not a Trajectory: missing sample()", naming=True)
    try:
        flat = trajectory.sample(0.0)
    except Exception as exc:
        raise KindError(f"{kind!r}: sample(0.0) failed ({_reason(exc)})") from None
    problem = flat_problem(flat)
    if problem is not None:
        raise KindError(f"{kind!r} is not a Trajectory: sample(0.0) {problem}")
    return trajectory


class MissionLaws(dict[int, AgentLaw]):
    """A mission's per-agent laws (the leader's m(t) and gains, every follower's labels and
    gains) with the law kind that flies them all (`build_law`)."""

    def __init__(self, laws: Mapping[int, AgentLaw], kind: FormationLawKind = paper_law
                 ) -> None:
        super().__init__(laws)
        self.kind = kind


def law_kind_of(laws: Mapping[int, AgentLaw]) -> FormationLawKind:
    """The kind ``laws`` are flown with: a `MissionLaws`' own, else the paper's."""
    return laws.kind if isinstance(laws, MissionLaws) else paper_law


def build_law(kind: FormationLawKind, graph: FormationGraph, laws: Mapping[int, AgentLaw]
              ) -> FormationLaw:
    """The law of ``kind`` for ``graph`` and the per-agent ``laws`` the station keeps."""
    return kind(FormationSetup.of(graph, laws))
