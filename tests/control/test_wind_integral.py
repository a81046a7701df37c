"""Steady wind on a hovering formation (lockstep, vehicle_sim's drag and wind): the paper's PD
law settles d / (m k_p) downwind, as Theorem 1's error system predicts for a constant
disturbance; the integral term (gains.position.ki, an extension of the paper) removes it.

The flights are missions/hover_wind_pd.yaml (the PD law) and missions/hover_wind.yaml (the
integral term, k_i = 0.3), shortened to 25 s; d is the drag at hover in their 3 m/s wind
from the airframe's own coefficients (`python -m gcs.bench.disturbance --only wind` flies
the same files for 40 s)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from gcs.record.log_csv import load_log
from tests.helpers.flight import MISSIONS, fly
from vehicle_sim.airframes import AIRFRAMES

KI = 0.3  # 1/s^3, with k_p = k_d = 1: s^3 + s^2 + s + 0.3, slowest root -0.39 /s
WIND = 3.0  # m/s, east: the missions' environment.wind


def drag_per_unit_mass() -> float:
    """d / m at hover in WIND, m/s^2: rotor drag sum(omega_i) k_d w at the hover rotor speed
    plus frame drag c_D w^2 of the paper airframe the missions fly."""
    paper = AIRFRAMES["paper"]
    omega = math.sqrt(paper.weight / 4 / paper.thrust_coefficient)
    return (4 * omega * paper.rotor_drag * WIND + paper.parasitic_drag[0] * WIND**2) / paper.mass


def test_the_pd_mission_is_the_integral_mission_without_its_integral() -> None:
    pd = yaml.safe_load((MISSIONS / "hover_wind_pd.yaml").read_text())
    pi = yaml.safe_load((MISSIONS / "hover_wind.yaml").read_text())
    assert pi["gains"]["position"].pop("ki") == KI
    assert "ki" not in pd["gains"]["position"]
    assert pd["environment"]["wind"] == [WIND, 0.0, 0.0]
    assert pd["vehicle"] == pi["vehicle"] == {"mass": AIRFRAMES["paper"].mass,
                                              "aerodynamics": True}
    for key in ("name", "description", "expect"):
        pd.pop(key), pi.pop(key)
    assert pd == pi


def steady(tmp_path: Path, mission: str) -> dict[int, np.ndarray]:
    """Every agent's error (ENU, m) over 20-25 s of the mission flown for 25 s (PD settles
    by 10 s, the integral with ki = 0.3 by 15 s)."""
    out = tmp_path / Path(mission).stem
    summary = fly(MISSIONS / mission, out, "--duration", "25", "--no-figures")
    assert summary["status"] == "finished"
    log = load_log(out)
    late = log["t"] >= 20.0
    return {a: log[f"a{a}_error"][late] for a in (1, 2, 3)}


def test_integral_term_removes_the_steady_wind_error(tmp_path: Path) -> None:
    predicted = drag_per_unit_mass() / 1.0  # d / (m k_p), k_p = 1
    pd = steady(tmp_path, "hover_wind_pd.yaml")
    pi = steady(tmp_path, "hover_wind.yaml")
    for agent in (1, 2, 3):
        e_pd, e_pi = pd[agent], pi[agent]
        pd_mm = 1e3 * np.abs(e_pd).max()
        pi_mm = 1e3 * np.abs(e_pi).max()
        print(f"agent {agent}: PD steady error along the wind {1e3 * e_pd[:, 0].mean():.1f} mm "
              f"(d/(m kp) {1e3 * predicted:.1f} mm), max |e| PD {pd_mm:.1f} mm, "
              f"PI {pi_mm:.2f} mm ({pd_mm / pi_mm:.0f}x)")
        assert e_pd[:, 0].mean() == pytest.approx(predicted, rel=0.2)
        assert pi_mm * 5.0 < pd_mm
