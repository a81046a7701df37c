"""Campaign files: the YAML schema (pydantic v2) of a campaign and its one-line errors.

A campaign flies one base mission many times with some of its fields varied::

    name: paper_gains
    mission: ../missions/paper_lemniscate.yaml   # relative to this file
    runs: 200                                    # default: one per grid point
    seed: 7                                      # of every random draw
    set: {expect.from_s: 15.0}                   # fixed changes to the base mission
    grid:                                        # every combination (row-major)
      gains.position.kp: [0.25, 0.5, 1.0, 2.0, 4.0]
      gains.position.kd: [0.25, 0.5, 1.0, 2.0, 4.0]
    random:                                      # drawn per run from (seed, run index)
      vehicles[0].start.x: {normal: [0.0, 0.05], relative: true}
      link.seed: {seed: true}
    collect: {climb_5cm_s: per_agent.1.convergence_time_5cm_s}   # column: summary.json path

With a grid of G points, ``runs`` must be a multiple of G and run k flies grid point k mod G.
A distribution is one of ``uniform: [low, high]``, ``normal: [mean, std]``,
``integers: [low, high]`` (both included), ``choice: [a, b, ...]`` or ``seed: true`` (a
distinct 32-bit integer per run, for any field that seeds a random stream); ``relative:
true`` adds the draw to the base mission's value. Errors are one line,
``<file>: <field.path>: <what was expected>`` (:class:`CampaignError`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field, ValidationError, field_validator, model_validator

from gcs.campaign.paths import PathError, parse_path
from gcs.mission.loading import MissionError, read_yaml
from gcs.strict import Strict

__all__ = ["Campaign", "CampaignError", "Distribution", "campaign_json_schema", "load_campaign"]


class CampaignError(Exception):
    """A campaign that cannot be run; str() is one line: ``<file>: <where>: <what>``."""




Pair = Annotated[tuple[float, float], Field(strict=False)]


class Distribution(Strict):
    """How one field is drawn for each run; exactly one kind."""

    uniform: Pair | None = Field(None, description="[low, high]: uniform on [low, high).")
    normal: Pair | None = Field(None, description="[mean, std]: normal, std >= 0.")
    integers: tuple[int, int] | None = Field(
        None, description="[low, high]: an integer, both ends included.")
    choice: list[Any] | None = Field(
        None, min_length=1, description="One of these values, equally likely.")
    seed: Literal[True] | None = Field(
        None, description="true: a distinct 32-bit integer per run (a seed for the field).")
    relative: bool = Field(
        False, description="Add the draw to the base mission's value (numbers only).")

    @model_validator(mode="after")
    def _one_kind(self) -> Distribution:
        kinds = [k for k in ("uniform", "normal", "integers", "choice", "seed")
                 if getattr(self, k) is not None]
        if len(kinds) != 1:
            raise ValueError("expected exactly one of uniform, normal, integers, choice, seed; "
                             f"got {kinds or 'none'}")
        if self.uniform is not None and not self.uniform[0] < self.uniform[1]:
            raise ValueError(f"uniform: expected [low, high] with low < high, got "
                             f"{list(self.uniform)}")
        if self.normal is not None and not self.normal[1] >= 0:
            raise ValueError(f"normal: expected [mean, std] with std >= 0, got "
                             f"{list(self.normal)}")
        if self.integers is not None and not self.integers[0] <= self.integers[1]:
            raise ValueError(f"integers: expected [low, high] with low <= high, got "
                             f"{list(self.integers)}")
        if self.relative and (self.choice is not None or self.seed is not None):
            raise ValueError("relative: only for uniform, normal and integers draws")
        return self

    @property
    def kind(self) -> str:
        return next(k for k in ("uniform", "normal", "integers", "choice", "seed")
                    if getattr(self, k) is not None)


class Report(Strict):
    """What the report draws."""

    metric: str = Field(
        "formation_max_mm",
        description="Table column of the error the plots and the heat map show. Default "
        "formation_max_mm (the followers' largest error over the evaluation span).")


class Campaign(Strict):
    """One base mission flown many times with fields varied on a grid or drawn at random."""

    name: str = Field(min_length=1, description="Short name.")
    description: str = Field("", description="Free text.")
    mission: str = Field(min_length=1,
                         description="The base mission file, relative to the campaign file.")
    runs: Annotated[int, Field(strict=True, ge=1)] | None = Field(
        None, description="Number of runs; with a grid a multiple of its size. Default: one "
        "per grid point (1 without a grid).")
    seed: Annotated[int, Field(strict=True, ge=0)] = Field(
        0, description="Seed of the random draws: run k draws from (seed, k).")
    duration: Annotated[float, Field(gt=0)] | None = Field(
        None, description="Fly each run this long, s, like formation run --duration (the "
        "mission's expectations keep their span). Default: the mission's.")
    timeout_s: Annotated[float, Field(gt=0)] | None = Field(
        None, description="Wall time, s, after which a run is stopped and recorded as "
        "timed out. Default 300 s + 3 x the flight duration (a first start compiles the "
        "simulator; a shared machine slows every run).")
    set: dict[str, Any] = Field(default_factory=dict,
                                description="Mission path -> value, for every run.")
    grid: dict[str, Annotated[list[Any], Field(min_length=1)]] = Field(
        default_factory=dict, description="Mission path -> list of values; every combination.")
    random: dict[str, Distribution] = Field(
        default_factory=dict, description="Mission path -> distribution, drawn per run.")
    collect: dict[str, str] = Field(
        default_factory=dict, description="Column name -> path into each run's summary.json "
        "(dots; per_agent.1.rms_error_mm), beside the standard columns.")
    report: Report = Field(default_factory=Report, description="What the report draws.")

    @field_validator("set", "grid", "random")
    @classmethod
    def _paths(cls, value: dict) -> dict:
        for path in value:
            try:
                parse_path(path)
            except PathError as exc:
                raise ValueError(str(exc)) from None
        return value

    @model_validator(mode="after")
    def _consistent(self) -> Campaign:
        seen: dict[str, str] = {}
        for block in ("set", "grid", "random"):
            for path in getattr(self, block):
                if path in seen:
                    raise ValueError(f"{block}: {path} is also in {seen[path]} (vary a field once)")
                seen[path] = block
        size = self.grid_size
        if self.runs is not None and self.runs % size:
            raise ValueError(f"runs: expected a multiple of the grid's {size} points, got "
                             f"{self.runs}")
        return self

    @property
    def grid_size(self) -> int:
        size = 1
        for values in self.grid.values():
            size *= len(values)
        return size

    @property
    def run_count(self) -> int:
        return self.runs if self.runs is not None else self.grid_size

    @property
    def varied(self) -> list[str]:
        """The varied mission paths, grid first, in file order (the table's columns)."""
        return [*self.grid, *self.random]


def _location(loc: tuple[int | str, ...]) -> str:
    return ".".join(str(p) for p in loc if p != "[key]") or "campaign"


def _describe(error: Any) -> str:
    kind, msg, got = error["type"], error["msg"], error.get("input")
    tail = f", got {got!r}" if isinstance(got, int | float | str | bool) else ""
    if kind == "missing":
        return "required"
    if kind in ("extra_forbidden", "invalid_key"):  # invalid_key: a key not a string, 3:
        loc = error["loc"][:-1]
        model: type[BaseModel] = Campaign
        if loc and loc[0] == "random":
            model = Distribution
        elif loc and loc[0] == "report":
            model = Report
        return f"unknown key (expected one of: {', '.join(model.model_fields)})"
    if kind == "value_error":
        return str(msg).removeprefix("Value error, ")
    return str(msg).replace("Input should be", "must be", 1) + tail


def _format(source: str, exc: ValidationError) -> str:
    errors = exc.errors()
    first = errors[0]
    more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    return f"{source}: {_location(tuple(first['loc']))}: {_describe(first)}{more}"


def load_campaign(path: str | Path) -> tuple[Campaign, Path]:
    """(campaign, base mission path) from a campaign file; CampaignError (one line)."""
    path = Path(path)
    try:
        data = read_yaml(path, "campaign")
    except MissionError as exc:
        raise CampaignError(str(exc)) from None
    if not isinstance(data, dict):
        raise CampaignError(f"{path}: campaign: must be a mapping of keys (name: ..., mission: "
                            f"..., grid: ...), got {type(data).__name__}")
    try:
        campaign = Campaign.model_validate(data)
    except ValidationError as exc:
        raise CampaignError(_format(str(path), exc)) from None
    mission = (path.parent / campaign.mission).resolve()
    if not mission.is_file():
        raise CampaignError(f"{path}: mission: no such mission file {campaign.mission} "
                            f"(looked for {mission})")
    return campaign, mission


def campaign_json_schema() -> dict:
    """JSON schema of campaign files (for editors)."""
    schema = Campaign.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "Formation flight campaign"
    return schema
