"""Steady wind on a hovering formation (lockstep, vehicle_sim's drag and wind): the paper's PD
law settles d / (m k_p) downwind, as Theorem 1's error system predicts for a constant
disturbance; the integral term (gains.position.ki, an extension of the paper) removes it.

d is the drag at hover in a 3 m/s wind from the airframe's own coefficients
(`gcs.bench.disturbance.drag_per_unit_mass`); the mission is `hover_wind` there."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from gcs.bench.disturbance import drag_per_unit_mass, hover_wind
from gcs.record.log_csv import load_log
from tests.helpers.flight import fly

KI = 0.3  # 1/s^3, with k_p = k_d = 1: s^3 + s^2 + s + 0.3, slowest root -0.39 /s


def steady(tmp_path: Path, name: str, ki: float) -> dict[int, np.ndarray]:
    """Every agent's error (ENU, m) over 20-25 s of a 25 s flight with this ki (PD settles
    by 10 s, the integral with ki = 0.3 by 15 s: `python -m gcs.bench.disturbance`)."""
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(hover_wind(ki, duration=25.0)))
    summary = fly(path, tmp_path / name)
    assert summary["status"] == "finished"
    log = load_log(tmp_path / name)
    late = log["t"] >= 20.0
    return {a: log[f"a{a}_error"][late] for a in (1, 2, 3)}


def test_integral_term_removes_the_steady_wind_error(tmp_path: Path) -> None:
    predicted = drag_per_unit_mass() / 1.0  # d / (m k_p), k_p = 1
    pd = steady(tmp_path, "pd", 0.0)
    pi = steady(tmp_path, "pi", KI)
    for agent in (1, 2, 3):
        e_pd, e_pi = pd[agent], pi[agent]
        pd_mm = 1e3 * np.abs(e_pd).max()
        pi_mm = 1e3 * np.abs(e_pi).max()
        print(f"agent {agent}: PD steady error along the wind {1e3 * e_pd[:, 0].mean():.1f} mm "
              f"(d/(m kp) {1e3 * predicted:.1f} mm), max |e| PD {pd_mm:.1f} mm, "
              f"PI {pi_mm:.2f} mm ({pd_mm / pi_mm:.0f}x)")
        assert e_pd[:, 0].mean() == pytest.approx(predicted, rel=0.2)
        assert pi_mm * 5.0 < pd_mm
