"""Start-up of the simulator: the ``--ready-fd`` contract, negative values on its command line
and the on-disk cache of its compiled code. Real subprocesses, real UDP."""

from __future__ import annotations

import errno
import os
import shutil
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from gcs.sitl.vehicle_sim import HOST, SimStartError, free_port_range, start_simulator, wait_ready
from tests.helpers.flight import ROOT
from tests.helpers.simproc import STATION_COMPID, STATION_SYSID, wait_message


def _ports(count: int) -> tuple[int, int]:
    listen = free_port_range(count)
    return listen, free_port_range(count, avoid=[range(listen, listen + count)])


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def test_ready_comes_once_every_socket_is_bound_and_it_answers() -> None:
    from pymavlink import mavutil

    listen, target = _ports(3)
    proc = start_simulator(["--count", "3", "--quiet", "--listen-base", str(listen),
                            "--target-base", str(target)])
    try:
        for port in range(listen, listen + 3):
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s, \
                    pytest.raises(OSError) as taken:
                s.bind((HOST, port))
            assert taken.value.errno == errno.EADDRINUSE
        conn = mavutil.mavlink_connection(f"udpin:{HOST}:{target + 2}",
                                          source_system=STATION_SYSID,
                                          source_component=STATION_COMPID)
        try:
            hb = wait_message(conn, "HEARTBEAT", timeout=3.0)
            assert hb.get_srcSystem() == 3
        finally:
            conn.close()
    finally:
        _stop(proc)


def test_a_simulator_that_cannot_start_is_reported_by_its_own_line() -> None:
    listen, target = _ports(2)
    blocker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    blocker.bind((HOST, listen + 1))
    try:
        t0 = time.monotonic()
        with pytest.raises(SimStartError) as failed:
            start_simulator(["--count", "2", "--listen-base", str(listen),
                             "--target-base", str(target)], timeout=60)
        assert time.monotonic() - t0 < 30  # the end of file, not the timeout, ended the wait
    finally:
        blocker.close()
    assert str(failed.value) == (
        f"vehicle_sim: cannot bind UDP {HOST}:{listen + 1}: address already in use")


def test_a_lost_port_race_is_retried_on_other_ports() -> None:
    first = _ports(1)
    blocker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    blocker.bind((HOST, first[0]))
    tried: list[tuple[int, int]] = []

    def ports() -> list[str]:
        pair = first if not tried else _ports(1)
        tried.append(pair)
        return ["--listen-base", str(pair[0]), "--target-base", str(pair[1])]

    try:
        proc = start_simulator(["--count", "1", "--quiet"], ports=ports)
        _stop(proc)
    finally:
        blocker.close()
    assert len(tried) == 2 and tried[1] != first


def test_formation_sim_takes_values_that_start_with_a_minus_sign() -> None:
    """``formation sim --spawn "-1,2,0,-90" --home "-33.9,151.2,20"`` (values, not options),
    ready on the descriptor it was given, and the vehicle is where it was put."""
    from pymavlink import mavutil

    listen, target = _ports(1)
    read_end, write_end = os.pipe()
    cmd = [sys.executable, "-m", "gcs.cli", "sim", "--count", "1", "--quiet",
           "--spawn", "-1,2,0,-90", "--home", "-33.9,151.2,20",
           "--listen-base", str(listen), "--target-base", str(target),
           "--ready-fd", str(write_end)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, pass_fds=(write_end,))
    os.close(write_end)
    try:
        wait_ready(proc, read_end, 120.0)
        conn = mavutil.mavlink_connection(f"udpin:{HOST}:{target}", source_system=STATION_SYSID,
                                          source_component=STATION_COMPID)
        try:
            lp = wait_message(conn, "LOCAL_POSITION_NED", timeout=3.0)
            gp = wait_message(conn, "GLOBAL_POSITION_INT", timeout=3.0)
            att = wait_message(conn, "ATTITUDE", timeout=3.0)
        finally:
            conn.close()
    finally:
        os.close(read_end)
        _stop(proc)
    assert (lp.x, lp.y) == pytest.approx((-1.0, 2.0), abs=1e-3)
    # 1 m south of -33.9 deg: 1 / 6.37e6 rad = 9.0e-6 deg
    assert gp.lat / 1e7 == pytest.approx(-33.9 - 9.0e-6, abs=2e-7)
    assert att.yaw == pytest.approx(-1.5707963, abs=1e-4)


def test_python_m_vehicle_sim_takes_negative_values_too() -> None:
    listen, target = _ports(1)
    proc = start_simulator(["--count", "1", "--quiet", "--spawn", "-3.5,-2,0,0",
                            "--home", "-12.5,-40.25,3", "--listen-base", str(listen),
                            "--target-base", str(target)])
    _stop(proc)
    assert proc.returncode == 0


