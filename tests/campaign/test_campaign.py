"""Campaign files without flying: paths, the schema's one-line errors, the expansion (grid,
seeded draws), and the closed-loop verdict of every grid point against formation check."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml

from gcs import cli
from gcs.campaign.expand import expand
from gcs.campaign.paths import PathError, get_path, parse_path, set_path, with_values
from gcs.campaign.spec import load_campaign
from gcs.campaign.stability import margin, stable
from gcs.mission.loading import load_mission, parse_mission
from tests.helpers.cli import _one_line_error
from tests.helpers.flight import MISSIONS, ROOT, formation
from vehicle_sim.turbulence import KNOT, Dryden

CAMPAIGNS = ROOT / "campaigns"


@dataclass
class Ran:
    """What a `formation` command did, run in this process (the same main() as the
    console script; a traceback would be an exception here)."""

    returncode: int
    stdout: str
    stderr: str


def run(capsys: pytest.CaptureFixture[str], *args: str) -> Ran:
    capsys.readouterr()
    code = cli.main(list(args))
    out, err = capsys.readouterr()
    return Ran(code, out, err)


def _campaign(tmp_path: Path, **fields: object) -> Path:
    data = {"name": "t", "mission": str(MISSIONS / "paper_lemniscate.yaml"), **fields}
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_paths_parse_get_and_set() -> None:
    assert parse_path("vehicles[1].start.x") == ["vehicles", 1, "start", "x"]
    assert parse_path("gains.per_agent.2.position.kp") == ["gains", "per_agent", "2",
                                                           "position", "kp"]
    data = yaml.safe_load((MISSIONS / "paper_lemniscate.yaml").read_text())
    assert get_path(data, "vehicles[1].start.x") == 4.0
    assert get_path(data, "formation.offsets.1")[1] == pytest.approx(0.98994949366117)
    changed = with_values(data, {"vehicles[1].start.x": 4.5, "formation.offsets.2": [0, -1, 0],
                                 "gains.per_agent.2.position.kp": 3.0, "link.loss": 0.1})
    assert data["vehicles"][1]["start"]["x"] == 4.0  # a copy: the base is left alone
    mission = parse_mission(changed)
    assert mission.vehicles[1].start.x == 4.5
    assert mission.formation.offsets is not None and mission.formation.offsets[2] == (0, -1, 0)
    assert mission.gains_for(2)[0].kp.tolist() == [3.0, 3.0, 3.0]
    assert mission.gains_for(1)[0].kp.tolist() == [1.0, 1.0, 1.0]
    assert mission.link.loss == 0.1
    for bad in ("", "a..b", "vehicles[x]", "a.b c"):
        with pytest.raises(PathError):
            parse_path(bad)
    with pytest.raises(PathError, match="no item"):
        set_path(data, "vehicles[7].start.x", 1.0)


@pytest.mark.parametrize(("fields", "fragments"), [
    ({"grid": {"gains.position.kpp": [1.0]}}, ["grid.gains.position.kpp", "unknown key",
                                               "did you mean 'kp'"]),
    ({"grid": {"gains.position.kp": [1.0, 2.0]}, "runs": 3}, ["runs", "multiple", "2"]),
    ({"random": {"link.loss": {"uniform": [0.2, 0.1]}}}, ["random.link.loss", "low < high"]),
    ({"random": {"link.loss": {"uniform": [0, 1], "normal": [0, 1]}}},
     ["random.link.loss", "exactly one"]),
    ({"random": {"link.loss": {"gauss": [0, 1]}}}, ["random.link.loss.gauss", "unknown key"]),
    ({"grid": {"vehicles[1]..x": [1.0]}}, ["grid", "not a mission field path"]),
    ({"grid": {"vehicles[9].start.x": [1.0]}}, ["grid.vehicles[9].start.x", "no item [9]"]),
    ({"set": {"rate_hz": "fast"}}, ["set", "rate_hz", "number"]),
    ({"sweep": {}}, ["sweep", "unknown key"]),
    ({"mission": "nowhere.yaml"}, ["mission", "nowhere.yaml"]),
    ({"grid": {"link.loss": [0.1]}, "random": {"link.loss": {"uniform": [0, 1]}}},
     ["link.loss is also in grid"]),
])
def test_a_bad_campaign_is_one_line_and_exit_2(tmp_path: Path, fields: dict,
                                               fragments: list[str],
                                               capsys: pytest.CaptureFixture[str]) -> None:
    path = _campaign(tmp_path, **fields)
    for command in (["campaign", "--check", str(path)],
                    ["campaign", str(path), "--out", str(tmp_path / "out")]):
        _one_line_error(run(capsys, *command), str(path), *fragments)
    assert not (tmp_path / "out").exists()


def test_a_key_that_is_not_a_string_is_an_unknown_key(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "c.yaml"
    path.write_text(f"name: t\nmission: {MISSIONS / 'paper_lemniscate.yaml'}\n3: 4\n")
    _one_line_error(run(capsys, "campaign", "--check", str(path)), str(path),
                    ": 3: unknown key (expected one of: name, ")


def test_bad_files_and_folders_are_one_line(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    # the console command itself, once: one line on stderr, exit 2, no traceback
    _one_line_error(formation("campaign", "--check", str(tmp_path / "none.yaml")), "none.yaml",
                    "no such campaign file")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    _one_line_error(run(capsys, "campaign", "--check", str(bad)), "bad.yaml", "invalid YAML")
    _one_line_error(run(capsys, "campaign", "report", str(tmp_path)), str(tmp_path),
                    "not a campaign folder")
    path = _campaign(tmp_path)
    _one_line_error(run(capsys, "campaign", str(path), "--workers", "0"), "--workers")
    _one_line_error(run(capsys, "campaign", str(path), "--duration", "-1"), "--duration")
    _one_line_error(run(capsys, "campaign", str(path), "--out", str(tmp_path / "o"),
                        "--scheduler", "no-port"), "--scheduler no-port", "port")


def test_schema_is_json_for_editors(capsys: pytest.CaptureFixture[str]) -> None:
    proc = run(capsys, "campaign", "--schema")
    assert proc.returncode == 0, proc.stderr
    schema = json.loads(proc.stdout)
    assert {"mission", "grid", "random", "collect", "runs", "seed"} <= set(schema["properties"])


def test_grid_cycles_and_draws_are_seeded(tmp_path: Path) -> None:
    path = _campaign(tmp_path, runs=300, seed=4,
                     grid={"gains.position.kp": [1.0, 2.0], "gains.position.kd": [1.0, 2.0, 3.0]},
                     random={"vehicles[0].start.x": {"normal": [0.0, 0.05], "relative": True},
                             "link.loss": {"uniform": [0.0, 0.1]},
                             "link.seed": {"seed": True},
                             "mapping": {"choice": ["paper", "exact"]}})
    campaign, mission = load_campaign(path)
    plans = expand(campaign, mission, str(path))
    again = expand(*load_campaign(path), str(path))
    assert [p.values for p in plans] == [p.values for p in again]
    assert len({p.key for p in plans}) == 300
    grid = [(p.values["gains.position.kp"], p.values["gains.position.kd"]) for p in plans]
    assert grid[:6] == [(1.0, 1.0), (1.0, 2.0), (1.0, 3.0), (2.0, 1.0), (2.0, 2.0), (2.0, 3.0)]
    assert grid[6:12] == grid[:6]
    seeds = [p.values["link.seed"] for p in plans]
    assert len(set(seeds)) == 300 and all(0 <= s < 2**32 for s in seeds)
    x = np.array([p.values["vehicles[0].start.x"] for p in plans])
    assert abs(x.mean() - 2.0) < 0.05 * 4 / np.sqrt(300)  # around the mission's 2.0 m
    assert 0.04 < x.std() < 0.06
    loss = np.array([p.values["link.loss"] for p in plans])
    assert loss.min() >= 0.0 and loss.max() < 0.1
    assert {p.values["mapping"] for p in plans} == {"paper", "exact"}
    # each run's mission is the loader's: flying it is flying these values
    m = parse_mission(plans[7].mission)
    assert m.vehicles[0].start.x == plans[7].values["vehicles[0].start.x"]
    assert m.link.seed == seeds[7]
    # another campaign seed, other draws; the same seed and run index, the same draws
    other = expand(*load_campaign(_campaign(tmp_path, runs=300, seed=5, random={
        "link.seed": {"seed": True}})), "other")
    assert [p.values["link.seed"] for p in other] != seeds


def test_every_grid_point_has_formation_checks_verdict(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The shipped 200-run gain sweep: each grid point's plan says stable exactly when
    `formation check` of that mission exits 0, and the eigenvalue margin the heat map draws
    agrees."""
    path = CAMPAIGNS / "paper_gains.yaml"
    campaign, mission_path = load_campaign(path)
    plans = expand(campaign, mission_path, str(path))
    graph = load_mission(mission_path).graph()
    seen = set()
    for plan in plans:
        point = (plan.values["gains.position.kp"], plan.values["gains.position.kd"])
        if point in seen:
            continue
        seen.add(point)
        file = tmp_path / f"point{len(seen)}.yaml"
        file.write_text(yaml.safe_dump(plan.mission))
        check = run(capsys, "check", str(file))
        assert check.returncode in (0, 2), check.stderr
        assert plan.stable is (check.returncode == 0), (point, check.stderr)
        assert stable(plan.mission, graph) is plan.stable
        assert (margin(plan.mission, graph) < 0) is plan.stable
        if not plan.stable:
            assert plan.refused is not None and plan.refused.startswith("gains")
    assert len(seen) == 25
    assert sum(p.stable for p in plans) == 8 * 16


