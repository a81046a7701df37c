"""The mission's expect block: its schema, its streaming check (against brute force on the
same numbers), and what `formation run` makes of it (real CLI, real flights)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.record.expectations import Expect, ExpectationMonitor, verdict, violation_line
from gcs.record.log_csv import load_log
from tests.helpers.cli import _one_line_error
from tests.helpers.flight import MISSIONS, formation, with_changes


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 7), steps=st.integers(1, 60))
def test_streaming_check_equals_brute_force(seed: int, n: int, steps: int) -> None:
    rng = np.random.default_rng(seed)
    t = np.arange(steps) * 0.02
    e = rng.uniform(0.0, 0.05, (steps, n))
    e[rng.uniform(size=(steps, n)) < 0.05] = np.nan  # a lost sample now and then
    pos = rng.uniform(-2.0, 2.0, (steps, n, 3))
    pos[..., 2] = rng.uniform(0.0, 1.0, (steps, n))
    start_z = rng.uniform(0.0, 0.3, n)
    from_s = float(t[steps // 2])
    expect = Expect.model_validate({"from_s": from_s, "leader": {"max_mm": 1.0, "rms_mm": 1.0},
                                    "formation": {"max_mm": 30.0, "rms_mm": 20.0},
                                    "min_separation_m": 0.5, "airborne_above_m": 0.2})
    agents = list(range(10, 10 + n))
    monitor = ExpectationMonitor(expect, agents, agents[1], list(start_z), from_s)
    for k in range(steps):
        monitor.update(float(t[k]), e[k], pos[k])
    got = {r["expectation"]: r for r in monitor.results()}

    span = t >= from_s
    leader = np.zeros(n, bool)
    leader[1] = True
    for role, mask, max_mm, rms_mm in (("leader", leader, 1.0, 1.0),
                                       ("formation", ~leader, 30.0, 20.0)):
        block = e[span][:, mask]
        if np.isnan(block).all(axis=0).any():
            assert got[f"{role}.max_mm"]["measured"] is None
            assert got[f"{role}.max_mm"]["pass"] is False
            continue
        worst = 1e3 * np.nanmax(block)
        assert got[f"{role}.max_mm"]["measured"] == pytest.approx(worst, rel=1e-12)
        row, col = np.unravel_index(np.nanargmax(block), block.shape)
        assert got[f"{role}.max_mm"]["agent"] == np.array(agents)[mask][col]
        assert got[f"{role}.max_mm"]["t_s"] == t[span][row]
        assert got[f"{role}.max_mm"]["pass"] == (worst <= max_mm)
        rms = 1e3 * np.sqrt(np.nanmean(block**2, axis=0))
        assert got[f"{role}.rms_mm"]["measured"] == pytest.approx(rms.max(), rel=1e-12)
        assert got[f"{role}.rms_mm"]["pass"] == (rms.max() <= rms_mm)

    best = math.inf
    for k in range(steps):
        up = pos[k, :, 2] - start_z > 0.2
        for i in range(n):
            for j in range(i + 1, n):
                if up[i] and up[j]:
                    best = min(best, float(np.linalg.norm(pos[k, i] - pos[k, j])))
    sep = got["min_separation_m"]
    if math.isinf(best):
        assert sep["measured"] is None and sep["pass"] is True
    else:
        assert sep["measured"] == pytest.approx(best, rel=1e-12)
        assert sep["pass"] == (best >= 0.5)


def test_violation_lines_name_agent_time_and_value() -> None:
    line = violation_line({"expectation": "formation.max_mm", "bound": 10.0, "measured": 23.41,
                           "agent": 2, "t_s": 61.2, "span_s": [50.0, 100.0], "pass": False})
    assert line == "agent 2 error 23.4 mm at t=61.20 s > formation max 10 mm"
    line = violation_line({"expectation": "min_separation_m", "bound": 0.5, "measured": 0.4123,
                           "agents": "4 and 5", "t_s": 12.3, "pass": False})
    assert line == "agents 4 and 5 0.412 m apart at t=12.30 s < min separation 0.5 m"
    assert verdict([{"pass": True}, {"pass": None}]) is None


@pytest.mark.parametrize(
    ("expect", "where"),
    [
        ({"leader": {"maximum": 1.0}}, "expect.leader.maximum"),
        ({"formation": {"max_mm": -1.0}}, "expect.formation.max_mm"),
        ({"min_separation_m": "far"}, "expect.min_separation_m"),
        ({"from_s": 100.0}, "expect.from_s"),
        ({"margin": 2}, "expect.margin"),
    ],
)
def test_a_bad_expect_block_is_one_line_and_exit_2(
    tmp_path: Path, expect: dict, where: str
) -> None:
    mission = with_changes(tmp_path, "paper_lemniscate.yaml", expect=expect)
    out = tmp_path / "run"
    _one_line_error(formation("check", str(mission)), str(mission), where)
    _one_line_error(formation("run", str(mission), "--out", str(out)), where)
    assert not out.exists()


def test_schema_documents_the_expect_block() -> None:
    schema = json.loads(formation("schema").stdout)
    block = schema["$defs"]["Expect"]
    assert block["additionalProperties"] is False
    assert {"from_s", "leader", "formation", "min_separation_m"} <= set(block["properties"])
    assert schema["$defs"]["ErrorBound"]["additionalProperties"] is False


def test_too_tight_an_expectation_ends_out_of_tolerance_with_exit_1(tmp_path: Path) -> None:
    """The followers converge from a few centimetres in about 10 s: 1 mm from t = 5 s is more
    than the law can do. The violation named is the worst follower sample, from the log."""
    mission = with_changes(tmp_path, "paper_lemniscate.yaml", duration=12.0,
                           expect={"from_s": 5.0, "leader": {"max_mm": 500.0},
                                   "formation": {"max_mm": 1.0}, "min_separation_m": 0.5})
    out = tmp_path / "run"
    proc = formation("run", str(mission), "--out", str(out), "--quiet", "--no-figures")
    assert proc.returncode == 1, proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    match = re.fullmatch(r"out_of_tolerance: agent (\d+) error ([\d.]+) mm at t=([\d.]+) s > "
                         r"formation max 1 mm; record in .*", last)
    assert match, last
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "out_of_tolerance"
    results = {r["expectation"]: r for r in summary["expectations"]}
    assert results["formation.max_mm"]["pass"] is False
    assert results["leader.max_mm"]["pass"] is True
    assert results["min_separation_m"]["pass"] is True

    log = load_log(out)
    late = log["t"] >= 5.0 - 1e-9
    norms = {i: np.linalg.norm(log[f"a{i}_error"][late], axis=1) for i in (1, 2)}
    worst = max(norms, key=lambda i: norms[i].max())
    k = int(np.argmax(norms[worst]))
    assert int(match[1]) == worst
    assert results["formation.max_mm"]["measured"] == pytest.approx(1e3 * norms[worst][k],
                                                                    rel=1e-6)
    assert float(match[3]) == pytest.approx(log["t"][late][k], abs=0.006)
    assert not list(out.glob("*.png"))  # --no-figures


def test_expectations_that_hold_end_finished_with_exit_0(tmp_path: Path) -> None:
    mission = with_changes(tmp_path, "paper_lemniscate.yaml", duration=14.0,
                           expect={"from_s": 12.0, "leader": {"max_mm": 20.0},
                                   "formation": {"max_mm": 20.0, "rms_mm": 20.0},
                                   "min_separation_m": 1.0})
    out = tmp_path / "run"
    proc = formation("run", str(mission), "--out", str(out), "--quiet", "--no-figures")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith("finished: mission flown as planned")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "finished"
    assert [r["pass"] for r in summary["expectations"]] == [True] * 4
    assert all(r["measured"] is not None for r in summary["expectations"])


def test_a_shortened_flight_says_its_error_bounds_were_not_judged(tmp_path: Path) -> None:
    """The paper's bounds hold over 50-100 s; a 4 s flight cannot show them (nor fail them)."""
    out = tmp_path / "run"
    proc = formation("run", str(MISSIONS / "paper_lemniscate.yaml"), "--out", str(out),
                     "--quiet", "--no-figures", "--duration", "4")
    assert proc.returncode == 0, proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert "flown as planned" not in last and "not judged" in last, last
    results = json.loads((out / "summary.json").read_text())["expectations"]
    assert {r["expectation"]: r["pass"] for r in results} == {
        "leader.max_mm": None, "formation.max_mm": None, "min_separation_m": True}



def test_every_shipped_mission_carries_expectations() -> None:
    for path in sorted(MISSIONS.glob("*.yaml")):
        data = yaml.safe_load(path.read_text())
        assert "expect" in data, path.name
        expect = Expect.model_validate(data["expect"])
        assert expect.formation.max_mm is not None and expect.leader.max_mm is not None, path
