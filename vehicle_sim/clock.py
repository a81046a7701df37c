"""Vehicle time: how far the batched physics may run, in whole physics steps.

Vehicle time is step k times the physics period, the same for every vehicle of the process
(they are stepped as one batch). Three clocks decide how many steps are due:

- realtime: vehicle time follows the wall clock since start;
- speed-up K: vehicle time runs K times faster than the wall clock (``RealtimeClock(speed=K)``);
- lockstep: a clock master (the ground station, sysid 255) grants time with SYSTEM_TIME
  (time_boot_ms = T, "run to T"); the process runs to the smallest grant over its vehicles,
  rounded down to whole physics steps, and acknowledges every grant once reached with a
  SYSTEM_TIME of its own (time_boot_ms = T). Nothing here reads the wall clock, so the same
  grants give the same run.

All timeouts of the autopilot are measured in vehicle time, so a speed-up or a slow lockstep
master never trips them.
"""

from __future__ import annotations

import gc
import time
from collections import deque
from collections.abc import Callable

from mavwire.scheduling import raise_priority

MS_PER_S = 1000


class StepTime:
    """Conversions between physics step index and vehicle time at an integer rate."""

    def __init__(self, rate_hz: int) -> None:
        if rate_hz < 1:
            raise ValueError(f"physics rate: expected a positive number of Hz, got {rate_hz}")
        self.rate_hz = rate_hz
        self.dt = 1.0 / rate_hz
        """Physics period, s."""

    def seconds(self, k: int) -> float:
        """Vehicle time of step ``k``, s."""
        return k / self.rate_hz

    def millis(self, k: int) -> int:
        """time_boot_ms of step ``k`` (rounded down to whole ms)."""
        return k * MS_PER_S // self.rate_hz

    def micros(self, k: int) -> int:
        """Vehicle time of step ``k`` in whole µs (rounded down)."""
        return k * 1_000_000 // self.rate_hz

    def steps_in_ms(self, t_ms: int) -> int:
        """Whole physics steps that fit in ``t_ms`` ms (rounded down, as grants are)."""
        return max(0, t_ms) * self.rate_hz // MS_PER_S

    def steps_in_seconds(self, seconds: float) -> int:
        """Nearest whole number of physics steps in ``seconds`` s (at least 1)."""
        return max(1, round(seconds * self.rate_hz))


class RealtimeClock:
    """Vehicle time = ``speed`` x wall time since ``start()``."""

    lockstep = False

    def __init__(
        self, steps: StepTime, speed: float = 1.0, wall: Callable[[], float] = time.monotonic
    ) -> None:
        if not speed > 0:
            raise ValueError(f"--speed: expected a positive factor, got {speed}")
        self.steps = steps
        self.speed = speed
        self._wall = wall
        self._t0 = wall()

    def start(self) -> None:
        """Vehicle time 0 is now."""
        self._t0 = self._wall()

    def due_step(self) -> int:
        """The step index vehicle time has reached now."""
        return int((self._wall() - self._t0) * self.speed * self.steps.rate_hz)

    def wall_until(self, k: int) -> float:
        """Wall seconds until step ``k`` falls due (<= 0 when already due)."""
        return k / (self.steps.rate_hz * self.speed) - (self._wall() - self._t0)


def prepare_realtime() -> str:
    """Before a real-time loop starts: collect the start-up garbage once and freeze what is
    left (imports, compiled code, tables), so that no later collection walks it (a full
    collection of the start-up heap took 165 ms on a loaded 2-core machine, all of it late
    telemetry); then ask for SCHED_FIFO at a low real-time priority, or failing that a lower
    nice value, falling back silently (with two busy loops on 2 cores the loop's wake-up
    latency went from p99 26 ms to p99 2 ms). Returns what was granted: "fifo", "nice" or
    "normal"."""
    gc.collect()
    gc.freeze()
    return raise_priority()


class LockstepClock:
    """Grants from the clock master, per vehicle; time runs to the smallest grant.

    A vehicle without any grant holds everyone at step 0. Every grant is acknowledged once,
    in arrival order, when the physics has reached it (a grant at or below the current time
    is due at once: time never runs backwards).
    """

    lockstep = True

    def __init__(self, steps: StepTime, n: int) -> None:
        self.steps = steps
        self._granted_steps = [0] * n
        self._pending: list[deque[tuple[int, int]]] = [deque() for _ in range(n)]
        self.started = False
        """True once the first grant has arrived (before it, vehicles sit at t = 0)."""

    def grant(self, i: int, t_ms: int) -> int:
        """Vehicle ``i`` may run to ``t_ms`` ms (SYSTEM_TIME.time_boot_ms from the master);
        the step that grant is acknowledged at."""
        k = self.steps.steps_in_ms(t_ms)
        if k > self._granted_steps[i]:
            self._granted_steps[i] = k
        self._pending[i].append((k, t_ms))
        self.started = True
        return k

    def due_step(self) -> int:
        """The step the physics may run to: the smallest grant over all vehicles."""
        return min(self._granted_steps)

    def reached(self, i: int, k: int) -> list[int]:
        """Grants (time_boot_ms) of vehicle ``i`` reached at step ``k``; each returned once."""
        out: list[int] = []
        pending = self._pending[i]
        while pending and pending[0][0] <= k:
            out.append(pending.popleft()[1])
        return out

    def reached_all(self, k: int) -> tuple[list[tuple[int, int]], int | None]:
        """Every grant reached at step ``k`` as (vehicle, time_boot_ms), by vehicle then in
        arrival order, each returned once; and the step of the oldest grant still pending
        over all vehicles (None when none is)."""
        out: list[tuple[int, int]] = []
        nxt: int | None = None
        for i, pending in enumerate(self._pending):
            while pending and pending[0][0] <= k:
                out.append((i, pending.popleft()[1]))
            if pending:
                step = pending[0][0]
                nxt = step if nxt is None or step < nxt else nxt
        return out, nxt

    def pending_step(self, i: int) -> int:
        """Step of vehicle ``i``'s oldest unacknowledged grant (``has_pending`` must hold)."""
        return self._pending[i][0][0]

    def has_pending(self, i: int) -> bool:
        """Whether vehicle ``i`` has a grant not yet acknowledged."""
        return bool(self._pending[i])
