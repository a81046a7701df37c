"""Compile the simulator's kernels ahead of its first start: ``python -m vehicle_sim --compile``.

The compiled code (numba) is cached on disk (`mavwire.jit_cache`), so only a first start
compiles it, which takes about 10 s on two cores (below); a start with the cache takes
about a second. This compiles
what such a start would, without flying anything: simulations of one vehicle and of three (a
lone vehicle's arrays are typed apart from a fleet's), each opened on free loopback ports (its
compiled code loads as the simulator loads it before ``ready``) and closed again, the physics'
step in both its forms (with the world's effects and PX4's loop, and the plain one without
them, which a start of a fleet without either compiles alone: `BatchPhysics.full_step`). Run
it after installing (``.ci/run`` does) so that the first ``formation run`` starts as quickly
as the later ones; running it again with the cache in place costs about a second.

On a cold cache (no framing code of this source on disk: a fresh install, or a changed
`vehicle_sim.fleet_frames`) and more than one core, the telemetry's kernels (and, compiling
both forms, the last count's full form of the physics) compile in a helper process while this
one compiles the rest of the physics (the station compiles its own kernels in its process
meanwhile); this process then loads what the helper cached. The helper dies with this
process (`mavwire.lifetime`) and is stopped with it; where it cannot start, fails or takes
longer than `HELPER_TIMEOUT_S`, this process compiles the rest itself, as it would alone.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import time
from collections.abc import Sequence

from mavwire.lifetime import die_with_parent
from mavwire.ports import free_port_range
from vehicle_sim.errors import UsageError
from vehicle_sim.fleet_frames import hot_frames
from vehicle_sim.server import Simulation
from vehicle_sim.sim_config import SimConfig

COUNTS = (1, 3)
"""Vehicles of the simulations compiled for."""
HELPER_TIMEOUT_S = 300.0
"""Wall s the telemetry's helper is waited for (its part takes about 7 s) before it is stopped
and this process compiles that part itself."""
HELPER_CODE = ("import gc, os, sys; gc.disable(); "
               "from vehicle_sim.compile_ahead import compile_telemetry; "
               "compile_telemetry({counts}, {full_form}); sys.stdout.flush(); os._exit(0)")
"""The helper's program: the collector off and no interpreter teardown (as `python -m
vehicle_sim`: 0.3-0.4 s of its exit, which this process would wait for)."""


def compile_kernels(counts: Sequence[int] = COUNTS, both_forms: bool = True) -> float:
    """Compile (or load) every kernel a start of ``counts`` vehicles loads, into the on-disk
    cache; wall s taken. On a cold cache the telemetry's compile in a helper process
    (module docstring): `Simulation._warm_up`'s two parts, each count's first.
    ``both_forms``: the physics' kernel in both its forms, with the world's effects and PX4's
    loop and without (`BatchPhysics.warm_up`); else the plain one, which a fleet without
    either flies."""
    start = time.monotonic()
    with contextlib.ExitStack() as opened:
        helper = (telemetry_helper(counts, full_form=both_forms) if telemetry_cache_cold()
                  else None)
        if helper is not None:
            opened.callback(_reap, helper)  # also when a compile here raises
        sims = []
        for count in counts:
            sims.append(_opened(count, warm_up=False))
            opened.callback(sims[-1].close)
        last = len(sims) - 1
        for k, sim in enumerate(sims):  # every count's physics first, the helper's part meanwhile
            sim.warm_up_physics(both_forms and (helper is None or k < last))
        if helper is not None:
            # the helper's kernels, once on disk, load here instead of compiling again
            with contextlib.suppress(subprocess.TimeoutExpired):
                helper.wait(HELPER_TIMEOUT_S)
            _reap(helper)
            if both_forms:
                sims[last].physics.warm_up_form(full=True)  # the helper's (compiled if it failed)
        for sim in sims:
            sim.warm_up_telemetry()
    return time.monotonic() - start


def compile_telemetry(counts: Sequence[int], full_form: bool = False) -> None:
    """The helper's part: the telemetry's conversions and framing of ``counts`` vehicles (its
    schedule is `compile_kernels`'s own), into the cache; with ``full_form`` also the physics'
    full form for the last count (`BatchPhysics.warm_up_form`), which `compile_kernels` then
    loads instead of compiling it after its own."""
    for count in counts:
        sim = _opened(count, warm_up=False)
        try:
            sim.warm_up_telemetry()
            if full_form and count == counts[-1]:
                sim.physics.warm_up_form(full=True)
        finally:
            sim.close()


def telemetry_cache_cold() -> bool:
    """True when the disk cache holds no compiled framing code for this source (numba's
    index of `hot_frames`, the telemetry's largest kernel, is missing or of another source);
    False when it does, or when there is no disk cache to share with a helper."""
    cache = getattr(hot_frames, "_cache", None)
    cache_file = getattr(cache, "_cache_file", None)
    if cache_file is None:  # compiled in memory only (no writable cache directory)
        return False
    try:
        return not cache_file._load_index()  # {} when absent or stale (numba's own check)
    except Exception:  # numba's private layout changed: behave as on a warm cache
        return False


def telemetry_helper(counts: Sequence[int], full_form: bool = False
                     ) -> subprocess.Popen[bytes] | None:
    """A process compiling the telemetry's kernels of ``counts`` vehicles (`compile_telemetry`,
    with ``full_form`` the last count's full physics form too), its output discarded, dying
    with this one; None on a single core (it could only wait its turn) or if it cannot
    start."""
    if len(os.sched_getaffinity(0)) < 2:
        return None
    code = HELPER_CODE.format(counts=tuple(int(c) for c in counts), full_form=bool(full_form))
    try:
        return subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                preexec_fn=die_with_parent)
    except OSError:
        return None


def _reap(helper: subprocess.Popen[bytes]) -> None:
    """Stop the helper if it still runs (killed: what it cached is whole or absent), and wait."""
    if helper.poll() is None:
        helper.kill()
    helper.wait()


def _opened(count: int, warm_up: bool) -> Simulation:
    """A lockstep simulation of ``count`` vehicles opened on free loopback ports (no
    ground-control sockets); a port taken meanwhile by another process: other ports."""
    for _ in range(8):
        sim = Simulation(SimConfig(count=count, listen_base=free_port_range(count),
                                   clock="lockstep", quiet=True))
        try:
            sim.open(warm_up=warm_up)
        except UsageError:
            sim.close()
            continue
        return sim
    raise UsageError(f"no {count} free consecutive UDP ports on loopback")
