"""The error budget of a mission: what each effect of the simulated world costs the formation.

``formation budget MISSION`` (or ``python -m gcs.campaign.budget MISSION``) flies the mission in
lockstep once per row below, with that effect alone (then all together), and prints the
formation error (followers, (36)) and the leader's tracking error (35), RMS and max over the
evaluation window (the last trajectory period), as the station saw them and, where the
vehicles report an estimator's output, as they truly were (the truth columns). It writes
``budget.json`` (after every row: an interrupted budget keeps what it flew) and ``budget.png``
into ``--out``. A mission flown on PX4 SIH (``vehicle: {simulator: px4}``) has other rows,
in real time: the suspects of `gcs.campaign.px4_budget`, per axis and against SIH's truth;
``--repeat N`` flies each N times (a lockstep row is the same every time).

Rows (the mission's own world settings are replaced by each row's):

- ideal: the mission as written (the paper's rigid bodies in still air);
- drag: rotor and frame drag (the airframe's coefficients) in still air;
- wind: a steady 3 m/s wind from the west (toward +x, east) with drag;
- turbulence: Dryden light and moderate (MIL-F-8785C at 1.5 m) carried by that wind, with
  drag;
- motor lag: rotor-speed lag (the airframe's time constant) and saturation; and 50 ms;
- sensors: EKF-like reports (``EKF_SENSORS``), then its navigation and its IMU parts alone;
- all: drag, wind, turbulence (light, then moderate), the airframe's motors and the sensors
  together.

A row whose flight does not end as planned (a vehicle blown into the ground, a failsafe)
shows how it ended instead of figures: the budget says so rather than averaging a crash.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gcs.campaign.budget_rows import ROWS, add_arguments
from gcs.campaign.px4_budget import (
    SUSPECTS,
    axis_figures,
    median_figures,
    suspect,
    window_errors,
)
from gcs.campaign.px4_budget import table as px4_table
from gcs.errors import EXIT_CODES_HELP, EXIT_USAGE, missing_extra
from gcs.mission.loading import MissionError
from gcs.mission.schema import Mission
from gcs.record.log_csv import load_log
from gcs.run.missions import load_mission, parse_mission


def variant(mission: Mission, world: dict[str, Any], airframe: str | None = None) -> Mission:
    """``mission`` in lockstep, without its expect block, in ``world`` (a row of ROWS); with
    ``airframe``, on that preset (with its own mass)."""
    data = mission.resolved()
    data.pop("expect", None)
    data["clock"] = {"mode": "lockstep", "speed": 1.0}
    vehicle = data["vehicle"]
    if airframe is not None:
        vehicle["airframe"] = airframe
        vehicle["mass"] = vehicle["inertia"] = vehicle["max_thrust"] = None
    for key in ("aerodynamics", "motors", "sensors"):
        vehicle[key] = world.get(key, False if key != "sensors" else None)
    env = data["environment"]
    env["wind"] = world.get("wind", [0.0, 0.0, 0.0])
    env["turbulence"] = world.get("turbulence")
    return parse_mission(data, f"{mission.name} ({', '.join(world) or 'ideal'})")


def _window_errors(log: dict[str, np.ndarray], mission: Mission, truth: bool
                   ) -> dict[int, np.ndarray]:
    """Per agent |e| over the evaluation window, m; with ``truth`` from the truth columns:
    e_true = e + (xi_true - xi)_i - (xi_true - xi)_j (j the neighbours, averaged)
    (`gcs.campaign.px4_budget.window_errors`)."""
    errors = window_errors(log, mission, truth)["true" if truth else "station"]
    return {a: np.linalg.norm(e, axis=1) for a, e in errors.items()}


def _figures(errors: dict[int, np.ndarray], leader: int) -> dict[str, float]:
    """Formation (worst follower) and leader RMS and max, mm."""
    rms = {a: float(np.sqrt(np.mean(e**2))) * 1e3 for a, e in errors.items()}
    peak = {a: float(np.max(e)) * 1e3 for a, e in errors.items()}
    followers = [a for a in errors if a != leader]
    return {"formation_rms_mm": max(rms[a] for a in followers) if followers else float("nan"),
            "formation_max_mm": max(peak[a] for a in followers) if followers else float("nan"),
            "leader_rms_mm": rms[leader], "leader_max_mm": peak[leader]}


def fly_row(mission: Mission, name: str, out: Path, airframe: str | None = None
            ) -> dict[str, Any]:
    """Fly one row; its figures (reported and, with sensors, true)."""
    from gcs.run.fly import fly

    flown = variant(mission, ROWS[name], airframe)
    run_dir = out / name.replace(" ", "_").replace("/", "_").replace("+", "and")
    result = fly(flown, run_dir)
    row: dict[str, Any] = {"row": name, "run": str(run_dir), "status": result.status}
    if result.exit_code != 0:
        row["reason"] = result.reason
        row["t_end_s"] = result.summary.get("t_end_s")
        return row
    log = load_log(run_dir)
    row["reported"] = _figures(_window_errors(log, flown, False), flown.leader)
    if flown.vehicle.sensors is not None:
        row["true"] = _figures(_window_errors(log, flown, True), flown.leader)
    return row


def table(rows: Sequence[dict[str, Any]]) -> str:
    """The budget as a Markdown table, mm."""
    head = ("| world | formation RMS | formation max | leader RMS | leader max | true formation "
            "RMS / max | true leader RMS / max |\n"
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    lines = [head]
    for r in rows:
        if "reported" not in r:
            lines.append(f"| {r['row']} | {r['status']} at t = {r.get('t_end_s') or 0:.1f} s: "
                         f"{r.get('reason', '')} | | | | | |")
            continue
        f = r["reported"]
        true = r.get("true")
        tf = (f"{true['formation_rms_mm']:.1f} / {true['formation_max_mm']:.1f}" if true
              else "=")
        tl = f"{true['leader_rms_mm']:.1f} / {true['leader_max_mm']:.1f}" if true else "="
        lines.append(f"| {r['row']} | {f['formation_rms_mm']:.2f} | {f['formation_max_mm']:.2f} "
                     f"| {f['leader_rms_mm']:.2f} | {f['leader_max_mm']:.2f} | {tf} | {tl} |")
    return "\n".join(lines)


def figure(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """Bars of the formation's and the leader's RMS and max error per row (log scale)."""
    from gcs.view.plots import _figure

    failed = [r["row"] for r in rows if "reported" not in r]
    rows = [r for r in rows if "reported" in r]
    fig = _figure(8.0, 0.55 * len(rows) + 1.6)
    ax = fig.add_subplot(1, 1, 1)
    if failed:
        ax.set_title(f"not flown to the end: {'; '.join(failed)}", fontsize=8)
    y = np.arange(len(rows))
    series = [("formation_max_mm", "formation max", "tab:blue", 0.3),
              ("formation_rms_mm", "formation RMS", "lightsteelblue", 0.1),
              ("leader_max_mm", "leader max", "tab:orange", -0.1),
              ("leader_rms_mm", "leader RMS", "navajowhite", -0.3)]
    lowest = math.inf
    for key, label, colour, dy in series:
        values = [max(r.get("true", r["reported"])[key], 1e-3) for r in rows]
        lowest = min(lowest, *values)
        ax.barh(y + dy, values, height=0.2, color=colour, label=label)
    ax.set_yticks(y, [r["row"] for r in rows])
    ax.invert_yaxis()
    ax.set_xscale("log")
    ax.set_xlabel("error over the second period, mm (true where the reports are estimates)")
    ax.grid(axis="x", which="both", alpha=0.3)
    ax.set_xlim(left=0.7 * lowest)  # a log axis's own limit can cut the shortest bar
    # below the axes: inside, it covers the first row's longest bars
    fig.legend(loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0.0, 0.5 / fig.get_figheight(), 1.0, 1.0))
    fig.savefig(path)


def select_rows(text: str, known: list[str]) -> tuple[list[str], str | None]:
    """The rows named in ``text``, comma-separated; a row's own name may hold a comma
    ("IMU 400 Hz, gyro 1 kHz"), so the longest run of pieces that names a row is taken.
    Returns (rows, None), or ([], the first piece that names none)."""
    pieces = [p.strip() for p in text.split(",")]
    names: list[str] = []
    i = 0
    while i < len(pieces):
        for j in range(len(pieces), i, -1):
            if ", ".join(pieces[i:j]) in known:
                names.append(", ".join(pieces[i:j]))
                i = j
                break
        else:
            return [], pieces[i]
    return names, None


def run(args: argparse.Namespace) -> int:
    try:
        mission = load_mission(args.mission)
    except MissionError as exc:
        for line in exc.lines:  # every problem of the file, one line each
            print(f"formation: {line}", file=sys.stderr)
        return EXIT_USAGE
    on_px4 = mission.vehicle.simulator == "px4"
    known = list(SUSPECTS if on_px4 else ROWS)
    names, unknown = (known, None) if args.only is None else select_rows(args.only, known)
    if unknown is not None:
        print(f"formation: --only: unknown row {unknown!r} (rows: {', '.join(known)})",
              file=sys.stderr)
        return EXIT_USAGE
    if args.repeat < 1:
        print(f"formation: --repeat: expected a count of at least 1, got {args.repeat}",
              file=sys.stderr)
        return EXIT_USAGE
    if not args.no_figures:
        missing = missing_extra("budget", "plot", "matplotlib")
        if missing is not None:
            return missing
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"formation: --out {out}: cannot create the folder: {exc.strerror}",
              file=sys.stderr)
        return EXIT_USAGE
    quiet = getattr(args, "quiet", False)
    rows: list[dict[str, Any]] = []
    for name in names:
        try:
            if on_px4:
                rows.append(fly_suspect(mission, name, out, args.repeat, args.px4))
            else:
                rows.append(fly_row(mission, name, out, args.airframe))
        except MissionError as exc:
            print(f"formation: budget: {exc}", file=sys.stderr)
            return EXIT_USAGE
        if not quiet:
            print(f"  {name}: {rows[-1]['status']}", file=sys.stderr, flush=True)
        # after every row, so that an interrupted budget keeps the rows it flew
        (out / "budget.json").write_text(json.dumps({"mission": args.mission, "rows": rows},
                                                    indent=2))
    text = px4_table(rows) if on_px4 else table(rows)
    print(text)
    if not args.no_figures:
        figure([_median_row(r) for r in rows] if on_px4 else rows, out / "budget.png")
        print(f"figure: {out / 'budget.png'}")
    return 0


def _median_row(row: dict[str, Any]) -> dict[str, Any]:
    """A PX4 row as `figure` draws it: the medians of its runs (none: not flown to the end)."""
    medians = median_figures(row["runs"])
    if not medians:
        return {"row": row["row"]}
    return {"row": row["row"], "reported": medians["station"], "true": medians["true"]}


def fly_suspect(mission: Mission, name: str, out: Path, repeat: int, px4: str | None
                ) -> dict[str, Any]:
    """Fly one PX4 row ``repeat`` times (`gcs.campaign.px4_budget`); each run's figures."""
    from gcs.run.fly import fly

    flown = suspect(mission, name)
    slug = re.sub(r"[^A-Za-z0-9.]+", "_", name).strip("_")
    runs = []
    for k in range(repeat):
        run_dir = out / (slug + (f"_{k + 1}" if repeat > 1 else ""))
        result = fly(flown, run_dir, px4=px4)
        run: dict[str, Any] = {"run": str(run_dir), "status": result.status}
        if result.exit_code != 0:
            run["reason"] = result.reason
        else:
            run.update(axis_figures(load_log(run_dir), flown))
        runs.append(run)
    statuses = {r["status"] for r in runs}
    return {"row": name, "status": statuses.pop() if len(statuses) == 1 else "mixed",
            "runs": runs}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gcs.campaign.budget",
                                     description=__doc__.splitlines()[0],
                                     epilog=EXIT_CODES_HELP)
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
