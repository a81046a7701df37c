"""A campaign's output folder: the journal of finished runs, the table, the campaign's plan.

``OUT/journal.jsonl`` gets one JSON line per run as soon as the run is over (flown, failed,
timed out or refused), so a campaign stopped at any point keeps every run it finished and a
start again skips them (by each run's key, a digest of its mission). ``OUT/results.parquet``
and ``OUT/results.csv`` hold the table, one row per run in run order: ``run``, ``key``, one
column per varied mission path, ``stable`` (the closed-loop verdict of formation check),
``status``, ``reason``, ``exit_code``, ``wall_s`` and the collected figures
(gcs.campaign.figures). ``OUT/campaign.json`` is the plan the report needs: the campaign,
its base mission and the grid.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pandas as pd

from gcs.campaign.expand import RunPlan
from gcs.campaign.spec import Campaign

__all__ = ["JOURNAL", "META", "TABLE_CSV", "TABLE_PARQUET", "Journal", "read_meta",
           "read_table", "write_meta", "write_table"]

JOURNAL, META = "journal.jsonl", "campaign.json"
TABLE_PARQUET, TABLE_CSV = "results.parquet", "results.csv"
RUN_STATUSES_OK = ("finished", "out_of_tolerance")
"""Runs that flew to their end (judged against the mission's expectations)."""


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


class Journal:
    """Append-only record of finished runs (one JSON object a line)."""

    def __init__(self, out: Path) -> None:
        self.path = out / JOURNAL

    def load(self) -> dict[str, dict[str, Any]]:
        """Recorded rows by run key; a torn last line (the campaign killed mid-write) is
        skipped, and its run flies again."""
        rows: dict[str, dict[str, Any]] = {}
        if not self.path.is_file():
            return rows
        for line in self.path.read_text(encoding="utf-8").splitlines():
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(row, dict) and "key" in row:
                rows[row["key"]] = row
        return rows

    def append(self, row: dict[str, Any]) -> None:
        with self.path.open("a", encoding="utf-8") as f:
            f.write(json.dumps({k: _json_safe(v) for k, v in row.items()}) + "\n")
            f.flush()


def plan_row(plan: RunPlan) -> dict[str, Any]:
    """The plan's part of a row: run, key, the varied values, the stability verdict."""
    return {"run": plan.index, "key": plan.key, **plan.values, "stable": plan.stable}


def _column(series: pd.Series) -> pd.Series:
    """Parquet wants one type a column: mixed values (a choice of strings and numbers) as
    text."""
    kinds = {type(v) for v in series if v is not None and not (isinstance(v, float)
                                                                 and math.isnan(v))}
    if len(kinds) > 1 and not kinds <= {int, float}:
        return series.map(lambda v: None if v is None else str(v))
    return series


def write_table(out: Path, plans: list[RunPlan], rows: dict[str, dict[str, Any]]) -> pd.DataFrame:
    """The table of every recorded run in run order, as Parquet and CSV; returns it."""
    records = [rows[p.key] | plan_row(p) for p in plans if p.key in rows]
    frame = pd.DataFrame.from_records(records)
    if not frame.empty:
        first = [c for c in plan_row(plans[0]) if c in frame]
        frame = frame[first + [c for c in frame.columns if c not in first]]
        frame = frame.apply(_column)
    frame.to_parquet(out / TABLE_PARQUET, engine="pyarrow", index=False)
    frame.to_csv(out / TABLE_CSV, index=False)
    return frame


def read_table(out: Path) -> pd.DataFrame:
    return pd.read_parquet(out / TABLE_PARQUET, engine="pyarrow")


def write_meta(out: Path, campaign: Campaign, source: str, base: dict,
               duration: float | None) -> None:
    meta = {"source": source, "campaign": campaign.model_dump(mode="json"),
            "base_mission": json.loads(json.dumps(base, default=str)), "duration": duration}
    (out / META).write_text(json.dumps(meta, indent=1), encoding="utf-8")


def read_meta(out: Path) -> dict[str, Any]:
    return json.loads((out / META).read_text(encoding="utf-8"))
