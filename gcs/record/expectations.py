"""What a flight must show to count as flown as planned: the mission's ``expect:`` block, and
its check from the recorded samples.

An ``expect:`` block bounds the errors of the paper's (35)/(36) per role and the distance
between agents::

    expect:
      from_s: null                  # judged span: null -> the evaluation window
      leader: {max_mm: 1.0}         # |e_n| = |xi_n - m(t)|
      formation: {max_mm: 10.0, rms_mm: 5.0}   # |e_i| = |xi_i - xi_j - C_ji(t)|, each follower
      min_separation_m: 0.5         # any two agents, while both are airborne

Errors are judged over the span from ``from_s`` (mission time, s) to the end of the flight;
by default over the evaluation window, the final stretch of the planned flight that the
summary's RMS/max errors use (one trajectory period: 50-100 s for the paper's mission). The
separation is judged over the whole flight, at every instant at which both agents of a pair
are more than ``airborne_above_m`` above their start heights: on the ground the agents are
where the mission put them (a grid may be tighter there), in the air a close pass is a near
collision whatever the phase.

:class:`ExpectationMonitor` folds each logged instant in as it comes (memory bounded by the
number of agents, whatever the length of the flight) and reports each expectation with its
measured value, where and when it was worst, and pass/fail.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np
from pydantic import Field

from gcs.strict import Strict

_Positive = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0)]
_NonNegative = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0)]




class ErrorBound(Strict):
    """Bounds on one role's error norm |e| over the judged span; unset bounds are not judged."""

    max_mm: _Positive | None = Field(
        None, description="Largest |e| allowed at any instant of the span, mm. Default: none."
    )
    rms_mm: _Positive | None = Field(
        None, description="Largest RMS of |e| over the span allowed, mm. Default: none."
    )


class Expect(Strict):
    """What the flight must show (module gcs.record.expectations); a violated expectation ends the
    run
    with status out_of_tolerance and exit code 1."""

    from_s: _NonNegative | None = Field(
        None,
        description="Mission time, s, from which errors are judged, to the end of the flight. "
        "Default null: the evaluation window (the last trajectory period of the planned "
        "flight, else its last 10 s).",
    )
    leader: ErrorBound = Field(
        default_factory=ErrorBound, description="Bounds on the leader's tracking error (35)."
    )
    formation: ErrorBound = Field(
        default_factory=ErrorBound, description="Bounds on each follower's formation error (36)."
    )
    min_separation_m: _Positive | None = Field(
        None,
        description="Smallest distance allowed between any two agents, m, judged while both are "
        "airborne. Default: none.",
    )
    airborne_above_m: _Positive = Field(
        0.2, description="Height above its start, m, above which an agent counts as airborne "
        "for the separation. Default 0.2.",
    )  # fmt: skip


@dataclass
class _Worst:
    """The running worst of one quantity: value, and where and when it was seen."""

    value: float = math.nan
    agent: str = ""
    t: float = math.nan


