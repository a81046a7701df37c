"""Command line of the simulator: ``python -m vehicle_sim`` and ``formation sim``.

Vehicle i (0-based) is sysid ``sysid_base + i`` (or the i-th of ``--sysids``), listens on
host:(listen_base + i) and sends to host:(target_base + i), as PX4 SITL multi-vehicle does.
As PX4 SITL's GCS link, every vehicle also sends to host:14550 (``--gcs-port``, 0 = off; off
by default in lockstep) from a socket of its own, so QGroundControl or MAVProxy
(``udpin:<host>:14550``) watch the fleet a station flies, and are answered. Mistakes a user
can make end in one line on stderr and exit code 2.

Readiness (``--ready-fd FD``): once every socket is bound, the compiled code is loaded and the
signal handlers are in place, the simulator writes the line ``ready`` to file descriptor FD
and closes it; from then on it answers. If it cannot start it exits with its one error line
on stderr and FD is closed having received nothing (the reader sees end of file). A parent
passes the write end of a pipe (``subprocess.Popen(..., pass_fds=[w])``) and waits for the
line: `gcs.sitl.vehicle_sim.start_simulator` does, for ``formation run`` and the tests alike.

Started before its options are known (``--args-fd FD``), it loads its code and then reads
them from FD (`gcs.sitl.early`: ``formation run`` starts it while the station loads).

Values that start with a minus sign (``--spawn -1,2,0,0``, ``--home -33.9,151.2,20``) are
read as values, not as options.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import math
import os
import re
import sys
from collections.abc import Sequence
from typing import NoReturn

import yaml

from mavwire.signing import key_from_text
from vehicle_sim.compile_ahead import compile_kernels
from vehicle_sim.errors import UsageError
from vehicle_sim.origins import DEFAULT_HOME
from vehicle_sim.server import Simulation
from vehicle_sim.sim_config import SimConfig
from vehicle_sim.world import parse_world

EXIT_USAGE = 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The simulator's options (shared with ``formation sim``)."""
    parser.add_argument("--count", type=int, default=1, help="number of vehicles (default 1)")
    parser.add_argument("--sysid-base", type=int, default=1,
                        help="MAVLink system id of the first vehicle (default 1)")
    parser.add_argument("--sysids", default=None,
                        help="explicit comma-separated system ids, one per vehicle")
    parser.add_argument("--host", default="127.0.0.1", help="address to bind and send to")
    parser.add_argument("--listen-base", type=int, default=14580,
                        help="UDP port vehicle 0 listens on; vehicle i uses base + i")
    parser.add_argument("--target-base", type=int, default=14540,
                        help="UDP port vehicle 0 sends to; vehicle i uses base + i")
    parser.add_argument("--gcs-port", type=int, default=None, metavar="PORT",
                        help="every vehicle also sends its MAVLink to host:PORT, for "
                             "QGroundControl or MAVProxy, and answers it (PX4 SITL's GCS link; "
                             "default 14550 in real time, off in lockstep; 0 = off)")
    parser.add_argument("--gcs-listen-base", type=int, default=0, metavar="PORT",
                        help="port vehicle i's ground-control socket binds, PORT + i (PX4 "
                             "SITL: 18570); default: any free port")
    parser.add_argument("--spawn", default=None,
                        help="'north,east,down,yaw_deg;...' per vehicle, NED m and deg from home")
    parser.add_argument("--spawn-file", default=None,
                        help="YAML list of {north, east, down, yaw_deg} per vehicle")
    parser.add_argument("--home", default=None,
                        help="lat,lon,alt of home (deg, deg, m); default PX4's "
                             f"{DEFAULT_HOME[0]},{DEFAULT_HOME[1]},{DEFAULT_HOME[2]}")
    parser.add_argument("--distinct-origins", action="store_true",
                        help="each vehicle's local origin is the point under its spawn position")
    parser.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                        help="set a parameter on every vehicle at boot (repeatable)")
    parser.add_argument("--airframe", default="paper",
                        help="simulated airframe: paper (default, 0.42 kg), crazyflie, x500")
    parser.add_argument("--world", default=None, metavar="JSON",
                        help="wind, drag, motors, sensors and seed as one JSON object "
                             "(vehicle_sim.world); default: none of them")
    parser.add_argument("--physics-rate", type=int, default=500, help="physics rate, Hz")
    parser.add_argument("--clock", choices=("realtime", "lockstep"), default="realtime",
                        help="realtime (with --speed) or lockstep (SYSTEM_TIME grants)")
    parser.add_argument("--speed", type=float, default=1.0,
                        help="realtime speed-up factor (vehicle time / wall time)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no start-up line")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="also one start-up line per vehicle (sysid, ports)")
    parser.add_argument("--ready-fd", type=int, default=None, metavar="FD",
                        help="write 'ready' to this file descriptor once answering, then "
                             "close it (nothing is written if the start fails)")
    parser.add_argument("--signing-key", default=None, metavar="KEY",
                        help="MAVLink 2 signing: 64 hex digits, or a passphrase (its SHA-256)")
    parser.add_argument("--signing-key-env", default=None, metavar="NAME",
                        help="MAVLink 2 signing: the key from environment variable NAME")
    parser.add_argument("--args-fd", type=int, default=None, metavar="FD",
                        help="load the code first, then read this start's options from this "
                             "file descriptor: one line of JSON, {\"argv\": [...], \"env\": "
                             "{...}} (a simulator started before its options are known)")
    parser.add_argument("--compile", action="store_true",
                        help="compile the simulator's code into its on-disk cache and exit "
                             "(what a first start does, about 10 s on two cores; run once after "
                             "installing)")


