"""The `formation` command: fly a mission (run, gcs), check one before flying it (check,
schema), look at a record (plot, view, animate), and the tools around them (sim, relay, bench,
budget, campaign, examples).

Conventions shared by every subcommand: ``-q`` says less (errors and the outcome), ``-v``
more; ``--out`` is always a folder; ``--no-figures`` skips drawing; ``--port`` is the port a
command serves on; ``--speed`` is a real-time speed-up. Command-line overrides of a mission
(``--clock``, ``--speed``) are applied to the file's data before it is validated. Errors a
user can cause (a bad mission, a port in use, a vehicle that never answers, a missing
optional extra) end in one line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING

from gcs.cli_parser import build_parser
from gcs.errors import (
    EXIT_BROKEN_PIPE,
    EXIT_USAGE,
    missing_extra,
)
from gcs.errors import fail as _fail

if TYPE_CHECKING:  # the mission modules load on demand: `formation --help` stays quick
    from gcs.mission.loading import MissionError
    from gcs.mission.schema import Mission



def _load(path: str, args: argparse.Namespace) -> Mission:
    """The mission as it will be flown: the command line's --clock / --speed applied to the
    file's data, then validated (gcs.run.missions)."""
    from gcs.run.missions import load_mission

    return load_mission(Path(path), getattr(args, "clock", None), getattr(args, "speed", None))


def _fail_all(exc: MissionError) -> int:
    """Every problem of a mission, each its own line; `EXIT_USAGE`."""
    for line in exc.lines:
        _fail(line)
    return EXIT_USAGE


def _sigterm_as_interrupt() -> None:
    def handler(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)


def cmd_run(args: argparse.Namespace, station_only: bool = False) -> int:
    from gcs.sitl.early import flies_vehicle_sim, started_early
    from gcs.sitl.forked import forking
    from mavwire.scheduling import collector_paused

    # the simulator loads its code while the station loads its own (gcs.sitl.early); the
    # station's start-up without the cyclic collector, on from the flight (Station.run)
    with (collector_paused(),
          started_early(not station_only and not forking() and flies_vehicle_sim(args.mission))):
        return _run(args, station_only)


