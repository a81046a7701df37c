"""A campaign's report, drawn from its table (``formation campaign report DIR`` redraws it):

- ``report/error_distribution.png``: the metric over every flown run, with its 50th, 95th and
  99th percentiles;
- ``report/error_vs_<path>.png``: the metric against each varied field, by status;
- for a two-dimensional grid of numbers, ``report/heatmap.png``: the median metric per grid
  point, the points the mission loader refused marked, and where both dimensions are position gains,
  the closed loop's unstable region (max Re lambda(M) >= 0, the computation of formation
  check) over the plane; ``report/heatmap.csv`` the same numbers per grid point;
- ``report/report.md``: runs by status, percentiles, the grid points that missed the
  mission's expectations, the runs that failed and why.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from gcs.campaign.expand import describe
from gcs.campaign.paths import with_values
from gcs.campaign.spec import Campaign
from gcs.campaign.stability import gain_paths, margin, margin_map, stable
from gcs.campaign.table import RUN_STATUSES_OK, read_meta, read_table
from gcs.mission.loading import parse_mission

__all__ = ["PERCENTILES", "draw_report", "grid_cells", "percentiles"]

PERCENTILES = (50, 95, 99)
STATUS_COLOURS = {"finished": "tab:blue", "out_of_tolerance": "tab:orange"}


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def percentiles(values: pd.Series) -> dict[int, float]:
    """The report's percentiles of a column over its finite values (empty: NaN)."""
    v = pd.to_numeric(values, errors="coerce").dropna().to_numpy(dtype=float)
    return {p: float(np.percentile(v, p)) if len(v) else math.nan for p in PERCENTILES}


def _flown(table: pd.DataFrame) -> pd.DataFrame:
    return table[table["status"].isin(RUN_STATUSES_OK)]


def _distribution(table: pd.DataFrame, metric: str, name: str, path: Path) -> Path:
    plt = _plt()
    values = pd.to_numeric(_flown(table)[metric], errors="coerce").dropna()
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    if len(values):
        positive = values[values > 0]
        log = len(positive) == len(values) and positive.max() > 20 * positive.min()
        bins: Any = (np.geomspace(positive.min(), positive.max(), 30) if log else 30)
        ax.hist(values, bins=bins, color="tab:blue", alpha=0.8)
        if log:
            ax.set_xscale("log")
        # in the legend, not beside the lines: p95 and p99 often lie a few pixels apart
        for (p, v), style in zip(percentiles(values).items(), ("--", "-.", ":"), strict=True):
            ax.axvline(v, color="k", ls=style, lw=1.0, label=f"p{p} = {v:.4g}")
        ax.legend(fontsize=8, title="percentiles", title_fontsize=8)
    ax.set_xlabel(metric)
    ax.set_ylabel("runs")
    ax.set_title(f"{name}: {metric} over {len(values)} flown runs")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _numeric(series: pd.Series) -> bool:
    return bool(pd.to_numeric(series, errors="coerce").notna().all())


