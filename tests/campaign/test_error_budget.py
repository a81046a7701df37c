"""`formation budget`: the paper mission in each effect of the simulated world, with bounds
from the physics (lockstep: the figures are the same on every run)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from tests.helpers.flight import MISSIONS, formation
from vehicle_sim.airframes import AIRFRAMES

PAPER = AIRFRAMES["paper"]
MISSION = str(MISSIONS / "paper_lemniscate.yaml")


def _budget(tmp_path: Path, *extra: str) -> dict[str, dict]:
    proc = formation("budget", MISSION, "--out", str(tmp_path / "budget"), *extra,
                     timeout=3600)
    assert proc.returncode == 0, proc.stderr
    print(proc.stdout)
    data = json.loads((tmp_path / "budget" / "budget.json").read_text())
    return {r["row"]: r for r in data["rows"]}


def test_budget_command_prints_the_table_and_draws_the_figure(tmp_path: Path) -> None:
    rows = _budget(tmp_path, "--only", "ideal")
    ideal = rows["ideal"]["reported"]
    # the paper's figures (README): 4.56 mm formation, 0.54 mm leader max
    assert ideal["formation_max_mm"] == pytest.approx(4.56, abs=0.01)
    assert ideal["leader_max_mm"] == pytest.approx(0.54, abs=0.01)
    assert (tmp_path / "budget" / "budget.png").stat().st_size > 10_000


@pytest.mark.slow
def test_error_budget_of_the_paper_mission(tmp_path: Path) -> None:
    rows = _budget(tmp_path)
    f = {name: r.get("reported") for name, r in rows.items()}
    # ideal: the paper's claims (leader under 1 mm, formation under 1 cm)
    assert f["ideal"]["leader_max_mm"] < 1.0 and f["ideal"]["formation_max_mm"] < 10.0
    # drag in still air: the leader lags by about c |m'| / k_p, c = sum(omega_hover) k_d / m
    # and |m'| the lemniscate's mean speed (0.45 m/s)
    c = 4 * math.sqrt(PAPER.weight / 4 / PAPER.thrust_coefficient) * PAPER.rotor_drag / PAPER.mass
    lag_mm = 1e3 * c * 0.45
    assert 0.5 * lag_mm < f["drag"]["leader_rms_mm"] < 2.0 * lag_mm
    # a steady 3 m/s wind: the steady error d / (m k_p) dominates (1.57 m)
    steady_mm = 1e3 * (c * PAPER.mass * 3.0 + PAPER.parasitic_drag[0] * 9.0) / PAPER.mass
    assert f["wind 3 m/s + drag"]["leader_rms_mm"] == pytest.approx(steady_mm, rel=0.25)
    # rotor lag: 5 ms (the airframe's) changes nothing measurable, 50 ms under a millimetre
    assert f["motor lag (airframe)"]["formation_max_mm"] == pytest.approx(
        f["ideal"]["formation_max_mm"], abs=0.1)
    assert f["motor lag 50 ms"]["formation_max_mm"] < f["ideal"]["formation_max_mm"] + 1.0
    # EKF-like reports: the truth is off by at least the 5 cm position error, and the paper's
    # centimetre is lost; what the station sees and what is true agree within a few sigma
    true = rows["sensors (EKF-like)"]["true"]
    assert true["leader_rms_mm"] > 50.0 and true["formation_max_mm"] > 10.0
    assert abs(true["leader_rms_mm"] - f["sensors (EKF-like)"]["leader_rms_mm"]) < 3 * 80.0
    # light turbulence on top of the wind: more than the steady wind alone, and it flies
    assert f["Dryden light + wind + drag"]["leader_max_mm"] > f["wind 3 m/s + drag"][
        "leader_max_mm"]
    # moderate turbulence blows the 0.42 kg quad into the ground with the paper's gains; the
    # budget says so instead of figures
    for name in ("Dryden moderate + wind + drag", "all (moderate turbulence)"):
        assert rows[name]["status"] != "finished" and "reported" not in rows[name]
    assert rows["all (light turbulence)"]["status"] == "finished"
