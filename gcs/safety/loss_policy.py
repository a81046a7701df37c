"""What the formation becomes when vehicles are lost: the mission's ``safety.leader_loss``
policy over the repaired graph (`gcs.safety.graph_repair`).

A lost follower's followers re-attach to its own neighbours and the rest fly on. A lost
leader either stops the formation (``hold`` or ``land``: the survivors are told to) or
hands the lead to the first survivor of the promotion order (``promote``), which tracks
m(t) shifted by its own offset while the graph is re-rooted at it. Every loss is kept, with
the mission time, how long the vehicle had been silent and what was done, for the record.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from gcs.control.formation import FormationGraph
from gcs.control.laws import FollowerFormation, LeaderTracking
from gcs.safety.graph_repair import repaired_graph, repaired_laws

__all__ = ["Loss", "LossPolicy"]

Law = LeaderTracking | FollowerFormation


@dataclass
class Loss:
    """One loss, as recorded: ``t`` mission s, ``silent_s`` vehicle s without a frame."""

    vehicle: int
    t: float
    silent_s: float
    role: str  # leader | follower
    outcome: str  # what the formation did, one phrase

    def as_dict(self) -> dict[str, object]:
        return {"vehicle": self.vehicle, "t_s": round(self.t, 3),
                "silent_s": round(self.silent_s, 3), "role": self.role,
                "outcome": self.outcome}


@dataclass
class Verdict:
    """What to do after a loss: fly ``graph`` with ``laws``, or stop with ``stop`` (hold or
    land) for the reason ``line``. ``line`` is the one line a user reads either way."""

    line: str
    graph: FormationGraph | None = None
    laws: dict[int, Law] | None = None
    stop: str | None = None
    outcome: str = ""
    """What the formation did, one phrase (the record's)."""


class LossPolicy:
    """The flown graph and laws, and how they change as vehicles are lost.

    graph, laws: the mission's; leader_loss: hold | land | promote; promotion_order: who
    leads next, first available first (None: the vehicles in graph vertex order)."""

    def __init__(self, graph: FormationGraph, laws: Mapping[int, Law], leader_loss: str,
                 promotion_order: Sequence[int] | None = None) -> None:
        self.original = graph
        self.original_laws = dict(laws)
        self.graph = graph
        self.laws = dict(laws)
        self.leader_loss = leader_loss
        order = promotion_order if promotion_order is not None else graph.followers
        self.promotion_order = [int(i) for i in order]
        self.losses: list[Loss] = []
        self._roles: dict[int, str] = {}

    @property
    def lost(self) -> set[int]:
        return {loss.vehicle for loss in self.losses}

    def lose(self, silent: Mapping[int, float], t: float) -> Verdict:
        """Vehicles ``silent`` (sysid -> vehicle s without a frame) are lost at mission time
        ``t``, s: the graph and laws to fly now, or the stop."""
        gone = self.lost | set(silent)
        survivors = [v for v in self.graph.vertices if v not in gone]
        names = ", ".join(f"vehicle {s} ({silent[s]:.1f} s silent)" for s in sorted(silent))
        leader = self.graph.leader
        self._roles = {v: "leader" if v == leader else "follower" for v in silent}
        if not survivors:
            verdict = Verdict(f"lost {names}: no vehicle left", stop="hold",
                              outcome="no vehicle left")
        elif leader in silent and self.leader_loss != "promote":
            what = f"the leader; formation stopped, survivors {self.leader_loss}"
            verdict = Verdict(f"lost {names}: {what}", stop=self.leader_loss, outcome=what)
        else:
            if leader in silent:
                nxt = [i for i in self.promotion_order if i not in gone]
                if not nxt:
                    what = ("the leader, and no one left in the promotion order; formation "
                            "stopped, survivors hold")
                    verdict = Verdict(f"lost {names}: {what}", stop="hold", outcome=what)
                    self._keep(silent, t, verdict)
                    return verdict
                leader = nxt[0]
            graph = repaired_graph(self.original, gone, leader)
            laws = repaired_laws(graph, self.original, self.original_laws)
            what = self._change(graph)
            verdict = Verdict(f"lost {names}; {what}", graph, laws, outcome=what)
            self.graph, self.laws = graph, laws
        self._keep(silent, t, verdict)
        return verdict

    def unread(self, suspects: set[int]) -> tuple[FormationGraph, dict[int, Law]]:
        """The graph to fly while ``suspects`` (followers, silent but not yet lost) cannot be
        trusted: they keep flying on their own neighbours, but nobody reads them; their
        followers read the suspects' own neighbours instead (labels composed, as for a
        loss). No suspects: the graph flown now."""
        if not suspects:
            return self.graph, self.laws
        leader = self.graph.leader
        around = repaired_graph(self.original, self.lost | suspects, leader)
        labels = dict(around.labels)
        for k in suspects:
            own = repaired_graph(self.original, self.lost | (suspects - {k}), leader)
            for j in own.neighbours(k):
                labels[(j, k)] = own.labels[(j, k)]
        graph = FormationGraph(list(self.graph.vertices), leader, labels)
        graph.validate()
        return graph, repaired_laws(graph, self.original, self.original_laws)

    def _change(self, graph: FormationGraph) -> str:
        """The new graph in a phrase: the leader if it changed, and who follows whom now."""
        parts = []
        if graph.leader != self.graph.leader:
            parts.append(f"vehicle {graph.leader} leads (m(t) shifted by "
                         f"{self.original.offsets_from_leader()[graph.leader].round(3).tolist()}"
                         " m)")
        moved = [i for i in graph.followers
                 if graph.neighbours(i) != self.graph.neighbours(i)]
        for i in moved:
            reads = " and ".join(str(j) for j in graph.neighbours(i))
            parts.append(f"{i} follows {reads}")
        return "; ".join(parts) if parts else "the rest fly on"

    def describe(self, graph: FormationGraph) -> str:
        """``graph`` against the graph flown now, in a phrase (who follows whom instead)."""
        return self._change(graph)

    def _keep(self, silent: Mapping[int, float], t: float, verdict: Verdict) -> None:
        for s in sorted(silent):
            self.losses.append(Loss(s, t, silent[s], self._roles[s], verdict.outcome))

    def summary(self) -> dict[str, object]:
        """For summary.json: the losses and the graph flown at the end."""
        return {
            "leader_loss": self.leader_loss,
            "lost": [loss.as_dict() for loss in self.losses],
            "leader": self.graph.leader,
            "edges": [{"from": j, "to": i, "offset": c.round(6).tolist()}
                      for (j, i), c in sorted(self.graph.labels.items())],
        }