def _floats(text: str, count: int, what: str) -> list[float]:
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise UsageError(f"{what}: expected {count} comma-separated numbers, got {text!r}")
    return values


def _spawn(args: argparse.Namespace) -> list[tuple[float, float, float, float]]:
    if args.spawn and args.spawn_file:
        raise UsageError("--spawn and --spawn-file: give one of them")
    poses: list[tuple[float, float, float, float]] = []
    if args.spawn:
        for k, item in enumerate(p for p in args.spawn.split(";") if p.strip()):
            n, e, d, y = _floats(item, 4, f"--spawn entry {k + 1} (north,east,down,yaw_deg)")
            poses.append((n, e, d, y))
    elif args.spawn_file:
        try:
            with open(args.spawn_file, encoding="utf-8") as f:
                data = yaml.safe_load(f)
        except (OSError, yaml.YAMLError) as e:
            raise UsageError(f"--spawn-file {args.spawn_file}: {e}") from None
        if not isinstance(data, list):
            raise UsageError(f"{args.spawn_file}: expected a list of poses")
        for k, item in enumerate(data):
            where = f"{args.spawn_file}: entry {k + 1}"
            if not isinstance(item, dict):
                raise UsageError(f"{where}: expected a mapping with north, east, down, yaw_deg")
            try:
                pose = tuple(float(item.get(key, 0.0)) for key in
                             ("north", "east", "down", "yaw_deg"))
            except (TypeError, ValueError):
                raise UsageError(f"{where}: north, east, down, yaw_deg must be numbers") from None
            extra = set(item) - {"north", "east", "down", "yaw_deg"}
            if extra:
                raise UsageError(f"{where}: unknown field {sorted(extra)[0]!r}")
            poses.append(pose)  # type: ignore[arg-type]
    else:
        return []
    if len(poses) != args.count:
        raise UsageError(f"spawn poses: expected {args.count} (--count), got {len(poses)}")
    return poses


def _params(items: Sequence[str]) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in items:
        name, _, value = item.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = math.nan
        if not name.strip() or not math.isfinite(number):
            raise UsageError(f"--param {item!r}: expected NAME=VALUE with a number")
        out[name.strip()] = number
    return out


