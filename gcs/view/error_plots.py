"""The error figures of a run (paper Figs. 6-8, and one of the whole fleet), on log axes in
mm so that the millimetre steady error reads as well as the metre take-off transient:

- ``errors_agent<id>.png``: one agent's |e_x|, |e_y|, |e_z| (mm, its |e| in grey behind)
  and attitude errors |roll|, |pitch|, |yaw| (eta - eta_d wrapped, deg) against mission
  time, s;
- ``errors_overview.png``: |e| (mm) of every agent on one axis.

Both shade the evaluation window and draw the expect block's bounds of the agent's role over
their judged span (:mod:`gcs.view.run_marks`); e is (35) for the leader, (36) for a follower,
ENU m in log.csv.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gcs.record.stats import attitude_error
from gcs.view.figure import agent_colour, agent_label, draw_bounds, new_figure, shade_window
from gcs.view.run_marks import RunMarks

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["draw_agent_errors", "draw_overview"]

#: The percentile of |e| over the window that sets a log axis' floor: a component's dips at
#: its zero crossings go down without end and would squash everything else.
_STEADY_PERCENTILE = 5.0
#: More agents than this: followers drawn thin and unlabelled.
_LABELLED_AGENTS = 10


def _limits(values: np.ndarray, t: np.ndarray, marks: RunMarks,
            bounds: Sequence[float] = ()) -> tuple[float, float]:
    """Log-axis limits, decades, for errors (N, k): up to the largest (and the bounds), down
    to the decade of the lowest column's steady level (its 5th percentile over the window,
    over the second half without one)."""
    a = marks.window[0] if marks.window is not None else t[0] + (t[-1] - t[0]) / 2
    steady = values[t >= a - 1e-9]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all NaN: a lost agent
        top = float(np.nanmax(values)) if np.isfinite(values).any() else 1.0
        levels: np.ndarray = (np.nanpercentile(steady, _STEADY_PERCENTILE, axis=0)
                              if len(steady) else np.array([]))
    finite = [float(v) for v in np.atleast_1d(levels) if np.isfinite(v) and v > 0]
    top = max([top, *(1.5 * b for b in bounds)])
    if not top > 0:
        top = 1.0  # nothing but exact zeros (an axis the simulator holds still)
    low = max(min(finite, default=top / 1e3), top * 1e-8)
    return 10.0 ** np.floor(np.log10(low)), 10.0 ** np.ceil(np.log10(top * 1.2))


def _positive(values: np.ndarray) -> np.ndarray:
    """Values for a log axis: exact zeros (an axis the simulator holds still) left out."""
    return np.where(values > 0, values, np.nan)


def _time_axis(ax: Axes, t: np.ndarray) -> None:
    ax.set_xlim(float(t[0]), float(t[-1]))
    ax.grid(True, which="major", lw=0.3)
    ax.grid(True, which="minor", axis="y", lw=0.2, alpha=0.5)


def draw_agent_errors(log: dict[str, np.ndarray], agent: int, marks: RunMarks,
                      path: Path) -> None:
    """errors_agent<id>.png (module docstring)."""
    leader = int(log["leader"])
    t = log["t"]
    e_mm = 1e3 * np.abs(log[f"a{agent}_error"])
    norm = 1e3 * np.linalg.norm(log[f"a{agent}_error"], axis=1)
    att = np.degrees(np.abs(attitude_error(log[f"a{agent}_euler"], log[f"a{agent}_euler_d"])))
    role = "leader" if agent == leader else "formation"
    span = (float(t[0]), float(t[-1]))
    bounds = marks.bounds_of(role)
    fig = new_figure(12.0, 7.0)
    axes: list[list[Axes]] = fig.subplots(2, 3, sharex=True).tolist()
    lo, hi = _limits(np.column_stack([norm, e_mm]), t, marks, [b.mm for b in bounds])
    for j, name in enumerate(("x", "y", "z")):
        ax = axes[0][j]
        ax.set_yscale("log")
        shade_window(ax, marks, span, label=j == 0)
        ax.plot(t, _positive(norm), lw=0.8, color="0.75", label="|e|", zorder=2)
        ax.plot(t, _positive(e_mm[:, j]), lw=0.8, color="C0",
                label="|e_x|, |e_y|, |e_z| (one a panel)", zorder=3)
        draw_bounds(ax, bounds, float(t[-1]), label=j == 0)
        ax.set_ylim(lo, hi)
        ax.set_ylabel(f"|e_{name}| (mm)")
        _time_axis(ax, t)
    fig.legend(*axes[0][0].get_legend_handles_labels(), loc="lower center", ncol=3,
               fontsize="small", frameon=False)
    att_lo, att_hi = _limits(att, t, marks)
    for j, name in enumerate(("roll", "pitch", "yaw")):
        ax = axes[1][j]
        ax.set_yscale("log")
        shade_window(ax, marks, span, label=False)
        ax.plot(t, _positive(att[:, j]), lw=0.8, color="C3", zorder=3)
        ax.set_ylim(att_lo, att_hi)
        ax.set_ylabel(f"|{name} error| (deg)")
        ax.set_xlabel("t (s)")
        _time_axis(ax, t)
    law = "e = xi - m(t), (35)" if agent == leader else "e = xi_i - xi_j - C_ji(t), (36)"
    title = f"Errors of agent {agent_label(agent, leader)}: {law}"
    stats = marks.window_errors.get(agent)
    if stats is not None and marks.window is not None:
        title += (f"\nover the evaluation window {marks.window[0]:g}-{marks.window[1]:g} s: "
                  f"RMS |e| {stats[0]:.3g} mm, max {stats[1]:.3g} mm")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0.0, 0.04, 1.0, 1.0))
    fig.savefig(path)


def draw_overview(log: dict[str, np.ndarray], marks: RunMarks, path: Path) -> None:
    """errors_overview.png (module docstring)."""
    leader = int(log["leader"])
    agents: list[int] = log["agents"].tolist()
    t = log["t"]
    norms = 1e3 * np.stack([np.linalg.norm(log[f"a{a}_error"], axis=1) for a in agents], axis=1)
    many = len(agents) > _LABELLED_AGENTS
    fig = new_figure(11.0, 5.5)
    ax = fig.add_subplot()
    ax.set_yscale("log")
    shade_window(ax, marks, (float(t[0]), float(t[-1])))
    followers = 0
    for k, agent in enumerate(agents):
        if agent == leader:
            continue
        label = None if many and followers else (
            f"followers ({len(agents) - 1})" if many else agent_label(agent, leader))
        ax.plot(t, _positive(norms[:, k]), color="C0" if many else agent_colour(k),
                lw=0.5 if many else 0.9, alpha=0.6 if many else 1.0, label=label, zorder=2)
        followers += 1
    if leader in agents:
        k = agents.index(leader)
        ax.plot(t, _positive(norms[:, k]), color="k" if many else agent_colour(k), lw=1.4,
                label=agent_label(leader, leader), zorder=3)
    draw_bounds(ax, marks.bounds, float(t[-1]))
    lo, hi = _limits(norms, t, marks, [b.mm for b in marks.bounds])
    ax.set_ylim(lo, hi)
    _time_axis(ax, t)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|e| (mm)")
    ax.set_title("Error |e| of every agent: leader (35) |xi - m(t)|, "
                 "followers (36) |xi_i - xi_j - C_ji(t)|", fontsize=10)
    ax.legend(loc="upper right", fontsize="small", ncol=2 if len(agents) > 5 else 1)
    fig.tight_layout()
    fig.savefig(path)
