"""``python -m vehicle_sim --compile``: compiles (or, cached, loads) what a start loads, and
exits 0 with one line."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest


def test_compile_ahead_exits_after_caching() -> None:
    done = subprocess.run([sys.executable, "-m", "vehicle_sim", "--compile"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("vehicle_sim: compiled code cached (")
    quiet = subprocess.run([sys.executable, "-m", "vehicle_sim", "--compile", "--quiet"],
                           capture_output=True, text=True, timeout=300)
    assert quiet.returncode == 0 and quiet.stdout == ""


START_AND_REPORT = """
import sys
from mavwire.ports import free_port_range
from vehicle_sim.server import Simulation
from vehicle_sim.sensors import SensorConfig
from vehicle_sim.sim_config import SimConfig
from vehicle_sim.world import WorldConfig

# attitude errors: the sensor model imports scipy's rotations (and scipy.linalg) at the start
sensors = sys.argv[1] == "sensors"
world = WorldConfig(sensors=SensorConfig(attitude=(0.01, 0.01, 0.01))) if sensors else None
sim = Simulation(SimConfig(count=3, listen_base=free_port_range(3), clock="lockstep",
                           quiet=True, world=world))
sim.open()
sim.close()
print("numba's implementations", "numba.np.arraymath" in sys.modules)
print("scipy.linalg at start", "scipy.linalg" in sys.modules)
import scipy.linalg.cython_blas  # noqa: E402,F401
print("scipy.linalg after", "scipy.linalg" in sys.modules)
"""


@pytest.mark.parametrize("world", ["plain", "sensors"])
def test_a_start_loads_the_compiled_code_without_scipy_linalg_which_still_imports(
        world: str) -> None:
    # numba's first load would import scipy.linalg (0.3 s a start) to probe for BLAS; the
    # sensors' model imports it (scipy's rotations) during the start, and must be able to.
    done = subprocess.run([sys.executable, "-c", START_AND_REPORT, world],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == ["numba's implementations True",
                                        f"scipy.linalg at start {world == 'sensors'}",
                                        "scipy.linalg after True"]


COLD_THEN_HELPED = """
import sys
from vehicle_sim.compile_ahead import compile_telemetry, telemetry_cache_cold
from vehicle_sim.fleet_frames import _crc_step, _frame
print("cold before", telemetry_cache_cold())
compile_telemetry((3,))
print("cold after", telemetry_cache_cold())
print("framing's helpers compiled", len(_frame.signatures), len(_crc_step.signatures))
"""

LOADS_WHAT_THE_HELPER_CACHED = """
from vehicle_sim.compile_ahead import _opened
from vehicle_sim.fleet_frames import hot_frames
sim = _opened(3, warm_up=False)
sim.warm_up_telemetry()
sim.close()
print("hits", sum(hot_frames.stats.cache_hits.values()),
      "misses", sum(hot_frames.stats.cache_misses.values()))
"""


def test_a_cold_cache_gets_the_telemetry_compiled_by_a_helper_that_a_start_then_loads(
        tmp_path: Path) -> None:
    # a fresh install: nothing cached; the helper's process compiles the framing code into
    # the cache, which a later process (the simulator's, after its physics) loads, not compiles
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    helped = subprocess.run([sys.executable, "-c", COLD_THEN_HELPED], capture_output=True,
                            text=True, timeout=300, env=env)
    assert helped.returncode == 0, helped.stderr
    # each of the framing's helpers compiled once: a call with a constant argument
    # (Literal[int]) or another integer type would be a specialization of its own, compiled
    # apart (four more, 0.6 s of the 5 s of this compile)
    assert helped.stdout.splitlines() == ["cold before True", "cold after False",
                                          "framing's helpers compiled 1 1"]
    loaded = subprocess.run([sys.executable, "-c", LOADS_WHAT_THE_HELPER_CACHED],
                            capture_output=True, text=True, timeout=300, env=env)
    assert loaded.returncode == 0, loaded.stderr
    assert loaded.stdout.split() == ["hits", "1", "misses", "0"]


FORMS = """
from vehicle_sim.compile_ahead import _opened
from vehicle_sim.kernel import advance
from vehicle_sim.px4_kernel import px4_torque
from vehicle_sim.world_kernel import world_effects
sim = _opened(3, warm_up=False)
for both in (False, True):
    sim.warm_up_physics(both_forms=both)
    print(len(advance.signatures), len(world_effects.signatures), len(px4_torque.signatures))
sim.close()
"""


def test_a_fleet_without_world_or_px4_compiles_neither_and_a_compile_ahead_both(
        tmp_path: Path) -> None:
    # on a cold cache, a lockstep start of the paper's kind of fleet compiles the physics'
    # plain form alone; both forms (what `--compile` caches) add the full one with the
    # world's effects and PX4's torque
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    done = subprocess.run([sys.executable, "-c", FORMS], capture_output=True, text=True,
                          timeout=300, env=env)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == ["1 0 0", "2 1 1"]
