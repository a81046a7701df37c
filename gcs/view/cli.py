"""The command line of the live view and the animation: ``--live`` / ``--port`` of
``formation run`` and ``formation gcs``, ``formation view RUN_DIR`` (replay a record in the
page) and ``formation animate RUN_DIR`` (MP4 or GIF).

Old spellings keep working, hidden from the help: ``--live-port`` (now ``--port``), and
animate's ``--speed`` (now ``--playback``; it warns) and ``--out FILE`` (``--out`` is a folder
now; a name ending in .mp4 or .gif is still taken as the file to write)."""

from __future__ import annotations

import argparse
import sys
import threading
import webbrowser
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gcs.errors import fail, missing_extra

if TYPE_CHECKING:
    from gcs.mission.schema import Mission
    from gcs.run.fly import RunResult
    from gcs.view.live import LiveServer


class LiveError(Exception):
    """The live view cannot start; str() is one line for the user."""


def _port(text: str) -> int:
    port = int(text)
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"expected a TCP port 0-65535, got {port}")
    return port


def add_live_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--live", action="store_true",
                   help="serve a live view of the flight on 127.0.0.1 (URL printed)")
    p.add_argument("--port", type=_port, default=0,
                   help="port of the live view (default: any free one)")
    p.add_argument("--live-port", dest="port", type=_port, default=argparse.SUPPRESS,
                   help=argparse.SUPPRESS)  # the old name of --port


def open_live(args: argparse.Namespace, mission: Mission, out: Path,
              duration: float) -> LiveServer | None:
    """The live view's server, started, its URL printed; None without --live."""
    if not getattr(args, "live", False):
        return None
    from gcs.view.live import LiveServer
    from gcs.view.live_scene import scene_of

    try:
        server = LiveServer(scene_of(mission, duration, "live"), args.port,
                            events_path=out / "events.log")
    except OSError as exc:
        raise LiveError(f"--port {args.port}: cannot listen on 127.0.0.1 "
                        f"({exc.strerror or exc})") from None
    server.start()
    server.status("connecting")
    print(f"live view: {server.url}", file=sys.stderr, flush=True)
    return server


def close_live(server: LiveServer, result: RunResult | None) -> None:
    """The run's end on the page (status, reason, expectations), then the server stops."""
    if result is None:
        server.status("interrupted")
    else:
        server.status(result.status, result.reason,
                      expectations=result.summary.get("expectations", []))
    server.close()


def _run_dir(text: str) -> Path:
    run_dir = Path(text)
    for name in ("log.csv", "mission.yaml"):
        if not (run_dir / name).is_file():
            raise LiveError(f"{run_dir}: not a run folder (no {name})")
    return run_dir


def cmd_view(args: argparse.Namespace) -> int:
    """Serve the replay page of a run folder until interrupted."""
    from gcs.mission.loading import MissionError
    from gcs.view.live import LiveServer
    from gcs.view.live_scene import record_payload, scene_of_run

    run_dir = _run_dir(args.run_dir)
    try:
        scene = scene_of_run(run_dir)
    except MissionError as exc:
        raise LiveError(str(exc)) from None
    payload = record_payload(run_dir).encode()
    try:
        server = LiveServer(scene, args.port, record=lambda: payload)
    except OSError as exc:
        raise LiveError(f"--port {args.port}: cannot listen on 127.0.0.1 "
                        f"({exc.strerror or exc})") from None
    server.start()
    print(f"replay of {run_dir}: {server.url}  (Ctrl-C to stop)", file=sys.stderr, flush=True)
    if args.open:
        webbrowser.open(server.url)
    try:
        threading.Event().wait()
    finally:
        server.close(linger=0.0)
    return 0


VIDEO_SUFFIXES = (".mp4", ".gif")
"""An animate --out ending so is the file to write (its old meaning), else a folder."""


def animation_path(run_dir: Path, out: str | None, gif: bool) -> Path:
    """Where `formation animate` writes: flight.mp4 (or .gif) in --out (default the run
    folder); an --out ending in .mp4 or .gif is that file."""
    name = "flight.gif" if gif else "flight.mp4"
    if out is None:
        return run_dir / name
    if Path(out).suffix.lower() in VIDEO_SUFFIXES:
        return Path(out)
    return Path(out) / name


def cmd_animate(args: argparse.Namespace) -> int:
    missing = missing_extra("animate", "plot", "matplotlib", "imageio_ffmpeg")
    if missing is not None:
        return missing
    from gcs.view.animate import AnimationError, animate_run

    run_dir = _run_dir(args.run_dir)
    playback = args.playback
    if args.old_speed is not None:
        print("formation animate: --speed is now --playback (mission s per video s)",
              file=sys.stderr)
        playback = playback or args.old_speed
    playback = playback or 4.0
    out = animation_path(run_dir, args.out, args.gif)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LiveError(f"--out {args.out}: cannot create the folder: {exc.strerror}") from None
    try:
        path, frames = animate_run(run_dir, out, fps=args.fps, speed=playback,
                                   trail_s=args.trail, dpi=args.dpi, width=args.width)
    except AnimationError as exc:
        raise LiveError(str(exc)) from None
    if not args.quiet:
        print(f"{path} ({frames} frames at {args.fps} fps, {playback:g}x)")
    return 0


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected > 0, got {text}")
    return value


def _whole(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text}")
    return value


def _verbosity(p: argparse.ArgumentParser, quiet: str) -> None:
    p.add_argument("-q", "--quiet", action="store_true", help=quiet)
    p.add_argument("-v", "--verbose", action="count", default=0, help="say more")


def add_commands(sub: Any, epilog: str | None = None) -> None:
    """``formation view`` and ``formation animate`` (``epilog``: the exit codes)."""
    p = sub.add_parser("view", help="replay a run folder in the live view's page",
                       description="Serve the live view's page replaying a run folder, on "
                       "127.0.0.1, until interrupted.", epilog=epilog)
    p.add_argument("run_dir", help="a run folder (formation run --out)")
    p.add_argument("--port", type=_port, default=0, help="port (default: any free one)")
    p.add_argument("--open", action="store_true", help="open it in the default browser")
    _verbosity(p, "only errors")
    p = sub.add_parser("animate", help="an MP4 (or GIF) of a run folder's flight",
                       description="Draw a run folder's flight as an MP4 (or GIF); needs the "
                       "plot extra.", epilog=epilog)
    p.add_argument("run_dir", help="a run folder (formation run --out)")
    p.add_argument("--out", help="folder to write flight.mp4 (or .gif) into (default RUN_DIR;"
                   " a name ending in .mp4 or .gif is the file itself)")
    p.add_argument("--gif", action="store_true", help="a GIF instead of an MP4")
    p.add_argument("--fps", type=_whole, default=20, help="frames per second (20)")
    p.add_argument("--playback", type=_positive, default=None,
                   help="mission s per video s (default 4)")
    p.add_argument("--speed", dest="old_speed", type=_positive, default=None,
                   help=argparse.SUPPRESS)  # the old name of --playback: it warns
    _verbosity(p, "do not print the file written")
    p.add_argument("--trail", type=_positive, default=8.0, help="trail length, mission s (8)")
    p.add_argument("--dpi", type=_positive, default=100.0, help="dots per inch (100)")
    p.add_argument("--width", type=_positive, default=8.0, help="width, inches (8)")


def run(args: argparse.Namespace) -> int:
    """``formation view`` / ``formation animate``; one line and exit 2 on bad input."""
    try:
        return cmd_view(args) if args.command == "view" else cmd_animate(args)
    except LiveError as exc:
        return fail(str(exc))
