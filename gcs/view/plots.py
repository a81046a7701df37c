"""The paper's figures from a run folder (matplotlib, Agg backend, no display needed).

- ``fig4_trajectories.png``: the agents' paths in 3-D, start "o", end "x" (paper Fig. 4),
  with the leader's reference m(t) dashed.
- ``fig5_formation.png``: the XY plane, the agents' paths and a few snapshots of the
  formation after take-off, its polygon drawn between them and each labelled with its
  mission time (paper Fig. 5; the instants in :mod:`gcs.view.run_marks`).
- ``errors_agent<id>.png`` per agent and ``errors_overview.png``: the errors on log axes in
  mm and deg, with the evaluation window and the expect bounds (paper Figs. 6-8;
  :mod:`gcs.view.error_plots`).

All in the mission's ENU world, m, against mission time, s. matplotlib is the optional
``plot`` extra; it is imported only when a figure is drawn, and its absence is a
:class:`PlotError` with a one-line message.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gcs.record.log_csv import load_log
from gcs.view.error_plots import draw_agent_errors, draw_overview
from gcs.view.figure import PlotError, agent_colour, agent_label, new_figure
from gcs.view.run_marks import RunMarks, run_marks, snapshot_times

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["PlotError", "plot_run"]

# The canvas under its older name (the error budget's figure draws on it).
_figure = new_figure
#: More agents than this: Fig. 5's legend names the leader only.
_LABELLED_AGENTS = 10


def _finite_rows(a: np.ndarray) -> np.ndarray:
    """Rows of an (N, 3) array with every entry finite (a lost vehicle leaves NaN rows)."""
    return a[np.all(np.isfinite(a), axis=1)]


def _outline(points: np.ndarray) -> np.ndarray:
    """Closed polygon around XY points (k, 2): their convex hull, in order.

    The hull is the paper's triangle for three agents and a clean outline for larger
    formations; collinear or coincident agents give the segment between the extremes.
    """
    if len(points) < 3:
        return points
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(points)
    except QhullError:
        # Degenerate (on one line): sort along the principal direction, draw the segment.
        centred = points - points.mean(axis=0)
        direction = np.linalg.svd(centred, full_matrices=False)[2][0]
        order = np.argsort(centred @ direction)
        return points[[order[0], order[-1]]]
    return points[np.append(hull.vertices, hull.vertices[0])]


def _fig4(log: dict[str, np.ndarray], leader: int, path: Path) -> None:
    fig = new_figure(7.0, 6.0)
    ax = fig.add_subplot(projection="3d")
    for k, agent in enumerate(log["agents"].tolist()):
        p = _finite_rows(log[f"a{agent}_position"])
        if not len(p):
            continue
        colour = agent_colour(k)
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color=colour, lw=1.2,
                label=agent_label(agent, leader))
        ax.scatter(*p[0], color=colour, marker="o", s=30)
        ax.scatter(*p[-1], color=colour, marker="x", s=40)
    if leader in log["agents"].tolist():
        m = _finite_rows(log[f"a{leader}_reference"])
        if len(m):
            ax.plot(m[:, 0], m[:, 1], m[:, 2], "k--", lw=0.8, label="m(t)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title("Trajectories of the agents (o start, x end)")
    ax.legend(loc="upper left", fontsize="small")
    fig.savefig(path)


def _time_label(ax: Axes, xy: np.ndarray, centre: np.ndarray, t: float) -> None:
    """The snapshot's time just outside its formation, on the side away from the paths'
    centre (where the other snapshots are not)."""
    out = xy.mean(axis=0) - centre
    norm = float(np.hypot(*out))
    direction = out / norm if norm > 1e-9 else np.array([0.0, 1.0])
    anchor = xy[int(np.argmax((xy - xy.mean(axis=0)) @ direction))] if len(xy) > 1 else xy[0]
    ax.annotate(f"{t:g} s", anchor, xytext=tuple(16 * direction), textcoords="offset points",
                ha="center", va="center", fontsize=8, color="0.15", zorder=6,
                bbox={"fc": "white", "ec": "0.6", "lw": 0.5, "pad": 1.5, "alpha": 0.9})


def _fig5(log: dict[str, np.ndarray], leader: int, marks: RunMarks, path: Path) -> None:
    fig = new_figure(9.5, 6.0)
    ax = fig.add_subplot()
    agents = log["agents"].tolist()
    t = log["t"]
    many = len(agents) > _LABELLED_AGENTS
    for k, agent in enumerate(agents):
        p = log[f"a{agent}_position"]
        label = agent_label(agent, leader) if agent == leader or not many else None
        ax.plot(p[:, 0], p[:, 1], color=agent_colour(k), lw=0.6, alpha=0.45, label=label)
    times = snapshot_times(log, marks.window)
    rows = np.unique(np.searchsorted(t, times - 1e-9).clip(0, len(t) - 1))
    every = np.vstack([log[f"a{a}_position"][:, :2] for a in agents])
    centre = np.nanmean(every, axis=0)
    for row in rows:
        xy = np.array([log[f"a{a}_position"][row, :2] for a in agents])
        ok = np.all(np.isfinite(xy), axis=1)
        if not ok.any():
            continue
        poly = _outline(xy[ok])
        if len(poly) >= 2:
            ax.plot(poly[:, 0], poly[:, 1], color="0.3", lw=0.9)
        for k, agent in enumerate(agents):
            if ok[k]:
                marker = "s" if agent == leader else "o"
                ax.plot(*xy[k], marker=marker, ms=5, color=agent_colour(k), mec="0.2", mew=0.4)
        _time_label(ax, xy[ok], centre, float(t[row]))
    ax.set_aspect("equal", adjustable="datalim")
    ax.margins(0.08)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    shown = ", ".join(f"{v:g}" for v in t[rows])
    ax.set_title(f"Formation of the agents at t = {shown} s (square: leader)")
    ax.grid(True, lw=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    fig.tight_layout()
    fig.savefig(path)


def plot_run(run_dir: Path) -> list[Path]:
    """Draw the paper's figures from a run folder's log.csv into the same folder.

    Returns the paths written: fig4_trajectories.png, fig5_formation.png,
    errors_overview.png and errors_agent<id>.png per agent. Raises PlotError (one-line
    message) if matplotlib is missing or the folder has no log.
    """
    run_dir = Path(run_dir)
    if not (run_dir / "log.csv").is_file():
        raise PlotError(f"{run_dir}: no log.csv (is this a run folder?)")
    new_figure(1.0, 1.0)  # fail early, before reading anything, if matplotlib is missing
    log = load_log(run_dir)
    if not len(log["t"]):
        raise PlotError(f"{run_dir / 'log.csv'}: no samples to plot")
    leader = int(log["leader"])
    marks = run_marks(run_dir, float(log["t"][-1]))
    written = [run_dir / "fig4_trajectories.png", run_dir / "fig5_formation.png",
               run_dir / "errors_overview.png"]
    _fig4(log, leader, written[0])
    _fig5(log, leader, marks, written[1])
    draw_overview(log, marks, written[2])
    for agent in log["agents"].tolist():
        path = run_dir / f"errors_agent{agent}.png"
        draw_agent_errors(log, agent, marks, path)
        written.append(path)
    return written
