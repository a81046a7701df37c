"""The `formation` command: run, check, plot, view, animate, sim, gcs, schema, relay, bench,
budget, campaign, examples.

Errors a user can cause (a bad mission, a port in use, a vehicle that never answers) end in
one line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING

import numpy as np

from gcs.errors import EXIT_BROKEN_PIPE, EXIT_USAGE
from gcs.errors import fail as _fail

if TYPE_CHECKING:  # the mission modules load on demand: `formation --help` stays quick
    from gcs.mission.schema import Mission



def _load(path: str) -> Mission:
    from gcs.run.missions import load_mission

    return load_mission(Path(path))


def _sigterm_as_interrupt() -> None:
    def handler(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)


def cmd_run(args: argparse.Namespace, station_only: bool = False) -> int:
    from gcs.api import fly
    from gcs.mission.loading import MissionError
    from gcs.view import cli as live_cli
    from gcs.view.progress import ProgressLine

    try:
        mission = _load(args.mission)
    except MissionError as exc:
        return _fail(str(exc))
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
    duration = args.duration
    if duration is not None and not duration > 0:
        return _fail(f"--duration: expected > 0 s, got {duration:g}")
    if args.speed is not None and not args.speed > 0:
        return _fail(f"--speed: expected > 0, got {args.speed:g}")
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
        _print_summary(result.summary)
    if result.status in ("finished", "out_of_tolerance") and not args.no_figures:
        _maybe_plot(out, args.quiet)
    print(f"{result.status}: {result.reason}; record in {out}", file=sys.stderr)
    return result.exit_code


def _print_summary(summary: dict) -> None:
    agents = summary.get("per_agent", {})
    print(f"{'agent':>6} {'role':>8} {'t<5cm s':>8} {'t<1cm s':>8} {'rms mm':>9} {'max mm':>9}")
    for aid, a in agents.items():

        def fmt(v: float | None, spec: str) -> str:
            return "-" if v is None else format(v, spec)

        print(
            f"{aid:>6} {a.get('role', ''):>8} {fmt(a.get('convergence_time_5cm_s'), '8.2f')} "
            f"{fmt(a.get('convergence_time_1cm_s'), '8.2f')} "
            f"{fmt(a.get('rms_error_mm'), '9.3f')} {fmt(a.get('max_error_mm'), '9.3f')}"
        )
    for e in summary.get("expectations", []):
        measured = "-" if e["measured"] is None else f"{e['measured']:.3f}"
        sign = ">=" if e["expectation"] == "min_separation_m" else "<="
        print(
            f"expect {e['expectation']} {sign} {e['bound']:g} {e['unit']}: measured {measured} "
            f"{e['unit']} ({'ok' if e['pass'] else 'VIOLATED'})"
        )


def _maybe_plot(out: Path, quiet: bool) -> None:
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return
    from gcs.view.plots import plot_run

    paths = plot_run(out)
    if not quiet:
        print(f"figures: {', '.join(p.name for p in paths)}", file=sys.stderr)


def cmd_check(args: argparse.Namespace) -> int:
    from gcs.control.stability import check_stability
    from gcs.mission.loading import MissionError

    try:
        mission = _load(args.mission)
        graph = mission.graph()
        gains = [mission.gains_for(i)[0] for i in graph.vertices]
        eig = check_stability(graph, gains)
    except (MissionError, ValueError) as exc:
        return _fail(str(exc))
    print(f"mission {mission.name}: {len(mission.vehicles)} vehicles, leader {graph.leader}")
    print(
        f"trajectory: {mission.trajectory.kind}, duration {mission.duration:g} s, "
        f"{mission.rate_hz:g} Hz, mapping {mission.mapping}, clock {mission.clock.mode}"
    )
    print(
        "formation graph (edge j -> i: agent i follows j, label c_ji in the leader's yaw "
        "frame, ENU m):"
    )
    for (j, i), c in sorted(graph.labels.items()):
        print(f"  {j} -> {i}: [{c[0]:+.4f}, {c[1]:+.4f}, {c[2]:+.4f}]")
    print("Laplacian (8):")
    for row in graph.laplacian():
        print("  " + " ".join(f"{v:+.0f}" for v in row))
    print("gains (position kp, kd, ki per axis; attitude kp, kd roll/pitch/yaw):")
    integrals = 0
    for i in graph.vertices:
        pos, akp, akd = mission.gains_for(i)
        integral = ""
        if np.any(pos.ki > 0.0):
            integrals += int(np.count_nonzero(pos.ki))
            integral = f" (clamp {_vec(pos.limit)} m/s^2, zone {_vec(pos.zone)} m)"
        print(
            f"  agent {i}: kp {_vec(pos.kp)} kd {_vec(pos.kd)} ki {_vec(pos.ki)}{integral}  "
            f"attitude kp {_vec(akp)} kd {_vec(akd)}"
        )
    uniq = np.unique(np.round(eig, 6))
    states = f", {integrals} of them integral states" if integrals else ""
    print(
        f"closed-loop eigenvalues of M (43)-(45), {len(eig)} in all{states}, distinct: "
        + ", ".join(f"{z.real:+.4f}{z.imag:+.4f}j" for z in uniq)
    )
    print(f"stable: max real part {eig.real.max():+.4f} < 0")
    sf = mission.safety
    order = sf.promotion_order or [i for i in mission.ids if i != mission.leader]
    fence = sf.geofence
    print(f"on loss: a vehicle silent {sf.vehicle_timeout_s:g} s is lost; leader loss "
          f"{sf.leader_loss}" + (f" (order {', '.join(map(str, order))})"
                                 if sf.leader_loss == "promote" else "")
          + "; min separation " + (f"{sf.min_separation_m:g} m" if sf.min_separation_m
                                   else "not enforced")
          + "; geofence " + (f"{list(fence.min)} to {list(fence.max)} m" if fence else "none")
          + (f" (looking {sf.stop_horizon_s:g} s ahead)"
             if sf.min_separation_m or fence else ""))
    return 0


def _vec(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:g}" for x in np.asarray(v, dtype=float)) + "]"


def cmd_plot(args: argparse.Namespace) -> int:
    run_dir = Path(args.run_dir)
    if not (run_dir / "log.csv").is_file():
        return _fail(f"{run_dir}: not a run folder (no log.csv)")
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return _fail("plotting needs matplotlib: pip install 'formation-sitl[plot]'")
    from gcs.view.plots import plot_run

    for p in plot_run(run_dir):
        print(p)
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    from gcs.mission.schema import mission_json_schema

    print(json.dumps(mission_json_schema(), indent=2))
    return 0


def _run_options(p: argparse.ArgumentParser) -> None:
    from gcs.view import cli as live_cli

    p.add_argument("mission", help="mission YAML file")
    p.add_argument("--out", help="run folder (default runs/<name>-<time>)")
    p.add_argument("--clock", choices=["realtime", "lockstep"], help="override the mission clock")
    p.add_argument("--speed", type=float, help="realtime speed-up factor of the vehicles")
    p.add_argument("--duration", type=float, help="override the flight duration, s")
    p.add_argument("--quiet", action="store_true", help="no progress, no summary table")
    p.add_argument("--px4", metavar="PATH",
                   help="PX4 SITL folder (bin/px4, etc/) for vehicle.simulator px4 "
                   "(default: $PX4_SITL, then the mission's vehicle.px4)")
    p.add_argument("--no-figures", action="store_true",
                   help="skip the figures (draw them later with formation plot RUN_DIR)")
    p.add_argument("--connect-timeout", type=float, default=10.0,
                   help="wall s to wait for every vehicle's heartbeat (default 10)")
    live_cli.add_live_options(p)


def cmd_sim(argv: list[str]) -> int:
    """``formation sim ARGS`` is ``python -m vehicle_sim ARGS``, run in this process's place
    (same pid, signals and exit code): the station never imports the simulator."""
    os.execv(sys.executable, [sys.executable, "-m", "vehicle_sim", *argv])
    return EXIT_USAGE  # not reached


def cmd_examples(args: argparse.Namespace) -> int:
    from gcs.examples import cli as examples_cli

    return examples_cli.run(args)


def cmd_bench(args: argparse.Namespace) -> int:
    from gcs.bench import chain as bench

    return bench.run(args)


def cmd_budget(args: argparse.Namespace) -> int:
    from gcs.campaign import budget as error_budget

    return error_budget.run(args)


def build_parser() -> argparse.ArgumentParser:
    from gcs.radio import cli as relay_cli
    from gcs.view import cli as live_cli

    parser = argparse.ArgumentParser(prog="formation", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="spawn vehicles, fly a mission, write its record")
    _run_options(p)
    p.add_argument("--ardupilot", metavar="PATH",
                   help="ArduCopter SITL binary for vehicle.simulator ardupilot "
                   "(default $ARDUPILOT_SITL, then the mission's vehicle.binary)")
    _run_options(sub.add_parser("gcs", help="station only, against vehicles already running"))
    p = sub.add_parser("check", help="validate a mission; print graph, gains, eigenvalues")
    p.add_argument("mission")
    p = sub.add_parser("plot", help="the paper's figures from a run folder")
    p.add_argument("run_dir")
    live_cli.add_commands(sub)
    sub.add_parser("schema", help="print the mission JSON Schema (for editors)")
    sub.add_parser("campaign", add_help=False,
                   help="fly a mission many times with fields varied, on Dask "
                   "(campaign --help)")
    sub.add_parser("sim", add_help=False,
                   help="simulated PX4-like vehicles (python -m vehicle_sim; sim --help)")
    relay_cli.add_arguments(
        sub.add_parser("relay", help="a lossy, late UDP link in front of a MAVLink endpoint")
    )
    from gcs.bench import chain as bench

    bench.add_arguments(sub.add_parser("bench", help="speed of the whole chain: table + JSON"))
    from gcs.campaign import budget as error_budget

    error_budget.add_arguments(sub.add_parser(
        "budget", help="error budget: the mission in each effect of the simulated world"))
    from gcs.examples import cli as examples_cli

    examples_cli.add_arguments(sub.add_parser(
        "examples", help="the shipped missions and campaigns: list them, or --copy DIR"))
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
    handlers = {
        "run": cmd_run,
        "gcs": lambda a: cmd_run(a, station_only=True),
        "check": cmd_check,
        "plot": cmd_plot,
        "schema": cmd_schema,
        "bench": cmd_bench,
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
