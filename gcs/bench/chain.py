"""``formation bench``: how fast the whole chain flies, as a table (and a JSON file).

Rows (each figure the median of ``--repeat`` runs; every run is a real ``formation run``
subprocess with its own simulator process, so start-up is included where it says so):

- ``lockstep paper``: the paper's mission (100 s, 3 vehicles), the whole
  ``formation run --no-figures`` command including start-up; real-time factor = flown mission
  seconds / wall seconds of the command.
- ``lockstep swarm N`` (N = 25, 100): the grid missions, the same measure.
- ``lockstep paper, first run`` (only with ``--only first-run``): the paper's mission as the
  first run after installing flies it, each run on an empty compiled-code cache of its own
  (``NUMBA_CACHE_DIR``), so its kernels compile in it.
- ``realtime N`` (N = 25, 50, 100, 200; simulator and station on this machine): the station's
  tick p99 and telemetry age p99 (from summary.json's ``timing`` when the station records it,
  else from the tlog: the p99 of the intervals between the setpoint bursts, and the age of each
  LOCAL_POSITION_NED at arrival relative to the freshest one of the run); setpoints per second
  reaching each vehicle (from the tlog: SET_ATTITUDE_TARGET frames per second of each
  vehicle's stream, the slowest vehicle and the median); worst formation error over the last
  quarter of the flight (settled; 15-20 s of the default 20 s) beside the same flight in
  lockstep.
- ``station codec``: decode/encode messages per second of the station's codec vs pymavlink,
  from ``gcs.bench.codec``.

The paper's mission is the project's missions/paper_lemniscate.yaml, found as gcs.bench.paths
says (``--missions DIR``, $FORMATION_MISSIONS, the checkout's); the grids are written here.
Not a test: the numbers depend on the machine and on what else runs on it.

    formation bench [--repeat 3] [--only lockstep|realtime|codec|first-run] [--sizes 25,50]
                    [--swarm-duration 20] [--realtime-duration 20] [--missions DIR]
                    [--out DIR] [--keep none|all]

bench.json goes into ``--out`` (default the current folder); ``--keep all`` keeps the run
folders in ``--out``/runs. The old spellings still work: ``--json FILE`` (the JSON file
itself) and ``--keep DIR`` (any value but none/all: the folder the runs are kept in).
    python -m gcs.bench.chain ...  (the same)
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from gcs.bench.chain_options import PARTS, REALTIME_SWARMS, add_arguments
from gcs.bench.flights import formation_run, write_mission
from gcs.bench.paths import MissionsNotFound, mission_file
from gcs.bench.tlog import realtime_figures
from gcs.errors import EXIT_CODES_HELP

LOCKSTEP_SWARMS = (25, 100)
SETTLED_FRACTION = 0.75
"""The formation error is compared over the last quarter of each flight (settled)."""


def grid_mission(n: int, duration: float, clock: str) -> dict[str, Any]:
    """The swarm missions' design for any n: leader R1 ahead, n - 1 followers in a grid of
    ceil(sqrt(n - 1)) + 1 columns 1.5 m apart behind it (rows 1.5 m apart, the first 2 m
    behind); a circle of radius 20 m at 3 m, period 240 s. missions/swarm100.yaml is this for
    n = 100 (9 rows of 11)."""
    cols = math.ceil(math.sqrt(n - 1)) + 1
    vehicles = [{"id": 1, "start": {"x": 20.0, "y": 0.0, "yaw_deg": 90.0}}]
    offsets: dict[int, list[float]] = {}
    for k in range(n - 1):
        r, c = divmod(k, cols)
        dx, dy = -2.0 - 1.5 * r, 1.5 * (c - (cols - 1) / 2)
        vehicles.append({"id": k + 2, "start": {"x": 20.0 - dy, "y": dx, "yaw_deg": 90.0}})
        offsets[k + 2] = [dx, dy, 0.0]
    return {
        "name": f"grid{n}",
        "vehicles": vehicles,
        "leader": 1,
        "formation": {"offsets": offsets},
        "trajectory": {"kind": "circle", "radius": 20.0, "altitude": 3.0, "period": 240.0},
        "rate_hz": 50,
        "duration": duration,
        "clock": {"mode": clock},
        # Bounds so wide they never fail: the block is here for its measurement of the
        # settled formation error (the last quarter of the flight), the same in both clocks.
        "expect": {"from_s": SETTLED_FRACTION * duration, "leader": {"max_mm": 1e6},
                   "formation": {"max_mm": 1e6}},
    }


def worst_formation_mm(summary: dict[str, Any]) -> float:
    """Largest follower |e| over the settled span (the grid missions' expect block), mm."""
    for e in summary.get("expectations", []):
        if e["expectation"] == "formation.max_mm" and e["measured"] is not None:
            return float(e["measured"])
    return math.nan


def median_dict(runs: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key in runs[0]:
        values = [r[key] for r in runs]
        numeric = all(isinstance(v, int | float) for v in values)
        out[key] = statistics.median(values) if numeric else values[0]
    return out


def bench_lockstep(work: Path, repeat: int, swarm_duration: float, paper: Path
                   ) -> list[dict[str, Any]]:  # fmt: skip
    """The lockstep rows: ``paper`` (missions/paper_lemniscate.yaml), then the grids."""
    rows = []
    cases: list[tuple[str, Path, list[str], float]] = [("lockstep paper (3)", paper, [], 100.0)]
    for n in LOCKSTEP_SWARMS:
        path = write_mission(grid_mission(n, swarm_duration, "lockstep"),
                             work / f"lockstep{n}.yaml")
        cases.append((f"lockstep swarm {n}", path, [], swarm_duration))
    for what, mission, extra, flown in cases:
        runs = []
        for k in range(repeat):
            wall, summary = formation_run(mission, work / f"{mission.stem}-{k}", *extra)
            runs.append({"wall_s": wall, "flown_s": flown, "rtf": flown / wall,
                         "status": summary.get("status")})  # fmt: skip
        rows.append({"what": what, **median_dict(runs)})
    return rows


def bench_first_run(work: Path, repeat: int, paper: Path) -> list[dict[str, Any]]:
    """The paper mission's first run after installing: each run on an empty compiled-code
    cache (``NUMBA_CACHE_DIR``), its kernels compiled in it."""
    runs = []
    for k in range(repeat):
        # a cache of its own, never a kept folder's: a second bench would find it warm
        with tempfile.TemporaryDirectory(prefix="formation-bench-numba-") as cache:
            wall, summary = formation_run(paper, work / f"first-run-{k}",
                                          env={"NUMBA_CACHE_DIR": cache})
        runs.append({"wall_s": wall, "flown_s": 100.0, "rtf": 100.0 / wall,
                     "status": summary.get("status")})
    return [{"what": "lockstep paper, first run", **median_dict(runs)}]


def bench_realtime(work: Path, repeat: int, duration: float,
                   sizes: tuple[int, ...] = REALTIME_SWARMS) -> list[dict[str, Any]]:  # fmt: skip
    rows = []
    for n in sizes:
        path = write_mission(grid_mission(n, duration, "realtime"), work / f"realtime{n}.yaml")
        _, lock = formation_run(path, work / f"rt{n}-lockstep", "--clock", "lockstep")
        runs = []
        for k in range(repeat):
            out = work / f"rt{n}-{k}"
            wall, summary = formation_run(path, out)
            runs.append({**realtime_figures(out, summary), "wall_s": wall,
                         "formation_mm": worst_formation_mm(summary),
                         "status": summary.get("status")})  # fmt: skip
        rows.append({"what": f"realtime {n}", "lockstep_formation_mm": worst_formation_mm(lock),
                     **median_dict(runs)})  # fmt: skip
    return rows


def bench_codec(repeat: int) -> list[dict[str, Any]]:
    from gcs.bench import codec as bench_codec

    rows = bench_codec.run(max(repeat, 3))
    return [{"what": f"codec {what}", "pymavlink_per_s": a, "station_per_s": b}
            for what, a, b in rows]  # fmt: skip


def _fmt(value: Any, spec: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return format(value, spec)


def print_table(report: dict[str, Any]) -> None:
    print(f"formation bench, medians of {report['repeat']} runs ({report['cpus']} CPUs, "
          f"load average {report['load_average']:.1f} at start)")  # fmt: skip
    lock = report.get("lockstep", [])
    if lock:
        print("\n| lockstep, whole command | flown s | wall s | real-time factor | status |")
        print("| --- | ---: | ---: | ---: | --- |")
        for r in lock:
            print(f"| {r['what']} | {r['flown_s']:g} | {r['wall_s']:.1f} | {r['rtf']:.2f} | "
                  f"{r['status']} |")  # fmt: skip
    rt = report.get("realtime", [])
    if rt:
        print("\n| real time | tick p99 ms | compute p99 ms | telemetry age p99 ms | "
              "setpoints/s per vehicle (min / median) | formation max mm (settled) | lockstep mm | "
              "status |")
        print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
        for r in rt:
            print(f"| {r['what']} | {_fmt(r['tick_p99_ms'], '.1f')} | "
                  f"{_fmt(r['compute_p99_ms'], '.1f')} | "
                  f"{_fmt(r['age_p99_ms'], '.1f')} | {_fmt(r['setpoints_per_s_min'], '.1f')} / "
                  f"{_fmt(r['setpoints_per_s_median'], '.1f')} | "
                  f"{_fmt(r['formation_mm'], '.1f')} | {_fmt(r['lockstep_formation_mm'], '.1f')}"
                  f" | {r['status']} |")
        print(f"(tick: {rt[0]['tick_source']}; age: {rt[0]['age_source']})")
    codec = report.get("codec", [])
    if codec:
        print("\n| station codec, messages/s | pymavlink | station | ratio |")
        print("| --- | ---: | ---: | ---: |")
        for r in codec:
            a, b = r["pymavlink_per_s"], r["station_per_s"]
            print(f"| {r['what'].removeprefix('codec ')} | {a:,.0f} | {b:,.0f} | {b / a:.1f}x |")


def _places(args: argparse.Namespace) -> tuple[Path, Path | None]:
    """(the JSON file, the folder the runs are kept in, None: a temporary one). A --keep
    that is neither none nor all is a folder: the option's old meaning, kept working."""
    out = Path(args.out)
    json_path = Path(args.json) if args.json else out / "bench.json"
    if args.keep == "none":
        return json_path, None
    return json_path, out / "runs" if args.keep == "all" else Path(args.keep)


def run(args: argparse.Namespace) -> int:
    """The ``formation bench`` subcommand: table on stdout, JSON to --json; 2 on bad input."""
    if args.repeat < 1:
        print(f"formation: --repeat: expected at least 1, got {args.repeat}", file=sys.stderr)
        return 2
    try:
        sizes = tuple(int(s) for s in args.sizes.split(","))
        if any(not 2 <= n <= 254 for n in sizes):
            raise ValueError
    except ValueError:
        print(f"formation: --sizes: expected counts 2..254, got {args.sizes!r}", file=sys.stderr)
        return 2
    parts = args.only or list(PARTS)
    try:
        paper = (mission_file("paper_lemniscate.yaml", args.missions)
                 if {"lockstep", "first-run"} & set(parts) else None)
    except MissionsNotFound as exc:
        print(f"formation: {exc}", file=sys.stderr)
        return 2
    json_path, kept = _places(args)
    try:
        json_path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"formation: --out {args.out}: cannot create the folder: {exc.strerror}",
              file=sys.stderr)
        return 2
    report: dict[str, Any] = {"repeat": args.repeat, "cpus": os.cpu_count(),
                              "load_average": os.getloadavg()[0], "started_unix": time.time()}
    with tempfile.TemporaryDirectory(prefix="formation-bench-") as tmp:
        work = kept or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        if paper is not None and "lockstep" in parts:
            report["lockstep"] = bench_lockstep(work, args.repeat, args.swarm_duration, paper)
        if paper is not None and "first-run" in parts:
            report.setdefault("lockstep", []).extend(bench_first_run(work, args.repeat, paper))
        if "realtime" in parts:
            report["realtime"] = bench_realtime(work, args.repeat, args.realtime_duration, sizes)
        if "codec" in parts:
            report["codec"] = bench_codec(args.repeat)
    json_path.write_text(json.dumps(report, indent=2, default=str) + "\n")
    print_table(report)
    if not getattr(args, "quiet", False):
        print(f"\nJSON: {json_path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m gcs.bench.chain", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=EXIT_CODES_HELP)
    add_arguments(p)
    return run(p.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