def test_monte_carlo_files_expand(capsys: pytest.CaptureFixture[str]) -> None:
    proc = run(capsys, "campaign", "--check", str(CAMPAIGNS / "monte_carlo_link.yaml"))
    assert proc.returncode == 0, proc.stderr
    assert "100 missions valid, 0 refused" in proc.stdout
    wind = run(capsys, "campaign", "--check", str(CAMPAIGNS / "monte_carlo_wind.yaml"))
    assert wind.returncode == 0, wind.stderr
    assert "100 missions valid, 0 refused" in wind.stdout
    campaign, mission = load_campaign(CAMPAIGNS / "monte_carlo_wind.yaml")
    plans = expand(campaign, mission, "wind")
    seeds = {p.values["environment.seed"] for p in plans}
    assert len(seeds) == 100  # a distinct seed of the turbulence and sensor errors per run
    winds = {tuple(parse_mission(p.mission).environment.wind) for p in plans[:5]}
    assert len(winds) == 5 and all(abs(w[0]) <= 2 and abs(w[1]) <= 2 and w[2] == 0
                                   for w in winds)
    assert all(parse_mission(p.mission).gains.position.ki == (0.3, 0.3, 0.3) for p in plans[:3])
    # the variants draw the same world run by run: only k_i, or the turbulence's sigma, differs
    pd_plans = expand(*load_campaign(CAMPAIGNS / "monte_carlo_wind_pd.yaml"), "wind_pd")
    assert [p.values for p in pd_plans] == [p.values for p in plans]
    assert all(parse_mission(p.mission).gains.position.ki == (0.0, 0.0, 0.0) for p in pd_plans[:3])
    matched = expand(*load_campaign(CAMPAIGNS / "monte_carlo_wind_matched.yaml"), "matched")
    assert [p.values for p in matched] == [p.values for p in plans]
    light = Dryden.low_altitude("light", 1.5)
    field = parse_mission(matched[0].mission).environment.turbulence
    assert field is not None and field.sigma is not None and field.length is not None
    # MIL-F-8785C at 10 ft with W20 = 2 sqrt(2) m/s, the strongest wind the draws can give
    w20 = 2.0 * math.sqrt(2.0)
    assert field.sigma == pytest.approx(
        (w20 / 10 / 0.18523**0.4, w20 / 10 / 0.18523**0.4, w20 / 10), abs=1e-3)
    assert field.sigma[0] == pytest.approx(light.sigma[0] * w20 / (15 * KNOT), abs=1e-3)
    assert field.length == pytest.approx(light.length, abs=1e-3)


def test_progress_counts_done_failed_refused_and_left() -> None:
    import io

    from gcs.campaign.progress import CampaignProgress, eta_text

    stream = io.StringIO()
    bar = CampaignProgress(10, stream=stream)
    bar.skip([{"run": 0, "status": "finished"}, {"run": 1, "status": "refused"}])
    assert "2 runs already recorded" in stream.getvalue()
    assert bar.eta() is None  # no run flown in this invocation yet: no rate
    for run, status in enumerate(["out_of_tolerance", "timeout", "finished", "error"], 2):
        bar({"run": run, "status": status})
    assert (bar.done, bar.out_of_tolerance, bar.failed, bar.refused, bar.left) == (3, 1, 2, 1, 4)
    line = stream.getvalue().splitlines()[-1]
    assert line.startswith("run 5: error") and "done 3 (1 out of tolerance)" in line
    assert "failed 2" in line and "refused 1" in line and "left 4" in line
    eta = bar.eta()
    assert eta is not None and eta >= 0
    assert eta_text(3725) == "1h02m05s" and eta_text(65.4) == "1m05s" and eta_text(None) == "--"
