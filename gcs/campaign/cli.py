"""``formation campaign``: fly a campaign on Dask, check one, or redraw its report.

    formation campaign CAMPAIGN.yaml --out DIR [--workers N | --scheduler tcp://host:8786]
    formation campaign --check CAMPAIGN.yaml     # expand, validate every mission, count
    formation campaign report DIR                # redraw DIR/report from DIR's table
    formation campaign --schema                  # JSON Schema of campaign files

Exit codes: 0 every run recorded and none failed (runs out of tolerance are results, not
failures), 1 some runs failed or timed out (each recorded with its reason), 2 bad input
(one line naming the file and field), 130 interrupted (a start again skips what was
recorded).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
import time
from pathlib import Path

from gcs.campaign.spec import CampaignError
from gcs.errors import (
    EXIT_CODES_HELP,
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    OneLineParser,
    missing_extra,
)
from gcs.errors import fail as _fail

FLY_NEEDS = ("pandas", "pyarrow", "dask", "distributed")
"""What flying a campaign imports: the campaign extra (the table, the workers)."""
REPORT_NEEDS = ("pandas", "pyarrow", "matplotlib")


def _positive(name: str, value: float | None) -> str | None:
    if value is not None and not (math.isfinite(value) and value > 0):
        return f"{name}: expected > 0, got {value:g}"
    return None


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="formation campaign",
                      description="Fly a mission many times with fields varied, on Dask; one "
                      "table of the runs and a report. (formation campaign report DIR: redraw "
                      "a report.)", epilog=EXIT_CODES_HELP)
    p.add_argument("campaign", nargs="?", help="campaign YAML file")
    p.add_argument("--out", help="output folder (default runs/campaign-<name>); started again "
                   "on the same folder, the runs recorded there are skipped")
    p.add_argument("--check", action="store_true",
                   help="expand and validate every run's mission, print the count, fly nothing")
    p.add_argument("--schema", action="store_true", help="print the campaign JSON Schema")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running Dask scheduler (tcp://host:8786) instead of a LocalCluster")
    p.add_argument("--workers", type=int,
                   help="LocalCluster worker processes (default: one per core)")
    p.add_argument("--duration", type=float,
                   help="fly each run this long, s (overrides the campaign's duration)")
    p.add_argument("--timeout", type=float,
                   help="wall s after which a run is stopped and recorded as timed out")
    p.add_argument("--keep", choices=["all", "summary"], default="all",
                   help="each run's whole record folder (default) or only its summary")
    p.add_argument("--fresh-processes", action="store_true",
                   help="start every run as a new formation run process (about 2 s of CPU "
                        "more per run) instead of forking it from its worker's warmed one")
    p.add_argument("--no-figures", action="store_true", help="skip the report's plots")
    p.add_argument("--no-report", dest="no_figures", action="store_true",
                   help=argparse.SUPPRESS)  # the old name of --no-figures
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.add_argument("-v", "--verbose", action="count", default=0,
                   help="--check: every refused run, not the first 10")
    return p


def _report_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="formation campaign report",
                      description="Redraw a campaign's report from its table.",
                      epilog=EXIT_CODES_HELP)
    p.add_argument("out", help="the campaign's output folder")
    p.add_argument("-q", "--quiet", action="store_true", help="do not list the files drawn")
    p.add_argument("-v", "--verbose", action="count", default=0, help="say more")
    return p


def cmd_report(out: Path, quiet: bool = False) -> int:
    missing = missing_extra("campaign report", "campaign", *REPORT_NEEDS)
    if missing is not None:
        return missing
    from gcs.campaign.table import META, TABLE_PARQUET

    for name in (TABLE_PARQUET, META):
        if not (out / name).is_file():
            return _fail(f"{out}: not a campaign folder (no {name})")
    from gcs.campaign.report import draw_report

    for path in draw_report(out):
        if not quiet:
            print(path)
    return EXIT_OK


def _plan(args: argparse.Namespace) -> tuple:
    from gcs.campaign.expand import base_mission, expand
    from gcs.campaign.spec import load_campaign

    campaign, mission_path = load_campaign(args.campaign)
    plans = expand(campaign, mission_path, args.campaign, args.duration)
    base = base_mission(campaign, mission_path, args.campaign)
    return campaign, mission_path, plans, base


def cmd_check(args: argparse.Namespace) -> int:
    from gcs.campaign.expand import describe

    try:
        campaign, mission_path, plans, _ = _plan(args)
    except CampaignError as exc:
        return _fail(str(exc))
    refused = [p for p in plans if p.refused is not None]
    shape = ("grid " + " x ".join(str(len(v)) for v in campaign.grid.values())
             if campaign.grid else "no grid")
    print(f"campaign {campaign.name}: {len(plans)} runs of {mission_path.name} "
          f"({shape}; random: {', '.join(campaign.random) or 'none'})")
    print(f"{len(plans) - len(refused)} missions valid, {len(refused)} refused by the mission "
          "loader (not flown, recorded as refused)")
    shown = refused if args.verbose else refused[:10]
    for p in shown:
        print(f"  run {p.index} ({describe(p.values)}): {p.refused}")
    if len(refused) > len(shown):
        print(f"  ... and {len(refused) - len(shown)} more (-v: all of them)")
    return EXIT_OK


def cmd_fly(args: argparse.Namespace) -> int:
    missing = missing_extra("campaign", "campaign", *FLY_NEEDS)
    if missing is not None:
        return missing
    from gcs.campaign.progress import CampaignProgress
    from gcs.campaign.table import RUN_STATUSES_OK, Journal, write_meta, write_table
    from gcs.campaign.workers import SchedulerError, cluster_client, fly_plans, job

    for problem in (_positive("--duration", args.duration), _positive("--timeout", args.timeout),
                    None if args.workers is None or args.workers >= 1
                    else f"--workers: expected >= 1, got {args.workers}"):
        if problem:
            return _fail(problem)
    try:
        campaign, _, plans, base = _plan(args)
    except CampaignError as exc:
        return _fail(str(exc))
    out = Path(args.out) if args.out else Path("runs") / f"campaign-{campaign.name}"
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return _fail(f"--out {out}: cannot create the folder: {exc.strerror}")
    duration = args.duration if args.duration is not None else campaign.duration
    flight = duration if duration is not None else float(base["duration"])
    timeout = args.timeout or campaign.timeout_s or 300.0 + 3.0 * flight
    write_meta(out, campaign, str(args.campaign), base, duration)
    journal = Journal(out)
    recorded = journal.load()
    todo = [p for p in plans if p.key not in recorded]
    progress = CampaignProgress(len(plans), quiet=args.quiet)
    progress.skip([recorded[p.key] for p in plans if p.key in recorded])
    start = time.monotonic()
    interrupted = False
    try:
        if todo:
            def on_row(row: dict) -> None:
                recorded[row["key"]] = row
                progress(row)

            flown = [p for p in todo if p.refused is None]
            with (cluster_client(args.scheduler, args.workers) if flown
                  else contextlib.nullcontext()) as client:
                fly_plans(client, todo, out, journal,
                          lambda p: job(p, out, duration, timeout, args.keep, campaign.collect,
                                        args.fresh_processes),
                          on_row)
    except KeyboardInterrupt:
        interrupted = True
    except SchedulerError as exc:
        progress.close()
        return _fail(str(exc))
    progress.close()
    recorded = journal.load()
    table = write_table(out, plans, recorded)
    if not args.no_figures and len(table):
        try:
            from gcs.campaign.report import draw_report

            draw_report(out)
        except ImportError:
            print("formation: no report: it needs matplotlib (the campaign extra: pip install "
                  "'formation-sitl[campaign]')", file=sys.stderr)
    wall = time.monotonic() - start
    failed = [r for r in recorded.values()
              if r["status"] not in (*RUN_STATUSES_OK, "refused")]
    counts = table["status"].value_counts().to_dict() if len(table) else {}
    print(f"campaign {campaign.name}: {len(table)} of {len(plans)} runs recorded in "
          f"{wall:.1f} s ({json.dumps(counts)}); table {out / 'results.parquet'}",
          file=sys.stderr)
    if interrupted:
        print("interrupted: start again with the same --out to fly the runs left",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_FAILED if failed else EXIT_OK


def main(argv: list[str]) -> int:
    if argv[:1] == ["report"]:
        report = _report_parser().parse_args(argv[1:])
        return cmd_report(Path(report.out), report.quiet)
    args = build_parser().parse_args(argv)
    if args.schema:
        from gcs.campaign.spec import campaign_json_schema

        print(json.dumps(campaign_json_schema(), indent=2))
        return EXIT_OK
    if args.campaign is None:
        return _fail("campaign: expected a campaign YAML file (or report DIR, --schema)")
    if args.check:
        return cmd_check(args)
    return cmd_fly(args)
