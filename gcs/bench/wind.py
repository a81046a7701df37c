"""The hover-in-wind table of ``python -m gcs.bench.disturbance --only wind``: three vehicles
holding the paper's triangle at 1.5 m in a steady wind with rotor and frame drag (lockstep),
flown under the paper's PD law (missions/hover_wind_pd.yaml) and with the integral term
(missions/hover_wind.yaml at each ki): every agent's steady error along the wind (ENU x, mm,
mean over 30-40 s) beside the PD law's prediction d / (m k_p), with d the drag at hover from
the airframe's coefficients.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from gcs.bench.flights import DROP, formation_run, varied, write_mission
from gcs.bench.paths import mission_file
from gcs.constants import PAPER_MASS, G

__all__ = ["KIS", "MISSIONS", "drag_per_unit_mass", "figure_wind", "print_wind",
           "wind_mission", "wind_rows"]

PD_MISSION, INTEGRAL_MISSION = "hover_wind_pd.yaml", "hover_wind.yaml"
MISSIONS = (PD_MISSION, INTEGRAL_MISSION)
KIS = (0.0, 0.1, 0.3)
"""Integral gains flown, 1/s^3 (0: the paper's PD law; hover_wind.yaml's own is 0.3)."""
SETTLED_S = 30.0
"""Mission s from which the error is taken as settled (the PD law settles by 10 s, the
integral term at ki = 0.3 by 15 s)."""

# The paper airframe's rotor and frame coefficients as the simulator's airframe table has them
# (vehicle_sim.airframes "paper"): the station does not import the simulator, so they are
# repeated here, and tests/bench/test_bench.py holds them to the table.
THRUST_COEFFICIENT = 5.57e-6
"""k_eta, N per (rad/s)^2: one rotor's thrust k_eta omega^2."""
ROTOR_DRAG = 1.19e-4
"""k_d, N per (rad/s) per (m/s): in-plane rotor drag, -omega k_d v_air per rotor."""
FRAME_DRAG = 0.5e-2
"""c_D along body x and y, N per (m/s)^2: frame drag -|v_air| c_D v_air."""


def wind_mission(ki: float, missions: str | Path | None) -> dict[str, Any]:
    """The flight with integral gain ``ki``: hover_wind_pd.yaml for 0 (as it is: its bounds
    are the PD law's), else hover_wind.yaml with ``ki`` and without its expect block (its
    bounds are those of its own ki)."""
    if ki == 0.0:
        return varied(mission_file(PD_MISSION, missions), {})
    return varied(mission_file(INTEGRAL_MISSION, missions),
                  {"name": f"hover_wind_ki{ki:g}", "gains.position.ki": ki, "expect": DROP})


def wind_speed(mission: dict[str, Any]) -> float:
    """The mission's steady horizontal wind, m/s (environment.wind, ENU)."""
    east, north = mission.get("environment", {}).get("wind", (0.0, 0.0, 0.0))[:2]
    return math.hypot(float(east), float(north))


def drag_per_unit_mass(mission: dict[str, Any]) -> float:
    """d / m at hover in the mission's steady wind w, m/s^2: rotor drag sum(omega_i) k_d w at
    the hover rotor speed plus frame drag c_D w^2, for the mission's mass, with the
    coefficients its vehicle.aerodynamics block gives, else the paper airframe's (above)."""
    vehicle = mission.get("vehicle", {})
    if vehicle.get("airframe", "paper") != "paper":
        raise ValueError(f"{mission.get('name')}: the drag prediction knows the paper airframe "
                         f"only, not {vehicle['airframe']!r}")
    aero = vehicle.get("aerodynamics")
    given = aero if isinstance(aero, dict) else {}
    k_d = ROTOR_DRAG if given.get("rotor_drag") is None else float(given["rotor_drag"])
    c_d = FRAME_DRAG if given.get("parasitic_drag") is None else float(given["parasitic_drag"][0])
    mass = float(vehicle.get("mass") or PAPER_MASS)
    omega = math.sqrt(mass * G / 4 / THRUST_COEFFICIENT)  # each rotor's, at hover
    w = wind_speed(mission)
    return (4 * omega * k_d * w + c_d * w**2) / mass


def position_kp(mission: dict[str, Any]) -> float:
    """k_p of the position law along x, 1/s^2 (a number or [x, y, z]; 1 by default)."""
    kp = mission.get("gains", {}).get("position", {}).get("kp", 1.0)
    return float(kp[0] if isinstance(kp, list) else kp)


def wind_rows(work: Path, missions: str | Path | None, kis: tuple[float, ...] = KIS
              ) -> tuple[list[dict[str, Any]], dict[float, Any], dict[str, float]]:
    """Per ki and agent: the steady error along the wind (mean from SETTLED_S) and the
    largest |e| component there, mm; the logs for the figure; and the PD mission's wind
    (m/s), k_p, predicted error (mm) and duration (s)."""
    from gcs.record.log_csv import load_log

    pd = wind_mission(0.0, missions)
    setting = {"wind": wind_speed(pd), "kp": position_kp(pd),
               "predicted_mm": 1e3 * drag_per_unit_mass(pd) / position_kp(pd),
               "duration": float(pd["duration"])}
    rows, logs = [], {}
    for ki in kis:
        out = work / f"wind_ki{ki:g}"
        formation_run(write_mission(wind_mission(ki, missions), work / f"wind_ki{ki:g}.yaml"),
                      out)
        log = load_log(out)
        logs[ki] = log
        late = log["t"] >= SETTLED_S
        for agent in (1, 2, 3):
            e = log[f"a{agent}_error"][late]
            rows.append({"ki": ki, "agent": agent, "along_mm": 1e3 * float(e[:, 0].mean()),
                         "max_mm": 1e3 * float(np.abs(e).max()),
                         "predicted_mm": setting["predicted_mm"] if ki == 0.0 else 0.0})
    return rows, logs, setting


def print_wind(rows: list[dict[str, Any]], setting: dict[str, float]) -> None:
    print(f"hover in a {setting['wind']:g} m/s steady wind with drag, k_p = k_d = "
          f"{setting['kp']:g}, errors over {SETTLED_S:g}-{setting['duration']:g} s")
    print("| ki | agent | steady error along the wind | predicted d/(m k_p) | max abs(e) |")
    print("| ---: | ---: | ---: | ---: | ---: |")
    for r in rows:
        pred = f"{r['predicted_mm']:.1f} mm" if r["ki"] == 0.0 else "0"
        print(f"| {r['ki']:g} | {r['agent']} | {r['along_mm']:.2f} mm | {pred} | "
              f"{r['max_mm']:.2f} mm |")


def figure_wind(logs: dict[float, Any], setting: dict[str, float], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 3.5))
    predicted = setting["predicted_mm"]
    for ki, log in logs.items():
        label = "PD (the paper's law)" if ki == 0.0 else f"PD + integral, k_i = {ki:g}"
        ax.plot(log["t"], 1e3 * log["a3_error"][:, 0], label=f"leader, {label}")
    ax.axhline(predicted, color="grey", ls="--", lw=0.8, label="d / (m k_p)")
    ax.set_ylim(-0.5 * predicted, 2.0 * predicted)
    ax.set_xlabel("t, s")
    ax.set_ylabel("error along the wind, mm")
    ax.set_title(f"hover in a {setting['wind']:g} m/s wind (drag), k_p = k_d = "
                 f"{setting['kp']:g}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
