"""A benchmark's flights: a mission file with some fields changed, flown by one whole
``formation run --quiet --no-figures`` subprocess (its own simulator process), timed in wall
seconds, with its summary.json.

Fields are named as a campaign names them (``gains.position.ki``, ``vehicle.sensors``;
gcs.campaign.paths); a value of `DROP` removes the field (``expect``: bounds a variant does not
share). The subprocess runs with this interpreter in the current directory, so it flies the
same ``gcs`` as the benchmark.
"""

from __future__ import annotations

import os
import subprocess
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from gcs.campaign.paths import get_path, parse_path, with_values
from gcs.record.summary import read_summary
from gcs.run.command import formation_command

__all__ = ["DROP", "formation_run", "varied", "write_mission"]

DROP = object()
"""A field value meaning: leave the field out of the variant."""


def varied(mission: Path, values: dict[str, Any]) -> dict[str, Any]:
    """The mission file's data with every path of ``values`` set (or dropped, `DROP`)."""
    data = yaml.safe_load(mission.read_text())
    out = with_values(data, {k: v for k, v in values.items() if v is not DROP})
    for path in (k for k, v in values.items() if v is DROP):
        *parent, last = parse_path(path)
        node = get_path(out, ".".join(map(str, parent))) if parent else out
        node.pop(last, None)
    return out


def write_mission(data: dict[str, Any], path: Path) -> Path:
    """``data`` as a mission file at ``path``."""
    path.write_text(yaml.safe_dump(data))
    return path


def formation_run(mission: Path, out: Path, *extra: str, timeout: float = 3600.0,
                  env: Mapping[str, str] | None = None) -> tuple[float, dict[str, Any]]:
    """Wall seconds of one whole ``formation run MISSION --out OUT --quiet --no-figures`` (and
    ``extra``; ``env``: variables set for it) and its summary ({} if it wrote none). Exit 0 and
    1 (out of tolerance) are flights; any other exit raises RuntimeError with the last line it
    printed."""
    cmd = formation_command("run", str(mission), "--out", str(out), "--quiet", "--no-figures",
                            *extra)
    t0 = time.monotonic()
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                          env=None if env is None else {**os.environ, **env})
    wall = time.monotonic() - t0
    summary = read_summary(out)
    if done.returncode not in (0, 1):
        tail = done.stderr.strip().splitlines()[-1:] or ["no output"]
        raise RuntimeError(f"formation run {mission.name}: exit {done.returncode}: {tail[0]}")
    return wall, summary
