"""``python -m gcs.bench.disturbance``: the station under noisy telemetry and steady wind, as
tables (and figures with ``--figures DIR``).

    python -m gcs.bench.disturbance [--only filter|wind|noise] [--figures DIR] [--work DIR]
                                    [--missions DIR]

- ``filter``: the telemetry low-pass (gcs/estimation/telemetry_filter.py) fed sines at the
  station's period: the measured attenuation beside the discrete transfer function and the
  continuous 1 / (1 + j f / f_c); no flight. Here.
- ``wind``: missions/hover_wind_pd.yaml and hover_wind.yaml (3 vehicles, 3 m/s steady wind,
  rotor and frame drag, lockstep) flown with the paper's PD law and with the integral term:
  every agent's steady error beside the PD law's prediction d / (m k_p) (gcs.bench.wind).
- ``noise``: missions/paper_noisy_imu.yaml, the paper's mission with a noisy accelerometer
  (``vehicle.sensors.accel_noise``), the telemetry filter off and on: errors and the
  feed-forward body rates' spread (gcs.bench.noise).

The mission files are found as gcs.bench.paths says (``--missions DIR``, $FORMATION_MISSIONS,
the checkout's). Lockstep flights: the figures do not depend on the machine's load.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

from gcs.bench import noise, wind
from gcs.bench.paths import MissionsNotFound, add_missions_option, require
from gcs.estimation.telemetry_filter import LowPass

PERIOD = 0.02  # the station's period at 50 Hz, s
CUTOFF_HZ = 5.0  # the cut-off measured for a noisy accelerometer (gcs.mission.estimation)
PARTS = ("filter", "wind", "noise")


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
    p.add_argument("--only", choices=PARTS, action="append",
                   help="run only these parts (repeatable); default all")
    p.add_argument("--figures", type=Path, help="write the figures into this folder")
    p.add_argument("--work", type=Path, help="keep the run folders here (default: temporary)")
    add_missions_option(p)
    args = p.parse_args(argv)
    parts = args.only or list(PARTS)
    needed = (wind.MISSIONS if "wind" in parts else ()) + \
        ((noise.MISSION,) if "noise" in parts else ())
    try:
        require(needed, args.missions)
    except MissionsNotFound as exc:
        print(f"formation: {exc}", file=sys.stderr)
        return 2
    if args.figures is not None:
        args.figures.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        work = args.work or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        if "filter" in parts:
            rows = filter_rows(CUTOFF_HZ)
            print_filter(rows, CUTOFF_HZ)
            if args.figures is not None:
                figure_filter(rows, CUTOFF_HZ, args.figures / "telemetry_filter.png")
        if "wind" in parts:
            wrows, logs, setting = wind.wind_rows(work, args.missions)
            wind.print_wind(wrows, setting)
            if args.figures is not None:
                wind.figure_wind(logs, setting, args.figures / "wind_integral.png")
        if "noise" in parts:
            nrows, duration = noise.noise_rows(work, args.missions)
            noise.print_noise(nrows, duration)
    return 0


if __name__ == "__main__":
    sys.exit(main())