_CACHE_PROBE = textwrap.dedent("""
    import sys
    from vehicle_sim import kernel
    assert kernel._wrap(7.0) == kernel._wrap(7.0 - 2 * 3.141592653589793)
    print(kernel._CACHE, kernel.__file__)
""")


def _cache_probe(package_root: Path, env: dict[str, str]) -> tuple[bool, str]:
    done = subprocess.run([sys.executable, "-c", _CACHE_PROBE], cwd=package_root, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    flag, path = done.stdout.split()
    return flag == "True", path


def test_compiled_code_without_a_writable_cache_directory_still_runs(tmp_path: Path) -> None:
    """A copy of the package whose ``__pycache__`` cannot be created, with no user cache
    directory either (paths below a regular file cannot be made, whoever runs the test):
    the kernels compile in memory. With NUMBA_CACHE_DIR they are cached there."""
    root = tmp_path / "install"
    shutil.copytree(ROOT / "vehicle_sim", root / "vehicle_sim",
                    ignore=shutil.ignore_patterns("__pycache__"))
    (root / "vehicle_sim" / "__pycache__").write_text("not a directory\n")
    blocked = tmp_path / "blocked"
    blocked.write_text("a file, so nothing can be created below it\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env |= {"HOME": str(blocked / "home"), "XDG_CACHE_HOME": str(blocked / "cache"),
            "PYTHONPATH": str(root), "PYTHONDONTWRITEBYTECODE": "1"}
    cached, path = _cache_probe(root, env)
    assert not cached and path.startswith(str(root))
    cache_dir = tmp_path / "numba-cache"
    cached, _ = _cache_probe(root, env | {"NUMBA_CACHE_DIR": str(cache_dir)})
    assert cached
    assert any(p.suffix == ".nbi" and "kernel._wrap" in p.name for p in cache_dir.rglob("*"))


def test_a_station_port_taken_meanwhile_starts_the_vehicles_again(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The station binds the ports it was given only once the simulator is up: one taken
    meanwhile (here by this test, on the first start's station ports) makes the runner stop
    the simulator and start the vehicles again on other ports, once; the flight then flies
    as any other, and the record says so."""
    import json

    import gcs.sitl.vehicle_sim as backend
    from gcs.api import fly

    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind((HOST, 0))
    port = taken.getsockname()[1]
    picked: list[int] = []
    real = backend.free_port_range

    def picker(count: int, avoid: object = ()) -> int:
        # the second pick of the first start is the station's (target) range
        base = port - 1 if len(picked) == 1 else real(count, avoid)  # type: ignore[arg-type]
        picked.append(base)
        return base

    monkeypatch.setattr(backend, "free_port_range", picker)
    try:
        flight = fly(ROOT / "missions" / "paper_lemniscate.yaml", tmp_path / "run",
                     duration=2.0)
    finally:
        taken.close()
    assert flight.status == "finished", flight.reason
    assert len(picked) == 4 and picked[3] != port - 1  # two starts, two ranges each
    events = [e["text"] for e in json.loads((tmp_path / "run" / "summary.json").read_text())
              ["events"]]
    again = [e for e in events if e.endswith("the vehicles start again")]
    assert len(again) == 1 and "already in use" in again[0], events


@pytest.mark.parametrize(("delay_s", "notices"), [(0.0, 0), (0.8, 1)])
def test_a_slow_start_is_said_once(monkeypatch: pytest.MonkeyPatch, delay_s: float,
                                   notices: int) -> None:
    """A start not ready within SLOW_START_S (0.3 s here) is said once, however long it then
    takes (a first start compiles its kernels for 10-25 s in silence otherwise); a prompt one
    says nothing. A real process writes ``ready`` on a real pipe after ``delay_s``."""
    import gcs.sitl.vehicle_sim as backend

    monkeypatch.setattr(backend, "SLOW_START_S", 0.3)
    read_end, write_end = os.pipe()
    code = f"import os, time; time.sleep({delay_s}); os.write({write_end}, b'ready')"
    proc = subprocess.Popen([sys.executable, "-c", code], pass_fds=(write_end,),
                            stderr=subprocess.PIPE)
    os.close(write_end)
    said: list[float] = []
    start = time.monotonic()
    try:
        wait_ready(proc, read_end, 10.0, on_slow=lambda: said.append(time.monotonic() - start))
    finally:
        os.close(read_end)
        proc.wait(10)
    assert len(said) == notices, said
    assert all(0.3 <= t < 0.6 for t in said), said  # when due, not at the next 1 s poll
