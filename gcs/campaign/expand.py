"""A campaign's runs: the base mission with each run's values set, validated by the mission
loader, before anything flies.

Run k flies grid point k mod G (row-major over the grid's paths in file order) and draws its
random fields, in file order, from ``numpy.random.default_rng([seed, k])``: the same campaign
file always gives the same runs, whatever the order they fly in or the machine. A run whose
mission the loader refuses at one of the varied fields (gains k_p <= 0 or an unstable closed
loop, a start below the ground) is planned as ``refused`` with the loader's line and never
flown; a refusal elsewhere (an unknown field, a broken base mission) is a CampaignError.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gcs.campaign.paths import PathError, get_path, same_or_nested, with_values
from gcs.campaign.spec import Campaign, CampaignError, Distribution
from gcs.mission.loading import MissionError, read_yaml
from gcs.mission.schema import Mission
from gcs.run.missions import parse_mission

__all__ = ["RunPlan", "base_mission", "describe", "expand"]


@dataclass(frozen=True)
class RunPlan:
    """One run of a campaign: its values, its full mission and how the loader judged it."""

    index: int
    values: dict[str, Any]
    """Varied mission path -> this run's value (grid first, then random, file order)."""
    mission: dict
    """The mission as plain data (the base file's with ``set`` and ``values`` applied)."""
    key: str
    """Digest of the mission and flight duration: a recorded run with this key is this run."""
    refused: str | None
    """The loader's one-line reason when it refuses the mission; None when it flies."""
    stable: bool | None
    """The closed-loop verdict of formation check (45): True when the loader accepted the
    mission, False when it refused its gains, None when it refused something else."""


def _plain(value: Any) -> Any:
    """numpy scalars as Python numbers (the mission schema is strict about types)."""
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    return value


def _draw(dist: Distribution, rng: np.random.Generator, base: Any, path: str) -> Any:
    if dist.uniform is not None:
        value: Any = float(rng.uniform(*dist.uniform))
    elif dist.normal is not None:
        value = float(rng.normal(*dist.normal))
    elif dist.integers is not None:
        value = int(rng.integers(dist.integers[0], dist.integers[1], endpoint=True))
    elif dist.choice is not None:
        value = _plain(dist.choice[int(rng.integers(len(dist.choice)))])
    else:  # seed: a 32-bit integer of the run's own stream
        value = int(rng.integers(0, 2**32))
    if not dist.relative:
        return value
    if not isinstance(base, int | float) or isinstance(base, bool):
        raise CampaignError(f"random.{path}: relative: needs a number in the base mission, got "
                            f"{base!r}")
    return _plain(base + value)


def _key(mission: dict, duration: float | None) -> str:
    text = json.dumps({"mission": _str_keys(mission), "duration": duration}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _str_keys(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _str_keys(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_str_keys(v) for v in value]
    return value


def _split(message: str, source: str) -> tuple[str, str]:
    """A loader line ``<source>: <location>: <what>`` as (location, what)."""
    rest = message.removeprefix(f"{source}: ")
    location, _, what = rest.partition(": ")
    return location, what


def _related(location: str, path: str) -> bool:
    try:
        return same_or_nested(location, path)
    except PathError:
        return False


def base_mission(campaign: Campaign, mission_path: Path, source: str) -> dict:
    """The base mission with the campaign's ``set`` applied, checked by the loader."""
    try:
        base = read_yaml(mission_path)
        parse_mission(base, str(mission_path))
    except MissionError as exc:
        raise CampaignError(f"{source}: mission: {exc}") from None
    try:
        fixed = with_values(base, campaign.set)
        parse_mission(fixed, "set")
    except PathError as exc:
        raise CampaignError(f"{source}: set.{exc}") from None
    except MissionError as exc:
        location, what = _split(str(exc), "set")
        raise CampaignError(f"{source}: set: the mission refuses it: {location}: {what}") from None
    return fixed


def _resolved(data: dict) -> dict:
    """The mission with every default filled in, for relative draws."""
    return Mission.model_validate(data).resolved()


def expand(campaign: Campaign, mission_path: Path, source: str,
           duration: float | None = None) -> list[RunPlan]:
    """Every run of the campaign, validated; CampaignError (one line naming ``source``, the
    campaign file) for a campaign that cannot be run. ``duration`` overrides the campaign's
    flight duration."""
    fixed = base_mission(campaign, mission_path, source)
    resolved = _resolved(fixed)
    duration = duration if duration is not None else campaign.duration
    points = list(itertools.product(*campaign.grid.values()))
    paths = list(campaign.grid)
    plans = []
    for k in range(campaign.run_count):
        values = {p: _plain(v) for p, v in zip(paths, points[k % len(points)], strict=True)}
        rng = np.random.default_rng([campaign.seed, k])
        for path, dist in campaign.random.items():
            base = None
            if dist.relative:
                try:
                    base = get_path(resolved, path)
                except PathError as exc:
                    raise CampaignError(f"{source}: random.{exc}") from None
            values[path] = _draw(dist, rng, base, path)
        plans.append(_plan(campaign, fixed, k, values, source, duration))
    return plans


def _plan(campaign: Campaign, fixed: dict, k: int, values: dict[str, Any], source: str,
          duration: float | None) -> RunPlan:
    try:
        data = with_values(fixed, values)
    except PathError as exc:
        block = "grid" if str(exc).split(":")[0] in campaign.grid else "random"
        raise CampaignError(f"{source}: {block}.{exc}") from None
    where = f"run {k}"
    refused: str | None = None
    stable: bool | None = True
    try:
        parse_mission(data, where)
    except MissionError as exc:
        location, what = _split(str(exc), where)
        varied = [p for p in values if _related(location, p)]
        if what.startswith("unknown key") or not varied:
            block = "grid" if varied and varied[0] in campaign.grid else "random"
            field = f"{block}.{varied[0]}" if varied else "mission"
            raise CampaignError(f"{source}: {field}: the mission refuses run {k} "
                                f"({describe(values)}): {location}: {what}") from None
        refused = f"{location}: {what}"
        stable = False if location.split(".")[0] == "gains" else None
    return RunPlan(k, values, data, _key(data, duration), refused, stable)


def describe(values: dict[str, Any]) -> str:
    return ", ".join(f"{p}={_short(v)}" for p, v in values.items()) or "no varied fields"


def _short(value: Any) -> str:
    if isinstance(value, float) and math.isfinite(value):
        return f"{value:.6g}"
    return repr(value)

