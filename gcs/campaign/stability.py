"""The closed-loop verdict over a gain plane: formation check's computation (gcs.control.stability,
M of (43)-(45)) at any position gains, for the heat map's unstable region.

The mission schema refuses k_p, k_d <= 0 before any eigenvalue is computed, so these
functions read the gains from plain mission data (numbers or [x, y, z], per-agent overrides
under ``gains.per_agent``) without validating them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gcs.campaign.paths import set_path, with_values
from gcs.control.formation import FormationGraph
from gcs.control.stability import check_stability, eigenvalues

__all__ = ["gain_paths", "margin", "margin_map", "position_gains", "stable"]


def _vec(value: Any) -> np.ndarray:
    return np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()


def position_gains(data: dict, agents: list[int]) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Agent id -> (k_p, k_d) per axis, as Mission.gains_for takes them (defaults 1, 1)."""
    gains = data.get("gains") or {}
    position = gains.get("position") or {}
    per_agent = {int(k): v for k, v in (gains.get("per_agent") or {}).items()}
    out = {}
    for agent in agents:
        own = (per_agent.get(agent) or {}).get("position") or {}
        kp = own.get("kp") if own.get("kp") is not None else position.get("kp", 1.0)
        kd = own.get("kd") if own.get("kd") is not None else position.get("kd", 1.0)
        out[agent] = (_vec(kp), _vec(kd))
    return out


def margin(data: dict, graph: FormationGraph) -> float:
    """Largest real part of the eigenvalues of M (43), 1/s: stable iff < 0."""
    gains = position_gains(data, graph.vertices)
    return float(eigenvalues([gains[v] for v in graph.vertices]).real.max())


def stable(data: dict, graph: FormationGraph) -> bool:
    """Theorem 1's verdict, as formation check gives it (check_stability)."""
    try:
        check_stability(graph, position_gains(data, graph.vertices))
    except ValueError:
        return False
    return True


def gain_paths(paths: list[str]) -> bool:
    """Whether every path is a position gain (the plane the closed loop depends on)."""
    def is_gain(path: str) -> bool:
        parts = path.replace("[", ".").split(".")
        return parts[0] == "gains" and "position" in parts and parts[-1] in ("kp", "kd")

    return bool(paths) and all(is_gain(p) for p in paths)


def margin_map(base: dict, graph: FormationGraph, x_path: str, xs: np.ndarray, y_path: str,
               ys: np.ndarray) -> np.ndarray:
    """margin() over a mesh: (len(ys), len(xs)), row j at ys[j]."""
    data = with_values(base, {})  # one copy, its two fields set at each point
    out = np.empty((len(ys), len(xs)))
    for j, y in enumerate(ys):
        for i, x in enumerate(xs):
            set_path(data, x_path, float(x))
            set_path(data, y_path, float(y))
            out[j, i] = margin(data, graph)
    return out
