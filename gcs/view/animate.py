"""The flight as a video: the paper's Fig. 5 (the formation in the XY plane, with its
snapshots) drawn as it happens, from a run folder.

Each video frame shows, in the mission's ENU world: the leader's m(t) (faint, the next
seconds dashed), each agent's trail over the last ``trail_s`` mission seconds, the formation
polygon and the graph's edges as they are now (turning with the leader's yaw), the Fig. 5
snapshots taken so far (grey, each labelled with its mission time; the instants of
``fig5_formation.png``, :mod:`gcs.view.run_marks`), and the mission time and each agent's |e|
in mm; below, the strip chart of |e| per agent (mm, log) with the evaluation window shaded
and the expect bounds over their judged span. ``speed`` mission seconds go by per video
second, at ``fps`` frames per second.

MP4 (H.264) through matplotlib's ffmpeg writer with the ffmpeg binary that ``imageio-ffmpeg``
ships; GIF through Pillow (matplotlib's own dependency). Both are in the ``plot`` extra.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gcs.record.log_csv import load_log
from gcs.view.figure import PlotError, draw_bounds, new_figure, shade_window
from gcs.view.plots import _outline
from gcs.view.run_marks import RunMarks, run_marks, snapshot_times

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["AnimationError", "animate_run"]

AHEAD_S = 5.0  # mission s of m(t) drawn dashed ahead of the present
MAX_LABELLED = 6  # agents whose |e| is written out (more: the leader and the worst follower)


class AnimationError(Exception):
    """The animation cannot be made; str() is one line for the user."""


def _writer(path: Path, fps: int) -> Any:
    """matplotlib's writer for the file's kind: Pillow for .gif, else ffmpeg (imageio-ffmpeg)."""
    from matplotlib import animation, rcParams

    if path.suffix.lower() == ".gif":
        return animation.PillowWriter(fps=fps)
    try:
        import imageio_ffmpeg
    except ImportError:
        raise AnimationError("an MP4 needs imageio-ffmpeg: pip install 'formation-sitl[plot]' "
                             "(or write a GIF with --gif)") from None
    rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
    return animation.FFMpegWriter(fps=fps, codec="libx264",
                                  extra_args=["-pix_fmt", "yuv420p", "-preset", "veryfast"])


def _mission_scene(run_dir: Path) -> tuple[np.ndarray | None, list[tuple[int, int]], str]:
    """m(t) sampled every 0.1 s, the graph's edges and the mission's name, from mission.yaml
    (None, [] and the folder's name when it no longer loads)."""
    from gcs.mission.loading import MissionError, load_mission

    try:
        mission = load_mission(run_dir / "mission.yaml")
        trajectory = mission.build_trajectory()
        times = np.arange(0.0, mission.duration + AHEAD_S + 0.05, 0.1)
        m = np.array([trajectory.sample(float(t)).position for t in times])
        return m, sorted(mission.graph().labels), mission.name
    except (MissionError, ValueError, OSError):
        return None, [], run_dir.name


class _Scene:
    """The figure's artists, updated in place frame by frame."""

    def __init__(self, log: dict[str, np.ndarray], m: np.ndarray | None,
                 edges: list[tuple[int, int]], marks: RunMarks, width: float) -> None:
        self.log, self.m = log, m
        self.agents: list[int] = log["agents"].tolist()
        self.leader = int(log["leader"])
        self.index = {a: k for k, a in enumerate(self.agents)}
        self.edges = [(self.index[j], self.index[i]) for j, i in edges
                      if j in self.index and i in self.index]
        self.p = np.stack([log[f"a{a}_position"] for a in self.agents], axis=1)  # (T, N, 3)
        self.e_mm = 1000 * np.stack([np.linalg.norm(log[f"a{a}_error"], axis=1)
                                     for a in self.agents], axis=1)  # (T, N)
        self.fig = new_figure(width, 0.75 * width)
        grid = self.fig.add_gridspec(2, 1, height_ratios=[3.0, 1.0], hspace=0.3,
                                     left=0.8 / width, right=0.98, top=0.93, bottom=0.1)
        self.ax: Axes = self.fig.add_subplot(grid[0])
        self.ex: Axes = self.fig.add_subplot(grid[1])
        self.snapshots = snapshot_times(log, marks.window).tolist()
        self._setup(marks)

    def _colour(self, k: int) -> str:
        return f"C{k % 10}"

    def _setup(self, marks: RunMarks) -> None:
        ax, ex, t = self.ax, self.ex, self.log["t"]
        xy = self.p[:, :, :2].reshape(-1, 2)
        xy = xy[np.all(np.isfinite(xy), axis=1)]
        if self.m is not None:
            xy = np.vstack([xy, self.m[:, :2]])
            ax.plot(self.m[:, 0], self.m[:, 1], color="0.8", lw=0.8, zorder=1)
        lo, hi = xy.min(axis=0) - 0.5, xy.max(axis=0) + 0.5
        # widen the shorter side so that equal scales fill the axes' box
        box = ax.get_position()
        aspect = (box.height * self.fig.get_figheight()) / (box.width * self.fig.get_figwidth())
        centre, half = (lo + hi) / 2, (hi - lo) / 2
        half = np.maximum(half, [half[1] / aspect, half[0] * aspect])
        ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
        ax.set_ylim(centre[1] - half[1], centre[1] + half[1])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.grid(True, lw=0.3)
        self.ahead = ax.plot([], [], "k--", lw=1.0, zorder=2)[0]
        many = len(self.agents) > 12
        self.trails = [ax.plot([], [], color=self._colour(k), lw=0.6 if many else 1.2,
                               alpha=0.7, zorder=3)[0] for k in range(len(self.agents))]
        self.edge_lines = ax.plot([], [], color="0.55", lw=0.6, zorder=4)[0]
        self.polygon = ax.plot([], [], color="0.2", lw=1.2, zorder=5)[0]
        size = 12 if many else 30
        self.dots = ax.scatter(np.zeros(len(self.agents)), np.zeros(len(self.agents)), s=size,
                               c=[self._colour(k) for k in range(len(self.agents))],
                               marker="o", zorder=6)
        lead = self.index.get(self.leader, 0)
        self.lead_dot = ax.plot([], [], "s", ms=7, color=self._colour(lead), mec="k",
                                zorder=7)[0]
        self.labels = [ax.text(0.0, 0.0, f"R{a}", fontsize=7, zorder=8)
                       for a in (self.agents if not many else [])]
        self.text = ax.text(0.01, 0.99, "", transform=ax.transAxes, va="top", ha="left",
                            family="monospace", fontsize=8,
                            bbox={"fc": "white", "ec": "0.8", "alpha": 0.85})
        ex.set_yscale("log")
        ex.set_ylim(0.1, 1e4)
        ex.set_xlim(float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0)
        ex.set_ylabel("|e| (mm)")
        ex.set_xlabel("t (s)")
        ex.grid(True, lw=0.3)
        self.e_lines = [ex.plot([], [], color=self._colour(k), lw=0.8)[0]
                        for k in range(len(self.agents))]
        shade_window(ex, marks, (float(t[0]), float(t[-1])), label=False)
        draw_bounds(ex, marks.bounds, ex.get_xlim()[1], label=False)

    def _snapshot(self, row: int) -> None:
        """A Fig. 5 snapshot, kept for the rest of the video, labelled with its time."""
        xy = self.p[row, :, :2]
        ok = np.all(np.isfinite(xy), axis=1)
        if not ok.any():
            return
        poly = _outline(xy[ok])
        if len(poly) >= 2:
            self.ax.plot(poly[:, 0], poly[:, 1], color="0.6", lw=0.6, zorder=2)
        self.ax.scatter(xy[ok, 0], xy[ok, 1], s=6, color="0.5", zorder=2)
        top = xy[ok][np.argmax(xy[ok, 1])]  # above the formation's highest agent
        self.ax.annotate(f"{self.log['t'][row]:g} s", top, xytext=(0, 7),
                         textcoords="offset points", ha="center", fontsize=7, color="0.4",
                         zorder=2)

    def draw(self, t_now: float, trail_s: float) -> None:
        t = self.log["t"]
        row = int(np.clip(np.searchsorted(t, t_now + 1e-9) - 1, 0, len(t) - 1))
        while self.snapshots and self.snapshots[0] <= t[row] + 1e-9:
            self._snapshot(int(np.searchsorted(t, self.snapshots.pop(0) - 1e-9)))
        first = int(np.searchsorted(t, t[row] - trail_s))
        for k, line in enumerate(self.trails):
            line.set_data(self.p[first:row + 1, k, 0], self.p[first:row + 1, k, 1])
        xy = self.p[row, :, :2]
        ok = np.all(np.isfinite(xy), axis=1)
        self.dots.set_offsets(np.where(ok[:, None], xy, np.nan))
        for k, label in enumerate(self.labels):
            label.set_position((xy[k, 0] + 0.08, xy[k, 1] + 0.08))
        lead = self.index.get(self.leader)
        if lead is not None:
            self.lead_dot.set_data([xy[lead, 0]], [xy[lead, 1]])
        poly = _outline(xy[ok])
        self.polygon.set_data(poly[:, 0], poly[:, 1]) if len(poly) >= 2 else None
        seg = [np.array([[np.nan, np.nan]])]
        for j, i in self.edges:
            seg += [xy[[j, i]], np.array([[np.nan, np.nan]])]
        edges = np.vstack(seg)
        self.edge_lines.set_data(edges[:, 0], edges[:, 1])
        if self.m is not None:
            k0 = min(int(t[row] / 0.1), len(self.m) - 1)
            k1 = min(int((t[row] + AHEAD_S) / 0.1) + 1, len(self.m))
            self.ahead.set_data(self.m[k0:k1, 0], self.m[k0:k1, 1])
        for k, line in enumerate(self.e_lines):
            line.set_data(t[:row + 1], np.maximum(self.e_mm[:row + 1, k], 1e-3))
        self.text.set_text(self._caption(float(t[row]), row))

    def _caption(self, t: float, row: int) -> str:
        lines = [f"t = {t:6.2f} s"]
        e = self.e_mm[row]
        shown = list(range(len(self.agents)))
        if len(shown) > MAX_LABELLED:
            lead = self.index.get(self.leader, 0)
            followers = [k for k in shown if k != lead and math.isfinite(e[k])]
            worst = max(followers, key=lambda k: e[k]) if followers else lead
            shown = [lead, worst]
        for k in shown:
            role = "leader" if self.agents[k] == self.leader else "|e|"
            lines.append(f"R{self.agents[k]:<3} {role:>6} {e[k]:9.2f} mm")
        return "\n".join(lines)


def animate_run(run_dir: Path, out: Path, fps: int = 20, speed: float = 4.0,
                trail_s: float = 8.0, dpi: float = 100.0, width: float = 8.0
                ) -> tuple[Path, int]:
    """Write the flight of a run folder to ``out`` (.mp4, or .gif); returns the path and the
    number of frames. Raises AnimationError (one line) on a missing library or an empty log."""
    run_dir, out = Path(run_dir), Path(out)
    try:
        new_figure(1.0, 1.0)
    except PlotError as exc:
        raise AnimationError(str(exc)) from None
    log = load_log(run_dir)
    t = log["t"]
    if len(t) < 2:
        raise AnimationError(f"{run_dir / 'log.csv'}: fewer than two samples to animate")
    writer = _writer(out, fps)
    m, edges, name = _mission_scene(run_dir)
    scene = _Scene(log, m, edges, run_marks(run_dir, float(t[-1])), width)
    scene.fig.suptitle(f"{name}: formation in the XY plane, with snapshots ({speed:g}x)",
                       fontsize=10)
    frames = max(1, math.ceil((t[-1] - t[0]) / speed * fps)) + 1
    out.parent.mkdir(parents=True, exist_ok=True)
    with writer.saving(scene.fig, str(out), dpi):
        for k in range(frames):
            scene.draw(float(min(t[0] + k * speed / fps, t[-1])), trail_s)
            writer.grab_frame()
    return out, frames
