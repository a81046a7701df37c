"""The figures' canvas and the marks they share: a matplotlib Figure on the Agg backend (no
display, no pyplot state), the shaded evaluation window and the expect block's bounds drawn
on an axis of mission time (s) against |e| (mm).

matplotlib is the optional ``plot`` extra; it is imported only when a figure is drawn, and its
absence is a :class:`PlotError` with a one-line message.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

from gcs.view.run_marks import Bound, RunMarks

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["PlotError", "agent_colour", "agent_label", "draw_bounds", "new_figure",
           "shade_window"]

DPI = 110
WINDOW_COLOUR = "#fff1c4"  # the evaluation window's shade: light, under everything
#: Line style per kind of bound; the colour says held (near black), violated (red) or not
#: judged (grey): none is an agent's colour, so a bound never reads as an agent's curve.
_BOUND_STYLE: dict[str, Literal["--", ":"]] = {"max": "--", "rms": ":"}
VERDICT_COLOUR = {True: "#262626", False: "#c62828", None: "#8c8c8c"}


class PlotError(Exception):
    """A figure cannot be drawn; str() is one line for the user."""


def new_figure(width: float, height: float) -> Figure:
    """A Figure (inches) on an Agg canvas: no pyplot state, safe without a display."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise PlotError(
            "plotting needs matplotlib: install the plot extra (pip install 'formation-sitl[plot]')"
        ) from None
    fig = Figure(figsize=(width, height), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def agent_label(agent: int, leader: int) -> str:
    return f"R{agent} (leader)" if agent == leader else f"R{agent}"


def agent_colour(k: int) -> str:
    """The colour of the k-th agent in log order, the same in every figure."""
    return f"C{k % 10}"


def shade_window(ax: Axes, marks: RunMarks, t: tuple[float, float],
                 label: bool = True) -> None:
    """The evaluation window as a light band behind the curves (labelled for a legend); a
    window over the whole run ``t`` (a flight shorter than its trajectory's period) is said
    in the legend, not shaded: a band over everything marks nothing."""
    if marks.window is None:
        return
    a, b = marks.window
    if a <= t[0] + 1e-6 and b >= t[1] - 1e-6:
        if label:
            ax.plot([], [], " ", label=f"evaluation window: the whole run, {a:g}-{b:g} s")
        return
    text = f"evaluation window {a:g}-{b:g} s" if label else None
    ax.axvspan(a, b, color=WINDOW_COLOUR, zorder=0, lw=0, label=text)


def draw_bounds(ax: Axes, bounds: list[Bound], t_end: float, label: bool = True) -> None:
    """Each bound as a horizontal line over its judged span (from_s to the end; a span that
    starts after the flight's end has nothing to draw), with its name, value and verdict
    written above its start."""
    for bound in bounds:
        if bound.from_s >= t_end:
            continue
        colour = VERDICT_COLOUR[bound.passed]
        ax.hlines(bound.mm, bound.from_s, t_end, colors=colour,
                  linestyles=_BOUND_STYLE[bound.kind], lw=1.3, zorder=4)
        if label:
            ax.annotate(bound.label(), (bound.from_s, bound.mm), xytext=(3, 2),
                        textcoords="offset points", fontsize=7, color=colour, zorder=5,
                        bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 0.5})
