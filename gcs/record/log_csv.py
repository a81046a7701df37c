"""log.csv's layout (every column's unit, frame and meaning: :mod:`gcs.record.columns`): the
header a recorder writes, and reading a run folder's log back."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gcs.record.columns import SEPARATION_FIELDS, TIMING_FIELDS, log_columns

__all__ = ["SEPARATION_COLUMNS", "TIMING_COLUMNS", "header", "load_log"]

#: The per-tick timing columns after the agents' (`gcs.record.columns.TIMING_FIELDS`).
TIMING_COLUMNS: tuple[str, ...] = tuple(c.name for c in TIMING_FIELDS)
#: After them, the smallest distance between any two vehicles at that instant, m.
SEPARATION_COLUMNS: tuple[str, ...] = tuple(c.name for c in SEPARATION_FIELDS)

#: How load_log groups an agent's columns: key suffix -> slice of AGENT_COLUMNS.
_GROUPS: dict[str, slice] = {
    "position": slice(0, 3),
    "velocity": slice(3, 6),
    "euler": slice(6, 9),
    "euler_d": slice(9, 12),
    "reference": slice(12, 15),
    "error": slice(15, 18),
    "r": slice(18, 21),
    "thrust": slice(21, 22),
}


def header(agents: Sequence[int], truth: bool = False) -> list[str]:
    """The column names of log.csv for these agents, in column order (``truth``: with the
    truth columns, `gcs.estimation.truth`, last)."""
    return [c.name for c in log_columns(agents, truth)]


def load_log(run_dir: Path) -> dict[str, np.ndarray]:
    """Read a run folder's log.csv back.

    Returns ``t`` (N,), s; ``agents`` (sysids, int array); ``leader`` (0-d int array, -1 if
    summary.json is missing); per agent ``a<id>_position``, ``_velocity``, ``_euler``,
    ``_euler_d``, ``_reference``, ``_error``, ``_r`` as (N, 3) and ``a<id>_thrust`` as (N,);
    with the truth columns (``gcs.estimation.truth``) also ``a<id>_true_position`` and
    ``_true_velocity``; also every raw column by its header name. A truncated last row
    (killed run) is dropped.
    """
    run_dir = Path(run_dir)
    with open(run_dir / "log.csv", encoding="utf-8") as f:
        header = f.readline().strip().split(",")
        rows = []
        for line in f:
            cells = line.rstrip("\n").split(",")
            if len(cells) != len(header) or not line.endswith("\n"):
                break  # the row being written when the run died
            rows.append([float(c) if c else math.nan for c in cells])
    data = np.array(rows, dtype=float).reshape(-1, len(header))
    out: dict[str, np.ndarray] = {name: data[:, k] for k, name in enumerate(header)}
    agents = sorted(
        {int(name.split("_", 1)[0][1:]) for name in header[1:]
         if name not in TIMING_COLUMNS + SEPARATION_COLUMNS},
        key=lambda i: header.index(f"a{i}_x"),
    )
    out["agents"] = np.array(agents, dtype=int)
    for agent in agents:
        if f"a{agent}_true_x" in header:
            at = header.index(f"a{agent}_true_x")
            out[f"a{agent}_true_position"] = data[:, at:at + 3]
            out[f"a{agent}_true_velocity"] = data[:, at + 3:at + 6]
        first = header.index(f"a{agent}_x")
        for group, cols in _GROUPS.items():
            block = data[:, first + cols.start : first + cols.stop]
            out[f"a{agent}_{group}"] = block[:, 0] if group == "thrust" else block
    leader = -1
    try:
        with open(run_dir / "summary.json", encoding="utf-8") as f:
            leader = int(json.load(f)["leader"])
    except (OSError, ValueError, KeyError, TypeError):
        pass
    out["leader"] = np.array(leader)
    return out
