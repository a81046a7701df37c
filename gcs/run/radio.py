"""The mission's simulated radio: one `formation relay` process between station and vehicles.

Each vehicle's telemetry goes to the UDP port the station would listen on (its ``udpin:``
connection); the relay takes that port and hands the station a new one, so neither side
changes. The relay's forward direction is the downlink (vehicle -> station), its back
direction the uplink. Its configuration and, when it stops, its counters are written into
the run folder (``radio.json``, ``radio_stats.json``).
"""

from __future__ import annotations

import contextlib
import json
import math
import subprocess
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict
from pathlib import Path

from gcs.link.network import LinkError
from gcs.mission.link import LinkConfig
from gcs.run.command import formation_command
from gcs.sitl.processes import HOST, free_port_range

READY_TIMEOUT_S = 30.0

COMMAND_FAILURE = 1e-4
"""Probability that a command and its answer never get through, which the station's resends
must stay under over the mission's radio (`command_retries`)."""


def command_retries(link: LinkConfig, sysids: list[int], base: int = 3) -> int:
    """Resends the station needs per command over the mission's radio: a command and its
    answer both pass one attempt with probability (1 - p_up)(1 - p_down), p the direction's
    loss (independent plus bursts, burst_rate x burst_length); enough attempts that all fail
    with probability under `COMMAND_FAILURE`, and never fewer than ``base`` resends. 30 % each
    way: 13 resends (0.49 per attempt) instead of 3 (which fail 7 % of the time)."""
    worst = 1.0
    for sysid in sysids:
        up, down = link.impairments(sysid)
        through = 1.0
        for imp in (up, down):
            through *= 1.0 - min(0.99, imp.loss + imp.burst_rate * imp.burst_length)
        worst = min(worst, through)
    if worst >= 1.0:
        return base
    attempts = math.ceil(math.log(COMMAND_FAILURE) / math.log(1.0 - worst))
    return max(base, attempts - 1)


def _port(url: str) -> int:
    return int(url.rsplit(":", 1)[1])


@contextlib.contextmanager
def radio(link: LinkConfig, urls: dict[int, str], out_dir: Path
          ) -> Iterator[tuple[dict[int, str], Callable[[], None]]]:
    """Start the relay when ``link`` impairs anything; yield the station's connection strings
    (unchanged when the link is perfect) and the flight's mark (call it at mission time 0:
    the mission's outages count from it), and always stop the relay afterwards."""
    sysids = list(urls)
    if not link.active(sysids):
        yield urls, lambda: None
        return
    taken = [range(_port(u), _port(u) + 1) for u in urls.values()]
    base = free_port_range(len(urls), avoid=taken)
    pairs = []
    station: dict[int, str] = {}
    for k, sysid in enumerate(sysids):
        up, down = link.impairments(sysid)
        pairs.append(
            {
                "listen": f"{HOST}:{_port(urls[sysid])}",
                "target": f"{HOST}:{base + k}",
                "forward": asdict(down),
                "back": asdict(up),
            }
        )
        station[sysid] = f"udpin:{HOST}:{base + k}"
    config = out_dir / "radio.json"
    config.write_text(json.dumps({"seed": link.seed, "pairs": pairs}, indent=1))
    proc = subprocess.Popen(
        formation_command("relay", "--config", str(config), "--mark-on-stdin"),
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    def mark() -> None:
        assert proc.stdin is not None
        with contextlib.suppress(OSError):  # a relay that died is reported by its stats
            proc.stdin.write("flight\n")
            proc.stdin.flush()

    try:
        _wait_ready(proc)
        yield station, mark
    finally:
        if proc.poll() is None:
            proc.terminate()
        try:
            out, _ = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
        lines = out.strip().splitlines()
        if lines:
            (out_dir / "radio_stats.json").write_text(lines[-1] + "\n")


def _wait_ready(proc: subprocess.Popen[str]) -> None:
    """The relay prints one 'relaying ...' line on stderr once its sockets are bound."""
    assert proc.stderr is not None
    deadline = time.monotonic() + READY_TIMEOUT_S
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if line.startswith("relaying"):
            return
        if not line and proc.poll() is not None:
            break
    err = proc.stderr.read() if proc.poll() is not None else ""
    last = [x for x in err.splitlines() if x.strip()]
    raise LinkError(last[-1] if last else "the simulated radio did not start")