def _run(args: argparse.Namespace, station_only: bool) -> int:
    from gcs.api import fly
    from gcs.mission.loading import MissionError
    from gcs.view import cli as live_cli
    from gcs.view.progress import ProgressLine

    duration = args.duration
    if duration is not None and not duration > 0:
        return _fail(f"--duration: expected > 0 s, got {duration:g}")
    if args.speed is not None and not args.speed > 0:
        return _fail(f"--speed: expected > 0, got {args.speed:g}")
    try:
        mission = _load(args.mission, args)
    except MissionError as exc:
        return _fail_all(exc)
    if station_only:
        spawned = [v.id for v in mission.vehicles if v.connection == "spawn"]
        if spawned:
            return _fail(
                f"{args.mission}: vehicles: gcs flies external vehicles only; "
                f"{spawned} have connection 'spawn' (use formation run)"
            )
    out = (
        Path(args.out)
        if args.out
        else Path("runs") / f"{mission.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    )
    progress = None if args.quiet else ProgressLine(duration or mission.duration)
    _sigterm_as_interrupt()
    try:
        live = live_cli.open_live(args, mission, out, duration or mission.duration)
    except live_cli.LiveError as exc:
        return _fail(str(exc))
    result = None
    try:
        result = fly(
            mission, out, clock=args.clock, speed=args.speed, duration=duration,
            progress=progress, connect_timeout=args.connect_timeout,
            px4=getattr(args, "px4", None), ardupilot=getattr(args, "ardupilot", None),
            live=live.publisher if live is not None else None,
        )  # fmt: skip
    finally:
        if live is not None:
            live_cli.close_live(live, result)
    if result.status == "refused":
        return _fail(f"{args.mission}: {result.reason}")
    if result.summary and not args.quiet:
        from gcs.view.results import expectation_lines, results_lines

        for line in (*results_lines(result.summary, args.verbose > 0),
                     *expectation_lines(result.summary.get("expectations", []))):
            print(line)
    if result.status in ("finished", "out_of_tolerance") and not args.no_figures:
        _maybe_plot(out, args.quiet)
    if result.status == "finished" and mission.expect is None:  # flown, judged by nothing
        print(f"finished ({result.reason}); record in {out}", file=sys.stderr)
    else:
        print(f"{result.status}: {result.reason}; record in {out}", file=sys.stderr)
    return result.exit_code


def _maybe_plot(out: Path, quiet: bool) -> None:
    """The figures when matplotlib is there: a run without the plot extra still flies."""
    import importlib.util

    if importlib.util.find_spec("matplotlib") is None:
        if not quiet:
            print("no figures: they need the plot extra: pip install 'formation-sitl[plot]'",
                  file=sys.stderr)
        return
    from gcs.view.plots import plot_run

    paths = plot_run(out)
    if not quiet:
        print(f"figures: {', '.join(p.name for p in paths)}", file=sys.stderr)


def cmd_check(args: argparse.Namespace) -> int:
    from gcs.mission.loading import MissionError
    from gcs.view.check_report import check_lines

    try:
        mission = _load(args.mission, args)
        lines = check_lines(mission)
    except MissionError as exc:
        return _fail_all(exc)
    except ValueError as exc:
        return _fail(str(exc))
    if args.quiet:  # the verdict, and what would go wrong
        lines = [lines[0]] + [line for line in lines if line.startswith("warning:")]
    for line in lines:
        print(line)
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    run_dir = Path(args.run_dir)
    if not (run_dir / "log.csv").is_file():
        return _fail(f"{run_dir}: not a run folder (no log.csv)")
    missing = missing_extra("plot", "plot", "matplotlib")
    if missing is not None:
        return missing
    from gcs.view.plots import plot_run

    for p in plot_run(run_dir):
        if not args.quiet:
            print(p)
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    import json

    from gcs.mission.schema import mission_json_schema

    print(json.dumps(mission_json_schema(), indent=2))
    return 0


def cmd_sim(argv: list[str]) -> int:
    """``formation sim ARGS`` is the simulator's command line run in this process's place
    (same pid, signals and exit code), named ``formation sim`` in its help: the station never
    imports the simulator."""
    code = "import sys; from vehicle_sim.cli import main; sys.exit(main(prog='formation sim'))"
    os.execv(sys.executable, [sys.executable, "-c", code, *argv])
    return EXIT_USAGE  # not reached


def cmd_compile(args: argparse.Namespace) -> int:
    from gcs.run import compile_ahead

    return compile_ahead.run(args)


def cmd_examples(args: argparse.Namespace) -> int:
    from gcs.examples import cli as examples_cli

    return examples_cli.run(args)


def cmd_bench(args: argparse.Namespace) -> int:
    from gcs.bench import chain as bench

    return bench.run(args)


def cmd_budget(args: argparse.Namespace) -> int:
    from gcs.campaign import budget as error_budget

    return error_budget.run(args)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["sim"]:
        return cmd_sim(argv[1:])
    if argv[:1] == ["campaign"]:
        from gcs.campaign import cli as campaign_cli

        return _guarded(lambda: campaign_cli.main(argv[1:]))
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command == "relay":
        from gcs.radio import cli as relay_cli

        return relay_cli.run(args)
    if args.command in ("view", "animate"):
        from gcs.view import cli as live_cli

        _sigterm_as_interrupt()
        try:
            return live_cli.run(args)
        except KeyboardInterrupt:
            return 130
    handlers: dict[str, Callable[[argparse.Namespace], int]] = {
        "run": cmd_run,
        "gcs": lambda a: cmd_run(a, station_only=True),
        "check": cmd_check,
        "plot": cmd_plot,
        "schema": cmd_schema,
        "bench": cmd_bench,
        "compile": cmd_compile,
        "budget": cmd_budget,
        "examples": cmd_examples,
    }
    return _guarded(lambda: handlers[args.command](args))


def _guarded(command: Callable[[], int]) -> int:
    """Run a command: Ctrl-C is exit 130, a reader that went away a quiet stop."""
    try:
        code = command()
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
        return code
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # The reader went away (`formation check MISSION | head`): stop quietly, as a
        # command killed by SIGPIPE would, and keep Python's exit flush from failing again.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE


if __name__ == "__main__":
    raise SystemExit(main())
