"""The `formation` command line's options: every subcommand's arguments and help
(`build_parser`), and ``--version``. Only the options: each command's module loads when it
runs (`gcs.cli`), so parsing is quick and loads neither the missions nor numpy.
"""

from __future__ import annotations

import argparse

from gcs.errors import EXIT_CODES_HELP, OneLineParser

__all__ = ["build_parser", "no_figures", "verbosity", "version"]

DESCRIPTION = ("Formation flight of quad-rotors over MAVLink: fly a mission against simulated "
               "or external vehicles, check one, and look at its record.")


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


def version() -> str:
    """``formation <version>``, with the commit when run from a git checkout
    (`gcs.record.provenance.software`, what summary.json records)."""
    from gcs.record.provenance import software

    found = software()
    commit = found["commit"]
    return f"formation {found['version'] or 'unknown'}" + (f" ({commit[:7]})" if commit else "")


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