def signing_key(text: str | None, env: str | None = None) -> bytes | None:
    """32-byte secret from 64 hex digits, else the SHA-256 of the passphrase (as MAVProxy):
    from --signing-key, or from the environment variable --signing-key-env names (which keeps
    the key off the command line, where other users of the machine can read it)."""
    if env is not None:
        if text is not None:
            raise UsageError("--signing-key and --signing-key-env: give one of them")
        text = os.environ.get(env)
        if text is None:
            raise UsageError(f"--signing-key-env: the environment has no {env}")
        option = f"--signing-key-env {env}"
    else:
        option = "--signing-key"
    if text is None:
        return None
    try:
        return key_from_text(text)
    except ValueError as exc:
        raise UsageError(f"{option}: {exc}") from None


def config_from_args(args: argparse.Namespace) -> SimConfig:
    """Validated configuration; raises UsageError with a one-line message."""
    if args.count < 1:
        raise UsageError(f"--count: expected at least 1 vehicle, got {args.count}")
    if args.sysids:
        try:
            sysids = [int(s) for s in args.sysids.split(",")]
        except ValueError:
            raise UsageError(f"--sysids: expected comma-separated integers, got "
                             f"{args.sysids!r}") from None
        if len(sysids) != args.count:
            raise UsageError(f"--sysids: expected {args.count} ids (--count), got {len(sysids)}")
    else:
        sysids = [args.sysid_base + i for i in range(args.count)]
    if not all(1 <= s <= 254 for s in sysids) or len(set(sysids)) != len(sysids):
        raise UsageError(f"system ids: expected distinct values in 1..254, got {sysids}")
    for opt, base in (("--listen-base", args.listen_base), ("--target-base", args.target_base)):
        if not base >= 1 or base + args.count - 1 > 65535:
            raise UsageError(f"{opt}: ports {base}..{base + args.count - 1} are not all valid")
    if args.gcs_port is not None and not 0 <= args.gcs_port <= 65535:
        raise UsageError(f"--gcs-port: expected a UDP port (0 = off), got {args.gcs_port}")
    gcs_base = args.gcs_listen_base
    if gcs_base and (gcs_base < 1 or gcs_base + args.count - 1 > 65535):
        raise UsageError(f"--gcs-listen-base: ports {gcs_base}..{gcs_base + args.count - 1} "
                         "are not all valid")
    home = tuple(_floats(args.home, 3, "--home (lat,lon,alt)")) if args.home else DEFAULT_HOME
    if not (-90 <= home[0] <= 90 and -180 <= home[1] <= 180):
        raise UsageError(f"--home: latitude/longitude out of range: {home}")
    if args.physics_rate < 50:
        raise UsageError(f"--physics-rate: expected at least 50 Hz, got {args.physics_rate}")
    if not args.speed > 0:
        raise UsageError(f"--speed: expected a positive factor, got {args.speed}")
    return SimConfig(
        count=args.count, sysids=sysids, host=args.host, listen_base=args.listen_base,
        target_base=args.target_base, spawn=_spawn(args), home=home,  # type: ignore[arg-type]
        distinct_origins=args.distinct_origins, params=_params(args.param),
        physics_rate=args.physics_rate, clock=args.clock, speed=args.speed, quiet=args.quiet,
        signing_key=signing_key(args.signing_key, args.signing_key_env),
        gcs_port=args.gcs_port, gcs_listen_base=gcs_base, airframe=args.airframe,
        world=parse_world(args.world),
    )


def _signal_ready(fd: int) -> None:
    """The readiness line on ``fd`` (module docstring); a parent that went away is no error."""
    try:
        os.write(fd, b"ready\n")
    except OSError:
        pass
    finally:
        with contextlib.suppress(OSError):
            os.close(fd)


#: Options whose values may start with a minus sign (coordinates, NED poses).
SIGNED_VALUE_OPTIONS = frozenset({"--spawn", "--home"})
_SIGNED_VALUE = re.compile(r"^-[\d.]")


