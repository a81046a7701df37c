"""The figures a campaign collects from each run's summary.json: one flat row per run.

Standard columns (mm, m, s; None when the run has no such figure): ``formation_max_mm`` and
``formation_rms_mm`` (the worst follower's max and RMS formation error (36) over the
evaluation span), ``leader_max_mm``, ``leader_rms_mm`` (tracking error (35)),
``convergence_5cm_s`` (the last agent's time to stay within 5 cm), ``min_separation_m`` (the
closest two vehicles came over the whole record), ``expect_pass`` (every
expectation held: True, one violated: False, none judged: None), ``expect_<name>`` (each
expectation's measured value, e.g. ``expect_formation_max_mm``, ``expect_min_separation_m``)
and ``flight_wall_s`` (the run's own wall time). A campaign's ``collect:`` adds columns by
summary path (``per_agent.1.rms_error_mm``).
"""

from __future__ import annotations

import json
from typing import Any

__all__ = ["STANDARD", "collect", "figures"]

STANDARD = ("formation_max_mm", "formation_rms_mm", "leader_max_mm", "leader_rms_mm",
            "convergence_5cm_s", "min_separation_m", "expect_pass", "flight_wall_s")


def _worst(agents: list[dict], key: str) -> float | None:
    values = [a.get(key) for a in agents]
    if not values or any(v is None for v in values):
        return None
    return max(float(v) for v in values if v is not None)


def figures(summary: dict) -> dict[str, Any]:
    """The standard columns from one summary.json (an empty summary gives all None)."""
    agents = list(summary.get("per_agent", {}).values())
    followers = [a for a in agents if a.get("role") == "follower"]
    leader = [a for a in agents if a.get("role") == "leader"]
    row: dict[str, Any] = {
        "formation_max_mm": _worst(followers, "max_error_mm"),
        "formation_rms_mm": _worst(followers, "rms_error_mm"),
        "leader_max_mm": _worst(leader, "max_error_mm"),
        "leader_rms_mm": _worst(leader, "rms_error_mm"),
        "convergence_5cm_s": _worst(agents, "convergence_time_5cm_s"),
        "min_separation_m": (summary.get("min_separation") or {}).get("m"),
        "flight_wall_s": summary.get("wall_time_s"),
    }
    judged = [e["pass"] for e in summary.get("expectations", []) if e.get("pass") is not None]
    row["expect_pass"] = None if not judged else all(judged)
    for e in summary.get("expectations", []):
        row["expect_" + e["expectation"].replace(".", "_")] = e.get("measured")
    return row


def collect(summary: dict, paths: dict[str, str]) -> dict[str, Any]:
    """Columns named by the campaign's ``collect:``: the value at each dot path of the
    summary (a mapping or list there is kept as JSON text; a missing one is None)."""
    row: dict[str, Any] = {}
    for column, path in paths.items():
        node: Any = summary
        for part in path.split("."):
            if isinstance(node, dict) and part in node:
                node = node[part]
            elif isinstance(node, list) and part.isdigit() and int(part) < len(node):
                node = node[int(part)]
            else:
                node = None
                break
        row[column] = json.dumps(node) if isinstance(node, dict | list) else node
    return row
