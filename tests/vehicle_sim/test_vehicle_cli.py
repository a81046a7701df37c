"""vehicle_sim's command line: every mistake a user can make is one line and exit code 2."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from vehicle_sim.cli import _Parser, add_arguments, config_from_args, main
from vehicle_sim.errors import UsageError


def _args(*argv: str) -> argparse.Namespace:
    parser = _Parser()
    add_arguments(parser)
    return parser.parse_args(list(argv))


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--count", "2", "--spawn", "0,0,0,0"], "spawn poses: expected 2 (--count), got 1"),
        (["--spawn", "1,2,3"], "--spawn entry 1 (north,east,down,yaw_deg): expected 4"),
        (["--home", "47.3,8.5"], "--home (lat,lon,alt): expected 3 comma-separated numbers"),
        (["--param", "NO_SUCH=1"], "--param NO_SUCH: no such parameter"),
        (["--param", "COM_OBL_RC_ACT=2.5"], "--param COM_OBL_RC_ACT=2.5: expected 0..7, a whole"),
        (["--param", "MPC_THR_HOVER"], "--param 'MPC_THR_HOVER': expected NAME=VALUE"),
        (["--count", "2", "--sysids", "3"], "--sysids: expected 2 ids (--count), got 1"),
        (["--speed", "0"], "--speed: expected a positive factor, got 0.0"),
        (["--gcs-port", "70000"], "--gcs-port: expected a UDP port (0 = off), got 70000"),
        (["--count", "3", "--gcs-listen-base", "65534"],
         "--gcs-listen-base: ports 65534..65536 are not all valid"),
    ],
)
def test_usage_errors_are_one_line_and_exit_code_2(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert err.startswith("vehicle_sim: ") and message in err


def test_argparse_errors_are_one_line_too(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        main(["--count", "many"])
    assert done.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--count" in err


def test_spawn_file_gives_ned_poses(tmp_path: Path) -> None:
    f = tmp_path / "spawn.yaml"
    f.write_text("- {north: 1.5, east: -2, down: 0, yaw_deg: 90}\n- {north: 0, east: 3}\n")
    config = config_from_args(_args("--count", "2", "--spawn-file", str(f),
                                    "--sysid-base", "11"))
    assert list(config.spawn) == [(1.5, -2.0, 0.0, 90.0), (0.0, 3.0, 0.0, 0.0)]
    assert list(config.sysids) == [11, 12]
    f.write_text("- {north: 1, heading: 3}\n")
    with pytest.raises(UsageError, match="entry 1: unknown field 'heading'"):
        config_from_args(_args("--spawn-file", str(f)))


def test_the_ground_control_output_is_on_in_real_time_and_off_in_lockstep() -> None:
    """As PX4 SITL (real time only): UDP 14550 unless told otherwise; lockstep only when asked."""
    from vehicle_sim.server import Simulation

    def port(*argv: str) -> int:
        return Simulation(config_from_args(_args(*argv))).gcs_port

    assert port() == 14550
    assert port("--clock", "lockstep") == 0
    assert port("--clock", "lockstep", "--gcs-port", "14551") == 14551
    assert port("--gcs-port", "0") == 0


def test_python_m_vehicle_sim_runs_with_the_collector_on_and_its_start_up_frozen() -> None:
    """`python -m vehicle_sim` loads with Python's cyclic collector off (its start-up makes
    almost no garbage; vehicle_sim/__main__.py) and runs the simulation with it on, the
    start-up's objects frozen out of its passes: the real command line, its simulation loop
    replaced by a probe of the collector (the loop itself is not what this checks)."""
    import subprocess
    import sys

    from gcs.sitl.vehicle_sim import free_port_range

    listen = free_port_range(1)
    target = free_port_range(1, avoid=[range(listen, listen + 1)])
    probe = (
        "import gc, runpy, sys\n"
        "import vehicle_sim.server as server\n"
        "def run(self):\n"
        "    print('collector', gc.isenabled(), 'frozen', gc.get_freeze_count(), flush=True)\n"
        "server.Simulation.run = run\n"
        f"sys.argv = ['vehicle_sim', '--quiet', '--listen-base', '{listen}',"
        f" '--target-base', '{target}']\n"
        "runpy.run_module('vehicle_sim', run_name='__main__')\n"
    )
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    words = proc.stdout.split()
    assert words[:2] == ["collector", "True"], proc.stdout
    assert int(words[3]) > 100_000, proc.stdout  # the imports and the compiled code
