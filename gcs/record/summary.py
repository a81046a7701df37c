"""summary.json on disk: JSON-safe values (NaN as null), whole-file writes, and the one way
the other tools read a run's summary back."""

from __future__ import annotations

import contextlib
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["SUMMARY", "finite_or_none", "read_summary", "write_json_atomically"]

SUMMARY = "summary.json"
"""The summary's file name in a run folder."""


def finite_or_none(value: Any) -> Any:
    """JSON-safe copy: numpy scalars to Python, NaN/inf to null (JSON has no NaN)."""
    if isinstance(value, dict):
        return {str(k): finite_or_none(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_or_none(v) for v in value]
    if isinstance(value, np.ndarray):
        return [finite_or_none(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json_atomically(path: Path, data: dict) -> None:
    """Write JSON through a temporary file and a rename, so readers never see half a file."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(finite_or_none(data), f, indent=2, allow_nan=False)
            f.write("\n")
        os.replace(tmp, path)
    except OSError:
        with contextlib.suppress(OSError):
            os.unlink(tmp)  # a full disk: the previous file stays whole
        raise


def read_summary(run_dir: Path) -> dict[str, Any]:
    """A run folder's summary.json as written; {} when there is none or it cannot be read
    (a run that never started, or was killed before its first write)."""
    try:
        data = json.loads((Path(run_dir) / SUMMARY).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}
