"""The run folder's datapackage.json: log.csv described as a Frictionless Tabular Data Package
(Data Package and Table Schema, v1), so that a tool that reads those standards can load the log
with every column's type, unit, frame and meaning.

The schema's fields are built from `gcs.record.columns`, the definitions the recorder writes
log.csv's header from, in the same order. Each field carries the Table Schema's ``name``,
``type`` (every column is a ``number``) and ``description`` (the meaning), and two properties
of this project's own, ``unit`` (``m``, ``m/s``, ``m/s^2``, ``rad``, ``s``, ``ms``, ``1``) and
``frame`` (``ENU``, ``FLU body in ENU, ZYX Euler``, ``mission time``, ...). An empty cell is a
missing value; ``nan`` (in the rows recorded after a stop, the columns no law computed) is a
number, as the Table Schema reads it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from gcs.record.columns import Column

__all__ = ["DATAPACKAGE", "datapackage"]

DATAPACKAGE = "datapackage.json"
"""The descriptor's file name in a run folder."""


def _field(column: Column) -> dict[str, Any]:
    return {"name": column.name, "type": "number", "unit": column.unit, "frame": column.frame,
            "description": column.meaning}


def datapackage(columns: Sequence[Column]) -> dict[str, Any]:
    """The descriptor of a run folder whose log.csv has ``columns`` (in order)."""
    return {
        "profile": "tabular-data-package",
        "name": "formation-run",
        "title": "A formation flight's run record",
        "description": "log.csv: one row per control instant of the flight (docs/record.md "
        "describes every file of the run folder).",
        "resources": [{
            "name": "log",
            "path": "log.csv",
            "profile": "tabular-data-resource",
            "title": "The numeric log",
            "format": "csv",
            "mediatype": "text/csv",
            "encoding": "utf-8",
            "dialect": {"delimiter": ",", "lineTerminator": "\n", "header": True},
            "schema": {"fields": [_field(c) for c in columns], "missingValues": [""]},
        }],
    }  # fmt: skip
