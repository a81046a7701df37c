"""The error budget of a mission on PX4 SIH: what each suspect costs, per axis, against SIH's
truth, and how much of it is the estimate rather than the control.

``formation budget MISSION`` on a mission with ``vehicle: {simulator: px4}`` flies it as
written and then once per suspect below, that change alone, in real time (PX4 runs at speed
1 only); ``--repeat N`` flies every row N times and the table gives medians. For each row,
over the evaluation window (the last trajectory period):

- **true** errors: the formation error (36) of the worst follower and the leader's (35)
  recomputed from SIH's ground truth (HIL_STATE_QUATERNION, the log's ``true_*`` columns),
  RMS per axis (x east, y north, z up: the station's ENU frame) and the max of the norm;
- **station** errors: the same from PX4's own estimate, as the station flew them: what the
  control leaves;
- **estimate**: the RMS per axis of the estimate's part of the true formation error, the
  follower's EKF error less its neighbours' mean (e_true - e = d_i - mean_j d_j, d = EKF -
  truth): what no station fed that estimate can remove.

Rows (each changes one thing of the mission as written):

- as written;
- type_mask 0 (``setpoint_rate_mask: 0``, the px4 profile sends 3): PX4 then also publishes
  the message's body rates as a rate setpoint (`gcs/autopilots/px4.py`);
- no drag compensation (``drag_compensation: 0``): SIH's linear drag left to the PD;
- hover thrust from MPC_THR_HOVER (``hover_thrust: param``) instead of estimated;
- the hover estimate's time constant at its default 2 s (``estimation.hover_tau_s``);
- no prediction (``estimation.predict: off``): the state not moved to the setpoint's instant;
- attitude lead 0.154 s (``attitude_lead_s``, `gcs/control/lead.py`);
- IMU 400 Hz / gyro 1 kHz (IMU_INTEG_RATE, IMU_GYRO_RATEMAX; 250 Hz in SITL);
- EKF IMU noise raised toward SIH's (EKF2_ACC_NOISE 1.0, EKF2_GYR_NOISE 0.1, the largest
  PX4 accepts; SIH adds per-sample noise of sigma 0.5 / 1.7 / 1.4 m/s^2 and
  0.14 / 0.07 / 0.03 rad/s while its rotors thrust, against EKF2's 0.35 and 0.015);
- height from GPS (EKF2_HGT_REF 1) instead of the barometer;
- motion capture (``vehicle.positioning: mocap``, `gcs/sitl/px4_mocap.py`): SIH's truth fed to
  each EKF, GPS and baro off;
- motion capture with the EKF IMU noise above.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gcs.mission.schema import Mission
from gcs.run.missions import parse_mission

SUSPECTS: dict[str, dict[str, Any]] = {
    "as written": {},
    "type_mask 0": {"setpoint_rate_mask": 0},
    "no drag compensation": {"drag_compensation": 0.0},
    "hover thrust MPC_THR_HOVER": {"hover_thrust": "param"},
    "hover estimate tau 2 s": {"estimation.hover_tau_s": 2.0},
    "no prediction": {"estimation.predict": "off"},
    "attitude lead 0.154 s": {"attitude_lead_s": 0.154},
    "IMU 400 Hz, gyro 1 kHz": {"vehicle.params": {"IMU_INTEG_RATE": 400,
                                                  "IMU_GYRO_RATEMAX": 1000}},
    "EKF IMU noise 1.0 / 0.1": {"vehicle.params": {"EKF2_ACC_NOISE": 1.0,
                                                   "EKF2_GYR_NOISE": 0.1}},
    "height from GPS": {"vehicle.params": {"EKF2_HGT_REF": 1}},
    "motion capture": {"vehicle.positioning": "mocap",
                       "origin.alt": 0.0},  # no GPS or baro: the EKF's height reference is 0 m
    "motion capture + EKF IMU noise 1.0 / 0.1": {
        "vehicle.positioning": "mocap", "origin.alt": 0.0,
        "vehicle.params": {"EKF2_ACC_NOISE": 1.0, "EKF2_GYR_NOISE": 0.1}},
}
"""Row name -> what it changes: dotted mission keys -> value (a mapping is merged into the
mission's own, as ``vehicle.params``)."""

AXES = "xyz"


def suspect(mission: Mission, name: str) -> Mission:
    """``mission`` with the row ``name``'s change alone, without its expect block."""
    data = mission.resolved()
    data.pop("expect", None)
    for key, value in SUSPECTS[name].items():
        node = data
        *path, last = key.split(".")
        for part in path:
            if node.get(part) is None:
                node[part] = {}
            node = node[part]
        if isinstance(value, dict) and isinstance(node.get(last), dict):
            node[last] = {**node[last], **value}
        else:
            node[last] = value
    return parse_mission(data, f"{mission.name} ({name})")


def window_errors(log: dict[str, np.ndarray], mission: Mission, truth: bool = True,
                  since: float | None = None) -> dict[str, dict[int, np.ndarray]]:
    """Per agent (T, 3) errors over the evaluation window (or from mission time ``since``, s,
    to the end), m: ``station`` (the log's e), and with ``truth`` (the log's truth columns)
    ``estimate``, d_j averaged over the neighbours less d_i (d = EKF - truth; the leader:
    -d_i), and ``true`` = station + estimate. The world budget (`gcs.campaign.budget`) takes
    its norms from here too."""
    t = log["t"]
    window = (t >= t[-1] - mission.evaluation_window() + 1e-9 if since is None
              else t >= since)
    graph = mission.graph()

    def drift(a: int) -> np.ndarray:  # d_a = EKF - truth, m (T, 3)
        return log[f"a{a}_position"] - log[f"a{a}_true_position"]

    out: dict[str, dict[int, np.ndarray]] = {"station": {}}
    if truth:
        out["true"], out["estimate"] = {}, {}
    for a in mission.ids:
        e = log[f"a{a}_error"]
        out["station"][a] = e[window]
        if truth:
            part = -drift(a)  # e_true = e + (xi_true - xi)_i - mean_j (xi_true - xi)_j
            if a != graph.leader:
                part = part + np.mean([drift(j) for j in graph.neighbours(a)], axis=0)
            out["true"][a], out["estimate"][a] = (e + part)[window], part[window]
    return out


def axis_figures(log: dict[str, np.ndarray], mission: Mission) -> dict[str, dict[str, float]]:
    """The row's figures, mm: ``true``, ``station`` and ``estimate`` (module docstring), each
    with formation_rms_mm / formation_max_mm / leader_rms_mm / leader_max_mm and per-axis
    RMS (formation_rms_x_mm ...; the formation's is its worst follower's on that axis)."""
    leader = mission.graph().leader
    return {name: _summary(errors, leader)
            for name, errors in window_errors(log, mission).items()}


def _summary(errors: dict[int, np.ndarray], leader: int) -> dict[str, float]:
    """RMS per axis and of the norm, and max of the norm, mm: the worst follower's and the
    leader's."""
    followers = [a for a in errors if a != leader]
    out: dict[str, float] = {}
    for who, agents in (("formation", followers), ("leader", [leader])):
        if not agents:
            continue
        norm = {a: np.linalg.norm(errors[a], axis=1) for a in agents}
        out[f"{who}_rms_mm"] = max(float(np.sqrt(np.mean(norm[a] ** 2))) for a in agents) * 1e3
        out[f"{who}_max_mm"] = max(float(np.max(norm[a])) for a in agents) * 1e3
        for k, axis in enumerate(AXES):
            out[f"{who}_rms_{axis}_mm"] = max(
                float(np.sqrt(np.mean(errors[a][:, k] ** 2))) for a in agents) * 1e3
    return out


def median_figures(runs: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Each figure's median over the runs that flew to their end."""
    flown = [r for r in runs if "true" in r]
    return {kind: {key: float(np.median([r[kind][key] for r in flown]))
                   for key in flown[0][kind]}
            for kind in ("true", "station", "estimate")} if flown else {}


def table(rows: list[dict[str, Any]]) -> str:
    """The budget as a Markdown table, mm: per axis RMS (x / y / z) and the max of the norm,
    true, as the station saw it, and the estimate's part; medians over each row's runs."""
    head = ("| suspect (runs flown) | true formation RMS x / y / z | max | station formation "
            "RMS x / y / z | max | estimate part x / y / z | true leader RMS x / y / z | max "
            "| station leader max |\n"
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    lines = [head]

    def xyz(f: dict[str, float], who: str) -> str:
        return " / ".join(f"{f[f'{who}_rms_{a}_mm']:.0f}" for a in AXES)

    for r in rows:
        figures = median_figures(r["runs"])
        flown = sum("true" in run for run in r["runs"])
        label = f"{r['row']} ({flown}/{len(r['runs'])})"
        if not figures:
            first = r["runs"][0]
            lines.append(f"| {label} | {first['status']}: {first.get('reason', '')} "
                         "| | | | | | | |")
            continue
        tr, st, es = figures["true"], figures["station"], figures["estimate"]
        lines.append(f"| {label} | {xyz(tr, 'formation')} | {tr['formation_max_mm']:.0f} "
                     f"| {xyz(st, 'formation')} | {st['formation_max_mm']:.0f} "
                     f"| {xyz(es, 'formation')} | {xyz(tr, 'leader')} "
                     f"| {tr['leader_max_mm']:.0f} | {st['leader_max_mm']:.0f} |")
    return "\n".join(lines)