def join_signed_values(argv: Sequence[str], options: frozenset[str] = SIGNED_VALUE_OPTIONS
                       ) -> list[str]:
    """``--spawn -1,2,0,0`` as ``--spawn=-1,2,0,0``: argparse takes a value that starts with
    '-' and is not a plain number for an option, and refuses it."""
    out: list[str] = []
    items = list(argv)
    k = 0
    while k < len(items):
        item = items[k]
        if item in options and k + 1 < len(items) and _SIGNED_VALUE.match(items[k + 1]):
            out.append(f"{item}={items[k + 1]}")
            k += 2
            continue
        out.append(item)
        k += 1
    return out


def run(args: argparse.Namespace) -> int:
    """Run the simulator until SIGINT/SIGTERM; 0 on a clean stop, 2 on a usage error."""
    if args.compile:
        taken = compile_kernels()
        if not args.quiet:
            print(f"vehicle_sim: compiled code cached ({taken:.1f} s)", flush=True)
        return 0
    try:
        config = config_from_args(args)
        sim = Simulation(config)
        sim.open()
    except UsageError as e:
        print(f"vehicle_sim: {e}", file=sys.stderr)
        return EXIT_USAGE
    sim.install_signal_handlers()
    if args.ready_fd is not None:
        _signal_ready(args.ready_fd)
    if not config.quiet:
        last = config.count - 1
        print(f"vehicle_sim: {config.count} vehicles ready, {config.clock} clock, listening "
              f"{config.host}:{config.listen_base}..{config.listen_base + last}, sending to "
              f"{config.target_base}..{config.target_base + last}", flush=True)
        for k, sysid in enumerate(config.sysids if getattr(args, "verbose", 0) else []):
            print(f"vehicle_sim: vehicle {sysid}: listening {config.host}:"
                  f"{config.listen_base + k}, sending to {config.target_base + k}", flush=True)
    if not gc.isenabled():
        # `python -m vehicle_sim` starts with the collector off (vehicle_sim/__main__.py): on
        # from here, the start-up's objects frozen out of its passes (a real-time run then
        # collects and freezes once more: `clock.prepare_realtime`)
        gc.freeze()
        gc.enable()
    try:
        sim.run()
    finally:
        summary = sim.rejected_summary()
        sim.close()
    print(summary, file=sys.stderr, flush=True)
    return 0


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit code 2, as for every usage error
        self.exit(EXIT_USAGE, f"vehicle_sim: {message}\n")


EPILOG = ("exit codes: 0 stopped cleanly (SIGINT, SIGTERM); 2 input refused (one line on "
          "stderr)")


def main(argv: Sequence[str] | None = None, prog: str = "python -m vehicle_sim") -> int:
    """The simulator's command line; ``prog``: its name in the help and errors (``formation
    sim`` when run by the formation command)."""
    parser = _Parser(prog=prog, epilog=EPILOG,
                     description="Simulated PX4-like quad-rotors speaking MAVLink over UDP.")
    add_arguments(parser)
    args = parser.parse_args(join_signed_values(sys.argv[1:] if argv is None else argv))
    if args.args_fd is not None:
        return _run_when_told(args.args_fd, prog)
    return run(args)


def _run_when_told(fd: int, prog: str) -> int:
    """``--args-fd``: the compiled code of a fleet loaded (`compile_kernels` for three
    vehicles, as a start of two or more loads it; a lone vehicle's loads after its options,
    and a first start compiles no more than it needs), then the options and environment read
    from ``fd`` and run; nothing read (the starter closed it unused): exit 0."""
    try:
        pipe = os.fdopen(fd, encoding="utf-8")
    except OSError as e:
        print(f"vehicle_sim: --args-fd {fd}: {e.strerror}", file=sys.stderr)
        return EXIT_USAGE
    compile_kernels(counts=(3,), both_forms=False)  # a fleet with world or PX4: at its start
    with pipe:
        line = pipe.readline()
    if not line:
        return 0
    try:
        told = json.loads(line)
        argv, env = list(told["argv"]), dict(told["env"])
    except (ValueError, TypeError, KeyError):
        print(f"vehicle_sim: --args-fd {fd}: expected one line of JSON "
              '{"argv": [...], "env": {...}}', file=sys.stderr)
        return EXIT_USAGE
    os.environ.update(env)
    return main(argv, prog)
