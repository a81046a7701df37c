"""Campaign throughput: runs per minute on a LocalCluster of 1 and 2 workers, and what a
campaign costs per run beyond the flight itself.

    python -m gcs.bench.campaign [--campaign FILE] [--runs N] [--workers 1,2] [--duration S]
                                 [--starts forked,fresh] [--repeat K] [--missions DIR]

Each row flies the same runs (default: campaigns/bench_paper.yaml, the paper's mission with
perturbed starts, in the campaigns/ folder beside the missions folder that gcs.bench.paths
finds: ``--missions DIR``, $FORMATION_MISSIONS, the checkout's) into a fresh folder. ``run s``
is the median wall time of one run's ``formation run`` process as its worker timed it (the
flight, with the process's own start and its simulator's), ``around the flight`` the median of
that less the flight's own wall time (summary.json): the run's start-up and end. ``--starts``:
runs forked from the worker's warmed interpreter (``forked``, the default: `gcs.run.warm`),
new processes (``fresh``, ``--fresh-processes``), or both, a row each. ``beyond the flight``
is the rest of the campaign's wall time per run, (wall x workers - sum of run times) / runs: cluster
start, expansion and validation, Dask's scheduling and transport, the journal, the table, and
with several workers the tail where some wait for the last run; the last column leaves the
cluster start aside (it is paid once per campaign, so it vanishes per run in a long one). It
is quoted against a paper-mission run (the ``run s`` of the 1-worker row when the flights are
the paper's full 100 s).

With ``--repeat K`` the whole table is flown K times (the worker counts interleaved, so a
change in the machine's load falls on every row alike) and each cell is the median of its K
passes, with the passes' range under it (``min-max``).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from gcs.bench.paths import MissionsNotFound, add_missions_option, campaign_file
from gcs.campaign.expand import expand
from gcs.campaign.spec import CampaignError, load_campaign
from gcs.campaign.table import Journal, write_meta, write_table
from gcs.campaign.workers import cluster_client, fly_plans, job

DEFAULT = "bench_paper.yaml"
"""The campaign flown without --campaign, in the campaigns/ folder beside the missions."""


def bench_once(campaign_file: Path, workers: int, runs: int | None,
               duration: float | None, fresh: bool = False) -> dict[str, float]:
    """Fly the campaign's first ``runs`` runs on ``workers`` workers, each a new process if
    ``fresh``, else forked; phases in wall s."""
    t0 = time.perf_counter()
    campaign, mission_path = load_campaign(campaign_file)
    plans = expand(campaign, mission_path, str(campaign_file), duration)[:runs]
    plans = [p for p in plans if p.refused is None]
    t_plan = time.perf_counter() - t0
    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="campaign-bench-") as tmp:
        out = Path(tmp)
        write_meta(out, campaign, str(campaign_file), plans[0].mission, duration)
        journal = Journal(out)
        t1 = time.perf_counter()
        with cluster_client(None, workers) as client:
            client.wait_for_workers(workers)
            t_cluster = time.perf_counter() - t1
            t2 = time.perf_counter()
            fly_plans(client, plans, out, journal,
                      lambda p: job(p, out, duration, 600.0, "summary", {}, fresh),
                      rows.append)
            t_fly = time.perf_counter() - t2
        t3 = time.perf_counter()
        write_table(out, plans, journal.load())
        t_table = time.perf_counter() - t3
    total = time.perf_counter() - t0
    run_walls = [float(r["wall_s"]) for r in rows if r.get("wall_s") is not None]
    around = [float(r["wall_s"]) - float(r["flight_wall_s"]) for r in rows
              if r.get("wall_s") is not None and r.get("flight_wall_s") is not None]
    failed = sum(r["status"] not in ("finished", "out_of_tolerance") for r in rows)
    return {"workers": workers, "fresh": fresh, "runs": len(plans), "failed": failed,
            "wall": total, "around": statistics.median(around) if around else float("nan"),
            "plan": t_plan, "cluster": t_cluster, "fly": t_fly, "table": t_table,
            "run_median": statistics.median(run_walls) if run_walls else float("nan"),
            "beyond": (total * workers - sum(run_walls)) / len(plans),
            "beyond_running": ((total - t_cluster) * workers - sum(run_walls)) / len(plans)}


COLUMNS = ("wall", "runs_per_min", "cluster", "run_median", "around", "beyond",
           "beyond_running")


def medians(passes: list[dict[str, float]]) -> dict[str, float]:
    """One row's medians over its passes, and each column's spread as ``<col>_min`` and
    ``<col>_max``; runs per minute per pass (60 runs / wall s) before the median."""
    per = [p | {"runs_per_min": 60.0 * p["runs"] / p["wall"]} for p in passes]
    row: dict[str, float] = {"workers": per[0]["workers"], "fresh": per[0]["fresh"],
                             "runs": per[0]["runs"],
                             "failed": sum(p["failed"] for p in per), "passes": len(per)}
    for column in COLUMNS:
        values = [p[column] for p in per]
        row[column] = statistics.median(values)
        row[column + "_min"], row[column + "_max"] = min(values), max(values)
    return row


def _cell(row: dict[str, float], column: str, digits: int, of_run: float | None = None) -> str:
    """Median (and, over several passes, the range); with of_run also a share of a run."""
    text = f"{row[column]:.{digits}f}"
    if of_run is not None:
        text += f" ({100 * row[column] / of_run:.1f} %)"
    if row["passes"] > 1:
        text += f" [{row[column + '_min']:.{digits}f}-{row[column + '_max']:.{digits}f}]"
    return text


def table(rows: list[dict[str, float]]) -> list[str]:
    """The markdown table: medians of the passes, [min-max] over them when several."""
    paper_run = rows[0]["run_median"]
    lines = ["| workers | runs | runs x passes | failed | wall s | runs/min | cluster start s | "
             "run s (median) | around the flight, s/run | beyond the flight, s/run (of a run) "
             "| the same, cluster start aside |",
             "| ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows:
        lines.append(f"| {r['workers']:.0f} | {'fresh' if r['fresh'] else 'forked'} | "
                     f"{r['runs']:.0f} x {r['passes']:.0f} | "
                     f"{r['failed']:.0f} | {_cell(r, 'wall', 1)} | {_cell(r, 'runs_per_min', 2)} | "
                     f"{_cell(r, 'cluster', 1)} | {_cell(r, 'run_median', 2)} | "
                     f"{_cell(r, 'around', 2)} | "
                     f"{_cell(r, 'beyond', 2, paper_run)} | "
                     f"{_cell(r, 'beyond_running', 2, paper_run)} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m gcs.bench.campaign", description=__doc__)
    p.add_argument("--campaign", type=Path,
                   help=f"campaign file (default campaigns/{DEFAULT} beside the missions)")
    p.add_argument("--runs", type=int, help="fly only the first N runs")
    p.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    p.add_argument("--duration", type=float, help="flight duration override, s")
    p.add_argument("--starts", default="forked",
                   help="how runs start: forked (from the worker's warmed interpreter), fresh "
                        "(new processes), or forked,fresh (a row each)")
    p.add_argument("--repeat", type=int, default=1,
                   help="fly the whole table K times; medians and [min-max] per cell")
    add_missions_option(p)
    args = p.parse_args(argv)
    try:
        counts = [int(w) for w in args.workers.split(",")]
    except ValueError:
        print(f"formation: --workers: expected numbers like 1,2, got {args.workers}",
              file=sys.stderr)
        return 2
    starts = args.starts.split(",")
    if not starts or set(starts) - {"forked", "fresh"}:
        print(f"formation: --starts: expected forked, fresh or forked,fresh, got {args.starts}",
              file=sys.stderr)
        return 2
    for name, value in (("--repeat", args.repeat), ("--runs", args.runs),
                        *(("--workers", w) for w in counts)):
        if value is not None and value < 1:
            print(f"formation: {name}: expected >= 1, got {value}", file=sys.stderr)
            return 2
    try:
        campaign = args.campaign or campaign_file(DEFAULT, args.missions)
    except MissionsNotFound as exc:
        print(f"formation: {exc}", file=sys.stderr)
        return 2
    cells = [(w, start) for w in counts for start in starts]
    passes: dict[tuple[int, str], list[dict[str, float]]] = {c: [] for c in cells}
    for k in range(args.repeat):
        for workers, start in cells:
            try:
                result = bench_once(campaign, workers, args.runs, args.duration,
                                    start == "fresh")
            except CampaignError as exc:
                print(f"formation: {exc}", file=sys.stderr)
                return 2
            passes[(workers, start)].append(result)
            print(f"pass {k + 1}/{args.repeat}, {workers} worker(s), {start}: "
                  f"{result['wall']:.1f} s, run median {result['run_median']:.2f} s",
                  file=sys.stderr)
    print("\n".join(table([medians(passes[c]) for c in cells])))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
