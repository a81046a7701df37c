"""The paper's formation in real time through the simulated radio: a table of four links.

    python -m gcs.bench.radio [--repeat 3] [--duration 100] [--only delay20,...]
                              [--modes stamp,ignore,predict] [--json F] [--missions DIR]

Each run is a whole ``formation run missions/paper_lemniscate.yaml --clock realtime`` (the
mission found as gcs.bench.paths says: ``--missions DIR``, $FORMATION_MISSIONS, the
checkout's) with a
``link:`` block (its own simulator, relay and station processes); the figures are the
medians over ``--repeat`` runs of the per-agent maximum errors over the second period
(50-100 s, the mission's evaluation window), and for the outage the time from the link's
return until the follower stays under 1 cm. The load average of the machine is printed
beside them: the runs are real time, so other work on the machine shows in them.

``--modes`` flies each link with the vehicles' use of the setpoint's stamp and the station's
prediction (`gcs.estimation.prediction`) as named in `MODES`: ``stamp`` (default) vehicle_sim
honours
the stamp and compensates the latency itself; ``ignore`` it flies every setpoint from its
arrival, as PX4 and ArduPilot do, and the station does not predict; ``predict`` the same
vehicles with the station predicting. The runs are interleaved (each repeat flies every link
and mode once), so that a change in the machine's load falls on all of them alike.

Not a test: the numbers depend on the machine and on what else runs on it
(`tests/radio/test_radio_flight.py` holds the bounds).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from gcs.bench.flights import formation_run, write_mission
from gcs.bench.paths import MissionsNotFound, add_missions_option, mission_file
from gcs.record.log_csv import load_log

CONDITIONS: dict[str, tuple[str, dict[str, Any]]] = {
    "delay20": ("20 ms each way", {"delay_ms": 20}),
    "jitter10_loss10": ("20 +/- 10 ms each way, 10 % loss", {"delay_ms": 20, "jitter_ms": 10,
                                                             "loss": 0.1}),
    "loss30": ("30 % loss each way", {"loss": 0.3}),
    "outage2s": ("2 s outage of R2's link at 30 s", {
        "outages": [{"vehicle": 2, "at_s": 30.0, "duration_s": 2.0}]}),
}
MODES: dict[str, tuple[str, dict[str, Any]]] = {
    "stamp": ("stamp honoured", {}),
    "ignore": ("stamp ignored, no prediction", {"setpoint_stamp": "ignore", "predict": "off"}),
    "predict": ("stamp ignored, station predicts", {"setpoint_stamp": "ignore",
                                                    "predict": "on"}),
}
"""Mode -> (label, vehicle.setpoint_stamp and estimation.predict)."""
REJOIN_MM = 10.0
"""The bound the outage's follower must be back under (the mission's formation bound)."""


def mission(paper: Path, link: dict[str, Any], duration: float, mode: str = "stamp"
            ) -> dict[str, Any]:
    """The paper's mission (the file ``paper``) in real time with ``link`` and `MODES`
    ``mode``; expectations that never stop it early (the figures are read from the summary)."""
    data = yaml.safe_load(paper.read_text())
    choice = MODES[mode][1]
    if "setpoint_stamp" in choice:
        data["vehicle"] = {**data.get("vehicle", {}), "setpoint_stamp": choice["setpoint_stamp"]}
    if "predict" in choice:
        data["estimation"] = {**data.get("estimation", {}), "predict": choice["predict"]}
    data["clock"] = {"mode": "realtime"}
    data["duration"] = duration
    data["link"] = {**link, "seed": 0}
    data["expect"] = {"leader": {"max_mm": 1e6}, "formation": {"max_mm": 1e6}}
    if link.get("outages"):
        data["safety"] = {"link_loss": "rejoin"}
    return data


def rejoin_s(run_dir: Path, summary: dict[str, Any]) -> float | None:
    """Station s from a dropped follower's link return until it stays under `REJOIN_MM`."""
    outages = summary.get("timing", {}).get("link_outages") or []
    if not outages or outages[0].get("back_t") is None:
        return None
    o = outages[0]
    log = load_log(run_dir)
    t = log["t"]
    err = 1e3 * np.linalg.norm(log[f"a{o['vehicle']}_error"], axis=1)
    above = t[(t > o["back_t"]) & (err > REJOIN_MM)]
    return float(above.max() - o["back_t"]) if len(above) else 0.0


