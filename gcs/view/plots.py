"""The paper's figures from a run folder (matplotlib, Agg backend, no display needed).

- ``fig4_trajectories.png``: the agents' paths in 3-D, start "o", end "x" (paper Fig. 4),
  with the leader's reference m(t) dashed.
- ``fig5_formation.png``: the XY plane, the agents marked every 4 s of sim time and the
  formation polygon drawn between them (paper Fig. 5).
- ``errors_agent<id>.png``: position errors e_x, e_y, e_z (m) and attitude errors
  roll, pitch, yaw (eta - eta_d, rad) against time, one file per agent (paper Figs. 6-8).

All in the mission's ENU world. matplotlib is the optional ``plot`` extra; it is imported only
when a figure is drawn, and its absence is a :class:`PlotError` with a one-line message.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gcs.record.log_csv import load_log
from gcs.record.stats import attitude_error

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

SNAPSHOT_PERIOD = 4.0
"""Sim time between formation snapshots in Fig. 5, s (as in the paper)."""

_DPI = 110


class PlotError(Exception):
    """A figure cannot be drawn; str() is one line for the user."""


def _figure(width: float, height: float) -> Figure:
    """A Figure (inches) on an Agg canvas: no pyplot state, safe without a display."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise PlotError(
            "plotting needs matplotlib: install the plot extra (pip install 'formation-sitl[plot]')"
        ) from None
    fig = Figure(figsize=(width, height), dpi=_DPI)
    FigureCanvasAgg(fig)
    return fig


def _label(agent: int, leader: int) -> str:
    return f"R{agent} (leader)" if agent == leader else f"R{agent}"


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
    fig = _figure(7.0, 6.0)
    ax = fig.add_subplot(projection="3d")
    for k, agent in enumerate(log["agents"].tolist()):
        p = _finite_rows(log[f"a{agent}_position"])
        if not len(p):
            continue
        colour = f"C{k % 10}"
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color=colour, lw=1.2, label=_label(agent, leader))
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


def _fig5(log: dict[str, np.ndarray], leader: int, path: Path) -> None:
    fig = _figure(8.0, 6.0)
    ax = fig.add_subplot()
    agents = log["agents"].tolist()
    t = log["t"]
    for k, agent in enumerate(agents):
        p = log[f"a{agent}_position"]
        ax.plot(p[:, 0], p[:, 1], color=f"C{k % 10}", lw=0.6, alpha=0.5,
                label=_label(agent, leader))  # fmt: skip
    if len(t):
        snapshots = np.arange(t[0], t[-1] + 1e-9, SNAPSHOT_PERIOD)
        rows = np.unique(np.searchsorted(t, snapshots - 1e-9).clip(0, len(t) - 1))
        for row in rows:
            xy = np.array([log[f"a{a}_position"][row, :2] for a in agents])
            ok = np.all(np.isfinite(xy), axis=1)
            poly = _outline(xy[ok])
            if len(poly) >= 2:
                ax.plot(poly[:, 0], poly[:, 1], color="0.35", lw=0.8)
            for k, agent in enumerate(agents):
                if ok[k]:
                    marker = "s" if agent == leader else "o"
                    ax.plot(*xy[k], marker=marker, ms=4, color=f"C{k % 10}")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"Formation of the agents, every {SNAPSHOT_PERIOD:g} s")
    ax.grid(True, lw=0.3)
    ax.legend(loc="upper right", fontsize="small")
    fig.savefig(path)


def _errors(log: dict[str, np.ndarray], agent: int, leader: int, path: Path) -> None:
    fig = _figure(10.0, 6.0)
    axes: list[list[Axes]] = fig.subplots(2, 3, sharex=True).tolist()
    t = log["t"]
    e = log[f"a{agent}_error"]
    att = attitude_error(log[f"a{agent}_euler"], log[f"a{agent}_euler_d"])
    for j, name in enumerate(("x", "y", "z")):
        ax = axes[0][j]
        ax.plot(t, e[:, j], lw=1.0, color="C0")
        ax.set_ylabel(f"e_{name} (m)")
        ax.grid(True, lw=0.3)
    for j, name in enumerate(("roll", "pitch", "yaw")):
        ax = axes[1][j]
        ax.plot(t, att[:, j], lw=1.0, color="C3")
        ax.set_ylabel(f"{name} error (rad)")
        ax.set_xlabel("t (s)")
        ax.grid(True, lw=0.3)
    role = "leader, e = xi - m(t)" if agent == leader else "follower, e = xi_i - xi_j - C_ji(t)"
    fig.suptitle(f"Errors of agent R{agent} ({role})")
    fig.tight_layout()
    fig.savefig(path)


def plot_run(run_dir: Path) -> list[Path]:
    """Draw the paper's figures from a run folder's log.csv into the same folder.

    Returns the paths written: fig4_trajectories.png, fig5_formation.png and
    errors_agent<id>.png per agent. Raises PlotError (one-line message) if matplotlib is
    missing or the folder has no log.
    """
    run_dir = Path(run_dir)
    if not (run_dir / "log.csv").is_file():
        raise PlotError(f"{run_dir}: no log.csv (is this a run folder?)")
    _figure(1.0, 1.0)  # fail early, before reading anything, if matplotlib is missing
    log = load_log(run_dir)
    if not len(log["t"]):
        raise PlotError(f"{run_dir / 'log.csv'}: no samples to plot")
    leader = int(log["leader"])
    written = [run_dir / "fig4_trajectories.png", run_dir / "fig5_formation.png"]
    _fig4(log, leader, written[0])
    _fig5(log, leader, written[1])
    for agent in log["agents"].tolist():
        path = run_dir / f"errors_agent{agent}.png"
        _errors(log, agent, leader, path)
        written.append(path)
    return written
