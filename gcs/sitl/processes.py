"""Loopback ports and child processes, shared by every simulator backend.

Which UDP/TCP ports on 127.0.0.1 are free now and a free run of consecutive UDP ports for a
fleet (`mavwire.ports`, which the simulator's own compile uses too), and the one rule every
spawned simulator or autopilot process follows: it dies with the station that started it
(`mavwire.lifetime.die_with_parent`).
"""

from __future__ import annotations

import subprocess
from typing import Any

from mavwire.lifetime import die_with_parent
from mavwire.ports import HOST, free_port_range, tcp_port_free, udp_port_free

__all__ = ["HOST", "die_with_parent", "free_port_range", "stop_process", "tcp_port_free",
           "udp_port_free"]

def stop_process(proc: Any, grace_s: float = 5.0) -> None:
    """SIGTERM, and SIGKILL after ``grace_s`` wall s, for a child still running (anything with
    Popen's ``poll``, ``terminate``, ``wait`` and ``kill``); reaped either way."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(grace_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