def one_run(paper: Path, work: Path, name: str, k: int, duration: float, mode: str = "stamp"
            ) -> dict[str, Any]:
    path = write_mission(mission(paper, CONDITIONS[name][1], duration, mode),
                         work / f"{name}_{mode}_{k}.yaml")
    out = work / f"{name}_{mode}_{k}"
    load = os.getloadavg()[0]
    _, summary = formation_run(path, out, "--clock", "realtime")
    agents = summary.get("per_agent", {})
    row: dict[str, Any] = {"status": summary.get("status", "no summary"), "load": load}
    for sysid in ("1", "2", "3"):
        row[f"R{sysid}_max_mm"] = agents.get(sysid, {}).get("max_error_mm", math.nan)
    row["rejoin_s"] = rejoin_s(out, summary) if name == "outage2s" else None
    row["failsafes"] = len(summary.get("failsafes", []))
    row["formation_max_mm"] = max(row["R1_max_mm"], row["R2_max_mm"])
    horizon = summary.get("timing", {}).get("prediction", {}).get("horizon_ms") or {}
    row["horizon_p50_ms"] = horizon.get("p50")
    return row


def median(values: list[Any]) -> float | None:
    numbers = [v for v in values if isinstance(v, (int, float)) and not math.isnan(v)]
    return statistics.median(numbers) if numbers else None


def print_table(report: dict[str, list[dict[str, Any]]]) -> None:
    print("| link (each way) | setpoints | runs | R1 max | R2 max | formation max | leader max "
          "| horizon p50 | rejoin under 1 cm | statuses | load average |")
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | --- |")
    for key, runs in report.items():
        name, mode = key.split("/")
        def mm(key: str, rows: list[dict[str, Any]] = runs) -> str:
            m = median([r[key] for r in rows])
            return "-" if m is None else f"{m:.1f} mm" if m >= 1 else f"{m:.2f} mm"
        rejoin = median([r["rejoin_s"] for r in runs])
        statuses = ", ".join(sorted({r["status"] for r in runs}))
        loads = [r["load"] for r in runs]
        horizon = median([r.get("horizon_p50_ms") for r in runs])
        print(f"| {CONDITIONS[name][0]} | {MODES[mode][0]} | {len(runs)} | {mm('R1_max_mm')} "
              f"| {mm('R2_max_mm')} | {mm('formation_max_mm')} | {mm('R3_max_mm')} "
              f"| {'-' if horizon is None else f'{horizon:.1f} ms'} "
              f"| {'-' if rejoin is None else f'{rejoin:.1f} s'} "
              f"| {statuses} | {min(loads):.1f}-{max(loads):.1f} |")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m gcs.bench.radio", description=__doc__)
    p.add_argument("--repeat", type=int, default=3, help="runs per condition (default 3)")
    p.add_argument("--duration", type=float, default=100.0, help="mission s (default 100)")
    p.add_argument("--only", default="", help=f"comma-separated subset of {list(CONDITIONS)}")
    p.add_argument("--modes", default="stamp",
                   help=f"comma-separated setpoint modes of {list(MODES)} (default stamp)")
    p.add_argument("--json", help="also write the runs as JSON here")
    add_missions_option(p)
    args = p.parse_args(argv)
    names = [n.strip() for n in args.only.split(",") if n.strip()] or list(CONDITIONS)
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    unknown = [n for n in names if n not in CONDITIONS]
    bad = [m for m in modes if m not in MODES]
    problem = (f"--only: unknown {unknown}, expected {list(CONDITIONS)}" if unknown
               else f"--modes: unknown {bad}, expected {list(MODES)}" if bad or not modes
               else f"--repeat: expected >= 1, got {args.repeat}" if args.repeat < 1 else None)
    if problem is None:
        try:
            paper = mission_file("paper_lemniscate.yaml", args.missions)
        except MissionsNotFound as exc:
            problem = str(exc)
    if problem is not None:
        print(f"formation: {problem}", file=sys.stderr)
        return 2
    report: dict[str, list[dict[str, Any]]] = {}
    with tempfile.TemporaryDirectory(prefix="radio_bench_") as tmp:
        for k in range(args.repeat):
            for name in names:
                for mode in modes:
                    row = one_run(paper, Path(tmp), name, k, args.duration, mode)
                    report.setdefault(f"{name}/{mode}", []).append(row)
                    print(f"{name}/{mode} run {k + 1}: {json.dumps(row)}", flush=True)
    print_table(report)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
