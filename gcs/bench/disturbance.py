"""``python -m gcs.bench.disturbance``: the station under noisy telemetry and steady wind, as
tables (and figures with ``--figures DIR``).

- ``filter``: the telemetry low-pass (gcs/estimation/telemetry_filter.py) fed sines at the station's
  period: the measured attenuation beside the discrete transfer function and the continuous
  1 / (1 + j f / f_c); no flight.
- ``wind``: the hover-in-wind mission (3 vehicles, 3 m/s steady wind, rotor and frame drag,
  lockstep) flown with the paper's PD law and with the integral term: every agent's steady
  error beside the PD law's prediction d / (m k_p) (d from the airframe's drag at hover).
- ``noise``: the paper's mission with a noisy accelerometer (``vehicle.sensors.accel_noise``),
  the telemetry filter off and on: errors and the feed-forward body rates' spread.

Lockstep flights: the figures do not depend on the machine's load.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from gcs.estimation.telemetry_filter import LowPass

ROOT = Path(__file__).resolve().parents[2]
PERIOD = 0.02  # the station's period at 50 Hz, s


def filter_rows(cutoff_hz: float = 5.0) -> list[dict[str, float]]:
    """Attenuation of the low-pass at ``cutoff_hz`` for sines of 0.5-20 Hz at PERIOD."""
    rows = []
    for f in (0.5, 1.0, 2.0, 5.0, 10.0, 20.0):
        lp = LowPass(cutoff_hz)
        n = round(40.0 / (f * PERIOD))
        t = np.arange(n) * PERIOD
        y = np.array([float(lp.update(np.array([math.sin(2 * math.pi * f * s)]), PERIOD)[0])
                      for s in t])
        tail = t >= t[-1] - 20.0 / f  # after the transient: fit y = A sin + B cos
        w = 2.0 * math.pi * f * t[tail]
        (sa, ca), *_ = np.linalg.lstsq(np.column_stack([np.sin(w), np.cos(w)]), y[tail],
                                       rcond=None)
        measured = math.hypot(sa, ca)
        rows.append({"f_hz": f, "measured": measured,
                     "transfer_function": abs(lp.response(f, PERIOD)),
                     "continuous": 1.0 / math.sqrt(1.0 + (f / cutoff_hz) ** 2)})
    return rows


def formation_run(mission: dict[str, Any], out: Path) -> dict[str, Any]:
    """One lockstep ``formation run`` of ``mission``; its summary.json."""
    path = out.parent / f"{out.name}.yaml"
    path.write_text(yaml.safe_dump(mission))
    proc = subprocess.run([sys.executable, "-m", "gcs.cli", "run", str(path), "--out", str(out),
                           "--quiet", "--no-figures"], capture_output=True, text=True,
                          cwd=ROOT, timeout=1800)
    if proc.returncode != 0:
        raise RuntimeError(f"{path}: formation run failed: {proc.stderr.strip()}")
    return json.loads((out / "summary.json").read_text())


WIND = 3.0
"""m/s, toward +x (east)."""


def hover_wind(ki: float, duration: float = 40.0) -> dict[str, Any]:
    """missions/hover_wind.yaml (tests/test_wind_integral.py's and test_world.py's) with the
    integral gain ``ki`` (0: the paper's PD law) and ``duration``, without its expect block
    (its bounds are the integral's): 3 vehicles holding the paper's triangle at 1.5 m, rotor
    and frame drag, a steady WIND m/s; measured neighbour accelerations, so that every agent,
    not only the leader, stands d / (m k_p) downwind under PD."""
    data = yaml.safe_load((ROOT / "missions" / "hover_wind.yaml").read_text())
    data["name"] = f"hover_wind_ki{ki:g}"
    data["gains"]["position"]["ki"] = ki
    data["duration"] = duration
    data.pop("expect", None)
    assert data["environment"]["wind"] == [WIND, 0.0, 0.0], data["environment"]
    return data


def drag_per_unit_mass() -> float:
    """d / m at hover in the wind, m/s^2: rotor drag sum(omega_i) k_d w plus frame drag
    c_D w^2 of the paper's airframe (vehicle_sim.body)."""
    from vehicle_sim.body import VehicleParams

    p = VehicleParams()
    omega = math.sqrt(p.mass * 9.81 / 4 / p.thrust_coefficient)
    return (4 * omega * p.rotor_drag * WIND + p.parasitic_drag[0] * WIND**2) / p.mass


def wind_rows(work: Path, kis: tuple[float, ...] = (0.0, 0.1, 0.3)
              ) -> tuple[list[dict[str, Any]], dict[float, Any]]:
    """Per ki and agent: the steady error along the wind (mean over 30-40 s) and the largest
    |e| there, mm; and the logs for the figure."""
    from gcs.record.log_csv import load_log

    rows, logs = [], {}
    predicted = drag_per_unit_mass() / 1.0  # k_p = 1
    for ki in kis:
        out = work / f"wind_ki{ki:g}"
        formation_run(hover_wind(ki), out)
        log = load_log(out)
        logs[ki] = log
        late = log["t"] >= 30.0
        for agent in (1, 2, 3):
            e = log[f"a{agent}_error"][late]
            rows.append({"ki": ki, "agent": agent, "along_mm": 1e3 * float(e[:, 0].mean()),
                         "max_mm": 1e3 * float(np.abs(e).max()),
                         "predicted_mm": 1e3 * predicted if ki == 0.0 else 0.0})
    return rows, logs


def print_wind(rows: list[dict[str, Any]]) -> None:
    print(f"hover in a {WIND:g} m/s steady wind with drag, k_p = k_d = 1, errors over 30-40 s")
    print("| ki | agent | steady error along the wind | predicted d/(m k_p) | max abs(e) |")
    print("| ---: | ---: | ---: | ---: | ---: |")
    for r in rows:
        pred = f"{r['predicted_mm']:.1f} mm" if r["ki"] == 0.0 else "0"
        print(f"| {r['ki']:g} | {r['agent']} | {r['along_mm']:.2f} mm | {pred} | "
              f"{r['max_mm']:.2f} mm |")


def figure_wind(logs: dict[float, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 3.5))
    predicted = 1e3 * drag_per_unit_mass()
    for ki, log in logs.items():
        label = "PD (the paper's law)" if ki == 0.0 else f"PD + integral, k_i = {ki:g}"
        ax.plot(log["t"], 1e3 * log["a3_error"][:, 0], label=f"leader, {label}")
    ax.axhline(predicted, color="grey", ls="--", lw=0.8, label="d / (m k_p)")
    ax.set_ylim(-0.5 * predicted, 2.0 * predicted)
    ax.set_xlabel("t, s")
    ax.set_ylabel("error along the wind, mm")
    ax.set_title(f"hover in a {WIND:g} m/s wind (drag), k_p = k_d = 1")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


NOISE = (0.0, 0.1, 0.3)
"""Accelerometer noise densities flown, m/s^2/sqrt(Hz): none, 0.5 and 1.5 m/s^2 rms at the
50 Hz telemetry (vibration level; a good IMU's density is 0.004, 0.02 m/s^2 rms)."""


def noisy_paper(accel_noise: float, filter_hz: float | None, duration: float) -> dict[str, Any]:
    """The paper's mission with a noisy accelerometer and the telemetry filter at filter_hz."""
    data = yaml.safe_load((ROOT / "missions" / "paper_lemniscate.yaml").read_text())
    data.pop("expect", None)
    data["name"] = f"paper_noise{accel_noise:g}_filter{filter_hz}"
    data["duration"] = duration
    data["estimation"] = {"filter_hz": filter_hz}
    if accel_noise:
        data["vehicle"]["sensors"] = {"accel_noise": accel_noise}
    return data


def rate_noise(run_dir: Path) -> float:
    """rms of the step-to-step change of the roll and pitch feed-forward rates of every
    SET_ATTITUDE_TARGET in the run's tlog, rad/s: the part of the rate setpoint noise makes
    (the trajectory's own rates change by far less in 20 ms)."""
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(run_dir / "telemetry.tlog"))
    rates: dict[int, list[tuple[float, float]]] = {}
    while (msg := log.recv_match(type="SET_ATTITUDE_TARGET")) is not None:
        if msg.thrust > 0.0:
            rates.setdefault(msg.target_system, []).append(
                (msg.body_roll_rate, msg.body_pitch_rate))
    steps = np.concatenate([np.diff(np.array(r), axis=0) for r in rates.values()])
    return float(np.sqrt(np.mean(steps**2)))


def noise_rows(work: Path, duration: float = 60.0) -> list[dict[str, Any]]:
    rows = []
    for noise in NOISE:
        for filter_hz in (None, 5.0):
            out = work / f"noise{noise:g}_filter{filter_hz}"
            summary = formation_run(noisy_paper(noise, filter_hz, duration), out)
            agents = summary["per_agent"]
            rows.append({
                "accel_noise": noise, "filter_hz": filter_hz,
                "formation_rms_mm": max(agents[k]["rms_error_mm"] for k in ("1", "2")),
                "formation_max_mm": max(agents[k]["max_error_mm"] for k in ("1", "2")),
                "leader_max_mm": agents["3"]["max_error_mm"],
                "rate_step_rms": rate_noise(out)})
    return rows


def print_noise(rows: list[dict[str, Any]], duration: float = 60.0) -> None:
    print(f"paper mission, {duration:g} s, errors over 10-{duration:g} s; accelerometer white "
          "noise (density; rms at 50 Hz)")
    print("| accel noise | filter | formation RMS | formation max | leader max | "
          "rate setpoint step rms |")
    print("| --- | --- | ---: | ---: | ---: | ---: |")
    for r in rows:
        noise = f"{r['accel_noise']:g} m/s^2/rtHz ({5 * r['accel_noise']:g} m/s^2)"
        filt = "off" if r["filter_hz"] is None else f"{r['filter_hz']:g} Hz"
        print(f"| {noise} | {filt} | {r['formation_rms_mm']:.2f} mm | "
              f"{r['formation_max_mm']:.2f} mm | {r['leader_max_mm']:.2f} mm | "
              f"{r['rate_step_rms']:.4f} rad/s |")


def print_filter(rows: list[dict[str, float]], cutoff_hz: float) -> None:
    print(f"telemetry low-pass, cut-off {cutoff_hz:g} Hz, sampled at {1 / PERIOD:g} Hz")
    print("| f, Hz | measured gain | transfer function | continuous 1/sqrt(1+(f/fc)^2) |")
    print("| ---: | ---: | ---: | ---: |")
    for r in rows:
        print(f"| {r['f_hz']:g} | {r['measured']:.4f} | {r['transfer_function']:.4f} | "
              f"{r['continuous']:.4f} |")


def figure_filter(rows: list[dict[str, float]], cutoff_hz: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = np.geomspace(0.1, 0.5 / PERIOD, 200)
    lp = LowPass(cutoff_hz)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.loglog(f, [abs(lp.response(x, PERIOD)) for x in f], label="H(z), T = 20 ms")
    ax.loglog(f, 1.0 / np.sqrt(1.0 + (f / cutoff_hz) ** 2), "--", label="1 / (1 + j f/f_c)")
    ax.loglog([r["f_hz"] for r in rows], [r["measured"] for r in rows], "o",
              label="measured (sines)")
    ax.axvline(cutoff_hz, color="grey", lw=0.5)
    ax.set_xlabel("frequency, Hz")
    ax.set_ylabel("gain")
    ax.set_title(f"telemetry low-pass, f_c = {cutoff_hz:g} Hz")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m gcs.bench.disturbance", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--only", choices=("filter", "wind", "noise"), action="append",
                   help="run only these parts (repeatable); default all")
    p.add_argument("--figures", type=Path, help="write the figures into this folder")
    p.add_argument("--work", type=Path, help="keep the run folders here (default: temporary)")
    args = p.parse_args(argv)
    parts = args.only or ["filter", "wind", "noise"]
    if args.figures is not None:
        args.figures.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        work = args.work or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        if "filter" in parts:
            rows = filter_rows()
            print_filter(rows, 5.0)
            if args.figures is not None:
                figure_filter(rows, 5.0, args.figures / "telemetry_filter.png")
        if "wind" in parts:
            wrows, logs = wind_rows(work)
            print_wind(wrows)
            if args.figures is not None:
                figure_wind(logs, args.figures / "wind_integral.png")
        if "noise" in parts:
            print_noise(noise_rows(work))
    return 0


if __name__ == "__main__":
    sys.exit(main())