def _against(table: pd.DataFrame, dim: str, metric: str, path: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    labels: list[str] = []
    if _numeric(table[dim]):
        xs = pd.to_numeric(table[dim])
    else:
        labels = sorted(table[dim].astype(str).unique())
        xs = table[dim].astype(str).map(labels.index)
    y = pd.to_numeric(table[metric], errors="coerce")
    for status, colour in STATUS_COLOURS.items():
        mask = (table["status"] == status) & y.notna()
        if mask.any():
            ax.scatter(xs[mask], y[mask], s=14, color=colour, label=status)
    others = ~table["status"].isin(list(STATUS_COLOURS))
    if others.any():  # not flown to the end: along the top edge
        ax.scatter(xs[others], np.ones(int(others.sum())), s=24, marker="x", color="tab:red",
                   transform=ax.get_xaxis_transform(), clip_on=False,
                   label="refused / failed")
    if y.notna().any() and (y.dropna() > 0).all():
        ax.set_yscale("log")
    if labels:
        ax.set_xticks(range(len(labels)), labels)
    ax.set_xlabel(dim)
    ax.set_ylabel(metric)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def grid_cells(table: pd.DataFrame, campaign: Campaign, base: dict) -> pd.DataFrame:
    """Per point of a two-dimensional grid: x, y, runs, flown, failed, refused, missed
    (out_of_tolerance), the median metric, and the closed loop's verdict and margin there
    (max Re lambda(M), 1/s) when both dimensions are position gains."""
    x_path, y_path = list(campaign.grid)[:2]
    metric = campaign.report.metric
    gains = gain_paths([x_path, y_path])
    graph = parse_mission(base, "base mission").graph() if gains else None
    rows = []
    for x in campaign.grid[x_path]:
        for y in campaign.grid[y_path]:
            cell = table[(table[x_path] == x) & (table[y_path] == y)]
            flown = _flown(cell)
            row: dict[str, Any] = {
                "x": x, "y": y, "runs": len(cell), "flown": len(flown),
                "refused": int((cell["status"] == "refused").sum()),
                "failed": int((~cell["status"].isin([*RUN_STATUSES_OK, "refused"])).sum()),
                "missed": int((cell["status"] == "out_of_tolerance").sum()),
                f"median_{metric}": float(pd.to_numeric(flown[metric], errors="coerce")
                                          .median()) if len(flown) else math.nan,
            }
            if graph is not None:
                data = with_values(base, {x_path: x, y_path: y})
                row["stable"] = stable(data, graph)
                row["margin"] = margin(data, graph)
            rows.append(row)
    return pd.DataFrame(rows)


def _to_value(index: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Grid index (cell k spans k - 1/2 .. k + 1/2) -> value, piecewise linear between the
    grid's values, so equal cells show an uneven grid and the region between its points."""
    if len(centres) == 1:
        return centres[0] + index
    ends = [2 * centres[0] - centres[1], 2 * centres[-1] - centres[-2]]  # half a step out
    knots = np.concatenate([[-0.5], np.arange(len(centres)), [len(centres) - 0.5]])
    values = np.concatenate([[(ends[0] + centres[0]) / 2], centres,
                             [(ends[1] + centres[-1]) / 2]])
    return np.interp(index, knots, values)


def _heatmap(cells: pd.DataFrame, campaign: Campaign, base: dict, path: Path) -> Path:
    plt = _plt()
    from matplotlib.colors import LogNorm

    x_path, y_path = list(campaign.grid)[:2]
    metric = campaign.report.metric
    xs = np.array(sorted(set(campaign.grid[x_path])), dtype=float)
    ys = np.array(sorted(set(campaign.grid[y_path])), dtype=float)
    z = np.full((len(ys), len(xs)), np.nan)
    for _, c in cells.iterrows():
        z[list(ys).index(float(c["y"])), list(xs).index(float(c["x"]))] = c[f"median_{metric}"]
    fig, ax = plt.subplots(figsize=(6.8, 5.2))
    ax.set_facecolor("0.9")  # grid points with no flown run
    finite = z[np.isfinite(z) & (z > 0)]
    norm = LogNorm(finite.min(), finite.max()) if len(finite) and finite.max() > finite.min() \
        else None
    ix, iy = np.arange(len(xs) + 1) - 0.5, np.arange(len(ys) + 1) - 0.5
    mesh = ax.pcolormesh(ix, iy, np.ma.masked_invalid(z), cmap="viridis", norm=norm)
    fig.colorbar(mesh, ax=ax, label=f"median {metric}")
    if "margin" in cells:
        fx, fy = np.linspace(ix[0], ix[-1], 101), np.linspace(iy[0], iy[-1], 101)
        graph = parse_mission(base, "base mission").graph()
        m = margin_map(base, graph, x_path, _to_value(fx, xs), y_path, _to_value(fy, ys))
        ax.contourf(fx, fy, (m >= 0).astype(float), levels=[0.5, 1.5], colors="none",
                    hatches=["///"])
        ax.contour(fx, fy, m, levels=[0.0], colors="red", linewidths=1.2)
        ax.plot([], [], color="red", label="max Re λ(M) = 0 (hatched: unstable)")
    for _, c in cells.iterrows():
        cx, cy = list(xs).index(float(c["x"])), list(ys).index(float(c["y"]))
        verdict_unstable = "stable" in c and not bool(c["stable"])
        text = "unstable" if verdict_unstable else (
            "refused" if c["refused"] and not c["flown"] else
            (f"{c[f'median_{metric}']:.3g}" if c["flown"] else "-"))
        if c["missed"]:
            text += f"\n{c['missed']}/{c['runs']} missed"
        if c["failed"]:
            text += f"\n{c['failed']} failed"
        ax.text(cx, cy, text, ha="center", va="center", fontsize=7,
                color="red" if c["missed"] or c["failed"] else "black",
                bbox={"boxstyle": "round,pad=0.2", "fc": "white", "alpha": 0.75, "lw": 0})
    ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs])
    ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys])
    ax.set_xlabel(x_path)
    ax.set_ylabel(y_path)
    ax.set_title(f"{campaign.name}: median {metric} per grid point")
    if "margin" in cells:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _markdown(table: pd.DataFrame, campaign: Campaign, cells: pd.DataFrame | None) -> str:
    metric = campaign.report.metric
    lines = [f"# Campaign {campaign.name}", "", f"{len(table)} runs recorded.", "",
             "| status | runs |", "| --- | ---: |"]
    for status, count in table["status"].value_counts().items():
        lines.append(f"| {status} | {count} |")
    lines += ["", "Percentiles over the flown runs:", "",
              "| figure | " + " | ".join(f"p{p}" for p in PERCENTILES) + " |",
              "| --- |" + " ---: |" * len(PERCENTILES)]
    flown = _flown(table)
    columns = [metric] + [c for c in ("formation_max_mm", "formation_rms_mm", "leader_max_mm",
                                      "leader_rms_mm") if c != metric and c in table]
    for column in columns:
        if column in table:
            pct = percentiles(flown[column])
            lines.append(f"| {column} | " + " | ".join(f"{v:.3f}" for v in pct.values()) + " |")
    if "min_separation_m" in flown and flown["min_separation_m"].notna().any():
        closest = pd.to_numeric(flown["min_separation_m"], errors="coerce").dropna()
        low = np.percentile(closest.to_numpy(dtype=float), [1, 5, 50])
        worst = flown.loc[closest.idxmin()]
        lines += ["", f"Closest two vehicles per run (min_separation_m, the whole record): "
                  f"p1 {low[0]:.3f} m, p5 {low[1]:.3f} m, p50 {low[2]:.3f} m; the closest "
                  f"{closest.min():.3f} m (run {worst['run']})."]
    if cells is not None:
        x_path, y_path = list(campaign.grid)[:2]
        lines += ["", f"Per grid point ({x_path}, {y_path}):", "",
                  f"| {x_path} | {y_path} | runs | flown | missed expectations | failed | "
                  f"median {metric} | closed loop |", "| --- | --- | ---: | ---: | ---: | ---: "
                  "| ---: | --- |"]
        for _, c in cells.iterrows():
            verdict = ("-" if "stable" not in c else
                       ("stable" if c["stable"] else "unstable")
                       + f" ({c['margin'] + 0.0:+.3f})")  # + 0.0: -0.0 prints as +0.000
            lines.append(f"| {c['x']} | {c['y']} | {c['runs']} | {c['flown']} | {c['missed']} "
                         f"| {c['failed']} | {c[f'median_{metric}']:.3f} | {verdict} |")
    failed = table[~table["status"].isin([*RUN_STATUSES_OK, "refused"])]
    if len(failed):
        lines += ["", "Runs that failed (first 20; not in the percentiles):", ""]
        for _, r in failed.head(20).iterrows():
            values = describe({p: r[p] for p in campaign.varied})
            lines.append(f"- run {r['run']} ({values}): {r['status']}: {r['reason']}")
    missed = table[table["status"] == "out_of_tolerance"]
    if len(missed):
        lines += ["", "Runs that missed the mission's expectations (first 20):", ""]
        for _, r in missed.head(20).iterrows():
            values = describe({p: r[p] for p in campaign.varied})
            lines.append(f"- run {r['run']} ({values}): {r['reason']}")
    return "\n".join(lines) + "\n"


def draw_report(out: Path) -> list[Path]:
    """Draw the report of a campaign folder from its table; returns the files written."""
    table = read_table(out)
    meta = read_meta(out)
    campaign = Campaign.model_validate(meta["campaign"])
    base = meta["base_mission"]
    folder = out / "report"
    folder.mkdir(exist_ok=True)
    metric = campaign.report.metric
    written = []
    if metric not in table:
        table[metric] = math.nan
    written.append(_distribution(table, metric, campaign.name,
                                 folder / "error_distribution.png"))
    for dim in campaign.varied:
        if dim in table:
            name = dim.replace("[", "_").replace("]", "").replace(".", "_")
            written.append(_against(table, dim, metric, folder / f"error_vs_{name}.png"))
    cells = None
    if len(campaign.grid) == 2 and len(table) and all(
            _numeric(pd.Series(v)) for v in campaign.grid.values()):
        cells = grid_cells(table, campaign, base)
        cells.to_csv(folder / "heatmap.csv", index=False)
        written.append(folder / "heatmap.csv")
        written.append(_heatmap(cells, campaign, base, folder / "heatmap.png"))
    md = folder / "report.md"
    md.write_text(_markdown(table, campaign, cells), encoding="utf-8")
    written.append(md)
    return written
