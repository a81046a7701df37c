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
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING

from gcs.errors import (
    EXIT_BROKEN_PIPE,
    EXIT_CODES_HELP,
    EXIT_USAGE,
    OneLineParser,
    missing_extra,
)
from gcs.errors import fail as _fail

if TYPE_CHECKING:  # the mission modules load on demand: `formation --help` stays quick
    from gcs.mission.loading import MissionError
    from gcs.mission.schema import Mission

DESCRIPTION = ("Formation flight of quad-rotors over MAVLink: fly a mission against simulated "
               "or external vehicles, check one, and look at its record.")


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

    # the simulator loads its code while the station loads its own (gcs.sitl.early)
    with started_early(not station_only and not forking() and flies_vehicle_sim(args.mission)):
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


def verbosity(p: argparse.ArgumentParser, quiet: str = "say less: errors and the outcome",
              verbose: str = "say more") -> None:
    """``-q`` / ``--quiet`` and ``-v`` / ``--verbose`` (repeatable), on every command."""
    p.add_argument("-q", "--quiet", action="store_true", help=quiet)
    p.add_argument("-v", "--verbose", action="count", default=0, help=verbose)


def no_figures(p: argparse.ArgumentParser, what: str, *old: str) -> None:
    """``--no-figures``, with the command's old spellings kept working (hidden)."""
    p.add_argument("--no-figures", action="store_true", help=what)
    for name in old:
        p.add_argument(name, dest="no_figures", action="store_true", help=argparse.SUPPRESS)


def _parser(sub: argparse._SubParsersAction, name: str, summary: str,
            description: str) -> argparse.ArgumentParser:
    return sub.add_parser(name, help=summary, description=description, epilog=EXIT_CODES_HELP)


def _run_options(p: argparse.ArgumentParser, spawns: bool) -> None:
    from gcs.view import cli as live_cli

    p.add_argument("mission", help="mission YAML file (formation schema: its keys)")
    p.add_argument("--out", help="run folder (default runs/<name>-<time>)")
    p.add_argument("--clock", choices=["realtime", "lockstep"],
                   help="override the mission's clock (before the mission is validated)")
    p.add_argument("--speed", type=float,
                   help="real-time speed-up of the vehicles, sim s per wall s (overrides "
                   "clock.speed)")
    p.add_argument("--duration", type=float,
                   help="fly this long, s (the expectations keep the planned flight's span)")
    verbosity(p, "no progress, no results table", "also the whole flight's max and the final "
              "error per agent")
    if spawns:
        p.add_argument("--px4", metavar="PATH",
                       help="PX4 SITL folder (bin/px4, etc/) for vehicle.simulator px4 "
                       "(default: $PX4_SITL, then the mission's vehicle.px4)")
        p.add_argument("--ardupilot", metavar="PATH",
                       help="ArduCopter SITL binary for vehicle.simulator ardupilot "
                       "(default $ARDUPILOT_SITL, then the mission's vehicle.binary)")
    no_figures(p, "skip the figures (draw them later with formation plot RUN_DIR)")
    p.add_argument("--connect-timeout", type=float, default=10.0,
                   help="wall s to wait for every vehicle's heartbeat (default 10)")
    live_cli.add_live_options(p)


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


def version() -> str:
    """``formation <version>``, with the commit when run from a git checkout."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed

    try:
        number = installed("formation-sitl")
    except PackageNotFoundError:
        number = "unknown"
    root = Path(__file__).resolve().parents[1]
    if not (root / ".git").exists():
        return f"formation {number}"
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return f"formation {number}" + (f" ({commit})" if commit else "")


class _Version(argparse.Action):
    """``--version``: computed only when asked (a git call)."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: object, option_string: str | None = None) -> None:
        print(version())
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    # the commands' options only: their modules load when they run
    from gcs.bench import chain_options as bench
    from gcs.campaign import budget_rows as error_budget
    from gcs.radio import cli as relay_cli
    from gcs.view import cli as live_cli

    parser = OneLineParser(prog="formation", description=DESCRIPTION, epilog=EXIT_CODES_HELP)
    parser.add_argument("--version", action=_Version, nargs=0,
                        help="the version (and git commit in a checkout)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _run_options(_parser(sub, "run", "spawn vehicles, fly a mission, write its record",
                         "Start the mission's simulated vehicles, fly the formation, write "
                         "the run folder and print the results table."), spawns=True)
    _run_options(_parser(sub, "gcs", "station only, against vehicles already running",
                         "Fly a mission whose vehicles are all external (a connection string "
                         "each): the station alone, nothing spawned."), spawns=False)
    p = _parser(sub, "check", "validate a mission; what it will do and how it is judged",
                "Validate a mission (every problem at once) and print its graph, Laplacian, "
                "gains and eigenvalues, each agent's slot at t = 0 and its start's distance "
                "to it, and the window and bounds the run will be judged by.")
    p.add_argument("mission", help="mission YAML file")
    p.add_argument("--clock", choices=["realtime", "lockstep"],
                   help="check it as flown on this clock")
    verbosity(p, "only the first line and the warnings")
    p = _parser(sub, "plot", "the paper's figures from a run folder",
                "Draw the paper's figures (PNG) into a run folder; needs the plot extra.")
    p.add_argument("run_dir", help="a run folder (formation run --out)")
    verbosity(p, "do not list the figures")
    live_cli.add_commands(sub, EXIT_CODES_HELP)
    verbosity(_parser(sub, "schema", "print the mission JSON Schema (for editors)",
                      "Print the JSON Schema of mission files, for an editor's completion."))
    sub.add_parser("campaign", add_help=False,
                   help="fly a mission many times with fields varied, on Dask "
                   "(campaign --help)")
    sub.add_parser("sim", add_help=False,
                   help="simulated PX4-like vehicles (python -m vehicle_sim; sim --help)")
    p = _parser(sub, "relay", "a lossy, late UDP link in front of a MAVLink endpoint",
                "The simulated radio between any UDP MAVLink peers: loss, delay, jitter, "
                "duplication, reordering, bandwidth, outages; counters as JSON on exit.")
    relay_cli.add_arguments(p)
    verbosity(p, "no start-up line")
    verbosity(_parser(sub, "compile", "compile the station's and the simulator's code once",
                      "Compile the station's and the simulator's code into their on-disk "
                      "caches (once after installing: otherwise the first flight does it)."),
              "no lines, only the exit code")
    p = _parser(sub, "bench", "speed of the whole chain: table + JSON",
                "How fast the whole chain flies (lockstep, real time, the codec): a table, "
                "and bench.json in --out.")
    bench.add_arguments(p)
    verbosity(p)
    p = _parser(sub, "budget", "error budget: the mission in each effect of the simulated world",
                "Fly the mission once per effect of the simulated world (drag, wind, "
                "turbulence, motors, sensors) and print what each costs the formation; on "
                "PX4 SIH, once per suspect (type_mask, drag, hover thrust, prediction, IMU "
                "rate, EKF noise, height source, motion capture), per axis against its truth.")
    error_budget.add_arguments(p)
    verbosity(p, "no line per row flown")
    from gcs.examples import cli as examples_cli

    p = _parser(sub, "examples", "the shipped missions and campaigns: list them, or --copy DIR",
                "The missions and campaigns that ship with the package: list them, or copy "
                "them to a folder to edit and fly.")
    examples_cli.add_arguments(p)
    return parser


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