class ExpectationMonitor:
    """Checks an Expect block from the logged instants, streaming (O(agents) memory).

    agents: sysids in log order; leader: the leader's sysid; start_z: each agent's start
    height (ENU up, m), in the same order; from_s: start of the judged span, mission s;
    end_s: planned end of this flight, mission s. A flight that ends before the span starts
    (shortened with ``--duration``) cannot show its error bounds: they are reported as not
    judged (``pass`` null), not as held; the separation is judged all the same."""

    def __init__(
        self,
        expect: Expect,
        agents: list[int],
        leader: int,
        start_z: list[float],
        from_s: float,
        end_s: float = math.inf,
    ) -> None:
        self.expect = expect
        self.judged = end_s > from_s + 1e-9
        self.agents = list(agents)
        self.from_s = float(from_s)
        self.is_leader = np.array([a == leader for a in self.agents])
        self.start_z = np.asarray(start_z, dtype=float)
        n = len(self.agents)
        self._max = np.full(n, -math.inf)
        self._max_t = np.full(n, math.nan)
        self._sum_sq = np.zeros(n)
        self._count = np.zeros(n, dtype=np.int64)
        self._span = [math.nan, math.nan]
        self._separation = _Worst(math.inf)
        self._pairs = np.triu_indices(n, k=1)

    def update(self, t: float, error_norm: np.ndarray, position: np.ndarray) -> None:
        """One logged instant: |e| per agent (m, NaN if missing), positions (n, 3) ENU m."""
        if t >= self.from_s - 1e-9:
            ok = np.isfinite(error_norm)
            worse = ok & (error_norm > self._max)
            self._max[worse] = error_norm[worse]
            self._max_t[worse] = t
            self._sum_sq[ok] += error_norm[ok] ** 2
            self._count[ok] += 1
            if math.isnan(self._span[0]):
                self._span[0] = t
            self._span[1] = t
        if self.expect.min_separation_m is not None and len(self.agents) > 1:
            self._update_separation(t, position)

    def _update_separation(self, t: float, position: np.ndarray) -> None:
        airborne = position[:, 2] - self.start_z > self.expect.airborne_above_m
        if airborne.sum() < 2:
            return
        i, j = self._pairs
        both = airborne[i] & airborne[j]
        d = np.linalg.norm(position[i[both]] - position[j[both]], axis=1)
        if d.size == 0:
            return
        # nanargmin's first smallest non-NaN distance, without its wrapper's cost per tick
        k = int(np.argmin(np.where(np.isnan(d), np.inf, d))) if np.isfinite(d).any() else -1
        if k >= 0 and d[k] < self._separation.value:
            a, b = self.agents[i[both][k]], self.agents[j[both][k]]
            self._separation = _Worst(float(d[k]), f"{a} and {b}", t)

    # -- results ---------------------------------------------------------------------------

    def results(self) -> list[dict[str, Any]]:
        """Each expectation: name, bound, measured value, agent and time of the worst, pass."""
        out: list[dict[str, Any]] = []
        span = list(self._span)
        for role, bound, mask in (
            ("leader", self.expect.leader, self.is_leader),
            ("formation", self.expect.formation, ~self.is_leader),
        ):
            if not mask.any():
                continue
            for kind, value in (("max_mm", bound.max_mm), ("rms_mm", bound.rms_mm)):
                if value is None:
                    continue
                if not self.judged:
                    out.append({"expectation": f"{role}.{kind}", "bound": value,
                                "measured": None, "unit": "mm", "from_s": self.from_s,
                                "pass": None, "note": "not judged: the flight ends before "
                                f"t={self.from_s:g} s"})  # fmt: skip
                elif kind == "max_mm":
                    out.append(self._max_result(role, value, mask, span))
                else:
                    out.append(self._rms_result(role, value, mask, span))
        if self.expect.min_separation_m is not None and len(self.agents) > 1:
            worst = self._separation
            measured = worst.value if math.isfinite(worst.value) else None
            out.append({
                "expectation": "min_separation_m", "bound": self.expect.min_separation_m,
                "measured": measured, "unit": "m", "agents": worst.agent or None,
                "t_s": worst.t if measured is not None else None,
                "pass": measured is None or measured >= self.expect.min_separation_m,
            })  # fmt: skip
        return out

    def _max_result(self, role: str, bound: float, mask: np.ndarray, span: list) -> dict:
        idx = np.flatnonzero(mask)
        missing = [self.agents[k] for k in idx if self._count[k] == 0]
        k = idx[int(np.argmax(self._max[idx]))]
        measured = None if missing else 1e3 * float(self._max[k])
        return {
            "expectation": f"{role}.max_mm", "bound": bound, "measured": measured, "unit": "mm",
            "agent": missing[0] if missing else self.agents[k],
            "t_s": None if missing else float(self._max_t[k]), "from_s": self.from_s,
            "span_s": span,
            "pass": measured is not None and measured <= bound,
        }  # fmt: skip

    def _rms_result(self, role: str, bound: float, mask: np.ndarray, span: list) -> dict:
        idx = np.flatnonzero(mask)
        missing = [self.agents[k] for k in idx if self._count[k] == 0]
        with np.errstate(invalid="ignore", divide="ignore"):
            rms = np.sqrt(self._sum_sq[idx] / self._count[idx])
        k = int(np.nanargmax(rms)) if not missing else 0
        measured = None if missing else 1e3 * float(rms[k])
        return {
            "expectation": f"{role}.rms_mm", "bound": bound, "measured": measured, "unit": "mm",
            "agent": missing[0] if missing else self.agents[idx[k]], "from_s": self.from_s,
            "span_s": span,
            "pass": measured is not None and measured <= bound,
        }  # fmt: skip


def violation_line(result: dict[str, Any]) -> str:
    """One line for a failed expectation, naming the agent, the time and the value."""
    name = result["expectation"]
    if name == "min_separation_m":
        return (
            f"agents {result['agents']} {result['measured']:.3f} m apart at "
            f"t={result['t_s']:.2f} s < min separation {result['bound']:g} m"
        )
    role, kind = name.split(".")
    what = "max" if kind == "max_mm" else "rms"
    if result["measured"] is None:
        return (
            f"agent {result['agent']}: no error samples from t={result['from_s']:.2f} s on "
            f"({role} {what} {result['bound']:g} mm not shown)"
        )
    if kind == "max_mm":
        return (
            f"agent {result['agent']} error {result['measured']:.1f} mm at "
            f"t={result['t_s']:.2f} s > {role} max {result['bound']:g} mm"
        )
    span = result["span_s"]
    return (
        f"agent {result['agent']} RMS error {result['measured']:.1f} mm over "
        f"{span[0]:.2f}-{span[1]:.2f} s > {role} rms {result['bound']:g} mm"
    )


def verdict(results: list[dict[str, Any]]) -> str | None:
    """None if no expectation was violated (held or not judged), else the first violation's
    line (and how many more)."""
    failed = [r for r in results if r["pass"] is False]
    if not failed:
        return None
    more = f" (and {len(failed) - 1} more expectation(s) violated)" if len(failed) > 1 else ""
    return violation_line(failed[0]) + more
