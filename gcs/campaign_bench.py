"""Campaign throughput: runs per minute on a LocalCluster of 1 and 2 workers, and what a
campaign costs per run beyond the flight itself.

    python -m gcs.campaign_bench [--campaign FILE] [--runs N] [--workers 1,2] [--duration S]

Each row flies the same runs (default: campaigns/bench_paper.yaml, the paper's mission with
perturbed starts) into a fresh folder. ``run s`` is the median wall time of one run's
``formation run`` process as its worker timed it (the flight, with the process's own start
and its simulator's); ``beyond the flight`` is the rest of the campaign's wall time per run,
(wall x workers - sum of run times) / runs: cluster start, expansion and validation, Dask's
scheduling and transport, the journal, the table, and with several workers the tail where
some wait for the last run; the last column leaves the cluster start aside (it is paid once
per campaign, so it vanishes per run in a long one). It is quoted against a paper-mission run
(the ``run s`` of the 1-worker row when the flights are the paper's full 100 s).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from gcs.campaign_dask import cluster_client, fly_plans, job
from gcs.campaign_expand import expand
from gcs.campaign_spec import CampaignError, load_campaign
from gcs.campaign_table import Journal, write_meta, write_table

DEFAULT = Path(__file__).resolve().parent.parent / "campaigns" / "bench_paper.yaml"


def bench_once(campaign_file: Path, workers: int, runs: int | None,
               duration: float | None) -> dict[str, float]:
    """Fly the campaign's first ``runs`` runs on ``workers`` workers; phases in wall s."""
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
                      lambda p: job(p, out, duration, 600.0, "summary", {}), rows.append)
            t_fly = time.perf_counter() - t2
        t3 = time.perf_counter()
        write_table(out, plans, journal.load())
        t_table = time.perf_counter() - t3
    total = time.perf_counter() - t0
    run_walls = [float(r["wall_s"]) for r in rows if r.get("wall_s") is not None]
    failed = sum(r["status"] not in ("finished", "out_of_tolerance") for r in rows)
    return {"workers": workers, "runs": len(plans), "failed": failed, "wall": total,
            "plan": t_plan, "cluster": t_cluster, "fly": t_fly, "table": t_table,
            "run_median": statistics.median(run_walls) if run_walls else float("nan"),
            "beyond": (total * workers - sum(run_walls)) / len(plans),
            "beyond_running": ((total - t_cluster) * workers - sum(run_walls)) / len(plans)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m gcs.campaign_bench", description=__doc__)
    p.add_argument("--campaign", type=Path, default=DEFAULT)
    p.add_argument("--runs", type=int, help="fly only the first N runs")
    p.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    p.add_argument("--duration", type=float, help="flight duration override, s")
    args = p.parse_args(argv)
    try:
        counts = [int(w) for w in args.workers.split(",")]
    except ValueError:
        print(f"formation: --workers: expected numbers like 1,2, got {args.workers}",
              file=sys.stderr)
        return 2
    results = []
    for workers in counts:
        try:
            results.append(bench_once(args.campaign, workers, args.runs, args.duration))
        except CampaignError as exc:
            print(f"formation: {exc}", file=sys.stderr)
            return 2
    paper_run = results[0]["run_median"]
    print("| workers | runs | failed | wall s | runs/min | cluster start s | run s (median) | "
          "beyond the flight, s/run (of a run) | the same, cluster start aside |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for r in results:
        print(f"| {r['workers']} | {r['runs']} | {r['failed']} | {r['wall']:.1f} | "
              f"{60 * r['runs'] / r['wall']:.2f} | {r['cluster']:.1f} | {r['run_median']:.2f} | "
              f"{r['beyond']:.2f} ({100 * r['beyond'] / paper_run:.1f} %) | "
              f"{r['beyond_running']:.2f} ({100 * r['beyond_running'] / paper_run:.1f} %) |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
