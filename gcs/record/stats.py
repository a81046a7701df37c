"""The summary's error statistics: per agent, convergence times, final and whole-run
maximum |e|, and RMS/max |e| and attitude errors over the evaluation window (each field's
meaning: docs/record.md). Memory stays bounded: running values for the whole run, and a
buffer of the window only."""

from __future__ import annotations

import math
import warnings
from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["ErrorStatistics", "attitude_error"]

#: Convergence thresholds on |e|, m, and their summary names.
_THRESHOLDS: tuple[tuple[float, str], ...] = ((0.05, "5cm"), (0.01, "1cm"))

def attitude_error(euler: np.ndarray, euler_d: np.ndarray) -> np.ndarray:
    """eta - eta_d for roll, pitch, yaw, rad, each wrapped to (-pi, pi].

    Wrapping matters for yaw: the leader's desired yaw is unwrapped while measured yaw comes
    back in -pi..pi, and a 2 pi difference is no error at all.
    """
    d = np.asarray(euler, dtype=float) - np.asarray(euler_d, dtype=float)
    return np.angle(np.exp(1j * d))


class _AgentStats:
    """Running statistics of one agent's error over the whole run (bounded memory)."""

    def __init__(self) -> None:
        # Per threshold: the time since which |e| has stayed below it (None while above).
        self.settled_since: list[float | None] = [None] * len(_THRESHOLDS)
        self.max_error = 0.0
        self.final_error = math.nan

    def update(self, t: float, e_norm: float) -> None:
        if not math.isfinite(e_norm):
            return
        for k, (threshold, _) in enumerate(_THRESHOLDS):
            if e_norm >= threshold:
                self.settled_since[k] = None
            elif self.settled_since[k] is None:
                self.settled_since[k] = t
        self.max_error = max(self.max_error, e_norm)
        self.final_error = e_norm



class ErrorStatistics:
    """Every agent's error statistics over a run, fed one control instant at a time."""

    def __init__(self, agents: Sequence[int], leader: int, evaluation_window: float) -> None:
        """agents: sysids, in the order of the arrays given to :meth:`add`; leader: the
        leader's sysid; evaluation_window: length of the final stretch the RMS/max errors are
        taken over, s (<= 0 means the whole run)."""
        self.agents = list(agents)
        self.leader = leader
        self.evaluation_window = float(evaluation_window)
        self.t_first: float | None = None
        self.t_last: float | None = None
        self.rows = 0
        self._stats = {i: _AgentStats() for i in self.agents}
        # Window buffer: (t, |e| per agent, |eta - eta_d| per agent and axis).
        self._window: deque[tuple[float, np.ndarray, np.ndarray]] = deque()
        # Window statistics as running sums, used when the window is the whole run.
        self._sum_sq = np.zeros(len(self.agents))
        self._count = np.zeros(len(self.agents))
        self._max_e = np.full(len(self.agents), np.nan)
        self._max_att = np.full((len(self.agents), 3), np.nan)

    def add(self, t: float, e_norms: np.ndarray, att_errors: np.ndarray) -> None:
        """One instant at mission time t, s: |e| per agent (m, NaN for an agent without a sample)
        and |eta - eta_d| per agent and axis (rad), rows in agents order."""
        for agent, e_norm in zip(self.agents, e_norms.tolist(), strict=True):
            self._stats[agent].update(t, e_norm)
        if self.t_first is None:
            self.t_first = t
        self.t_last = t
        self.rows += 1
        self._window.append((t, e_norms, att_errors))
        if self.evaluation_window > 0:
            # Keep samples with t >= t_last - window: exactly the final stretch at close.
            while self._window and self._window[0][0] < t - self.evaluation_window - 1e-9:
                self._window.popleft()
        else:
            # The window is the whole run: fold into running sums instead of keeping history.
            self._fold_whole_run()

    def duration(self) -> float:
        """Mission time from the first instant to the last, s (0 before any)."""
        if self.t_first is None or self.t_last is None:
            return 0.0
        return self.t_last - self.t_first

    def per_agent(self) -> tuple[dict[str, Any], tuple[float, float]]:
        """summary.json's ``per_agent`` (sysid as a string -> its statistics), and the span
        of the evaluation window, s (NaN, NaN before any instant)."""
        rms, max_e, max_att, span = self._window_stats()
        per_agent: dict[str, Any] = {}
        for k, agent in enumerate(self.agents):
            stats = self._stats[agent]
            entry: dict[str, Any] = {"role": "leader" if agent == self.leader else "follower"}
            for (_, name), since in zip(_THRESHOLDS, stats.settled_since, strict=True):
                entry[f"convergence_time_{name}_s"] = since
            entry["rms_error_mm"] = 1e3 * float(rms[k])
            entry["max_error_mm"] = 1e3 * float(max_e[k])
            entry["max_error_mm_run"] = 1e3 * stats.max_error if self.rows else math.nan
            entry["final_error_mm"] = 1e3 * stats.final_error
            entry["max_attitude_error_deg"] = dict(
                zip(("roll", "pitch", "yaw"), np.degrees(max_att[k]).tolist(), strict=True)
            )
            per_agent[str(agent)] = entry
        return per_agent, span

    def _fold_whole_run(self) -> None:
        """Move the newest window entry into the whole-run running sums."""
        _, e, att = self._window.pop()
        ok = np.isfinite(e)
        self._sum_sq[ok] += e[ok] ** 2
        self._count[ok] += 1
        self._max_e = np.fmax(self._max_e, e)
        self._max_att = np.fmax(self._max_att, att)

    def _window_stats(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[float, float]]:
        """RMS |e|, max |e| (m) and max attitude error per axis (rad) over the window."""
        n = len(self.agents)
        if self.evaluation_window <= 0:
            with np.errstate(invalid="ignore", divide="ignore"):
                rms = np.sqrt(self._sum_sq / self._count)
            if self.t_first is None or self.t_last is None:
                return rms, self._max_e, self._max_att, (math.nan, math.nan)
            return rms, self._max_e, self._max_att, (self.t_first, self.t_last)
        if not self._window:
            return (np.full(n, np.nan), np.full(n, np.nan), np.full((n, 3), np.nan),
                    (math.nan, math.nan))  # fmt: skip
        e = np.array([row[1] for row in self._window])
        att = np.array([row[2] for row in self._window])
        with warnings.catch_warnings():
            # All-NaN columns (an agent lost for the whole window) give NaN, and warn.
            warnings.simplefilter("ignore", RuntimeWarning)
            rms = np.sqrt(np.nanmean(e**2, axis=0))
            max_e = np.nanmax(e, axis=0)
            max_att = np.nanmax(att, axis=0)
        return rms, max_e, max_att, (self._window[0][0], self._window[-1][0])
