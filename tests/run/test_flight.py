"""End-to-end flights: `formation run` as a subprocess, vehicle_sim as a subprocess, real UDP.

The paper's mission (section 5) is the acceptance test of the whole chain: the leader's
tracking error over the second period (50-100 s) under 1 mm and each follower's formation
error under 1 cm with the paper's mapping (6), every error under 5 cm by t = 10 s.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from gcs.record.log_csv import load_log
from tests.helpers.flight import MISSIONS, ROOT, fly, formation, with_changes


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("paper") / "run"
    return out, fly(MISSIONS / "paper_lemniscate.yaml", out, figures=True)


def test_paper_mission_meets_the_paper_accuracy(paper_run: tuple[Path, dict]) -> None:
    out, summary = paper_run
    assert summary["status"] == "finished"
    agents = {int(k): v for k, v in summary["per_agent"].items()}
    print({k: (a["rms_error_mm"], a["max_error_mm"], a["convergence_time_5cm_s"])
           for k, a in agents.items()})
    assert agents[3]["max_error_mm"] < 1.0  # leader, second period
    assert agents[1]["max_error_mm"] < 10.0
    assert agents[2]["max_error_mm"] < 10.0
    for a in agents.values():
        assert a["convergence_time_5cm_s"] is not None and a["convergence_time_5cm_s"] <= 10.0
    # the record is complete: tlog readable by pymavlink, mission resolved
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(out / "telemetry.tlog"))
    kinds = set()
    while (msg := log.recv_match()) is not None:
        kinds.add(msg.get_type())
    assert {"SET_ATTITUDE_TARGET", "LOCAL_POSITION_NED", "HEARTBEAT", "COMMAND_ACK"} <= kinds
    assert yaml.safe_load((out / "mission.yaml").read_text())["leader"] == 3
    # and the run drew its figures (the other flights of the tests skip them)
    for name in ("fig4_trajectories.png", "fig5_formation.png", "errors_overview.png",
                 "errors_agent1.png", "errors_agent2.png", "errors_agent3.png"):
        assert (out / name).stat().st_size > 20_000, name


def test_formation_turns_with_the_leader(paper_run: tuple[Path, dict]) -> None:
    """Follower offsets in the leader's yaw frame stay at c31, c32 within 1 cm."""
    out, _ = paper_run
    log = load_log(out)
    t = log["t"]
    late = t > 20.0
    psi = log["a3_euler"][late, 2]
    c = {1: np.array([-1.4 * math.sin(math.pi / 4), 1.4 * math.cos(math.pi / 4)]),
         2: np.array([-1.4 * math.sin(math.pi / 4), -1.4 * math.cos(math.pi / 4)])}
    for i in (1, 2):
        d = log[f"a{i}_position"][late, :2] - log["a3_position"][late, :2]
        # R(psi)^T d: the offset seen in the leader's yaw frame
        body = np.stack([np.cos(psi) * d[:, 0] + np.sin(psi) * d[:, 1],
                         -np.sin(psi) * d[:, 0] + np.cos(psi) * d[:, 1]], axis=1)
        worst = np.max(np.linalg.norm(body - c[i], axis=1))
        assert worst < 0.01, f"agent {i}: offset off by {1000 * worst:.1f} mm"
    # and the leader really turned: its yaw covers more than a half turn
    assert np.ptp(np.unwrap(psi)) > math.pi


def test_exact_mapping_is_at_least_as_accurate(
    tmp_path: Path, paper_run: tuple[Path, dict]
) -> None:
    _, paper = paper_run
    mission = with_changes(tmp_path, "paper_lemniscate.yaml", mapping="exact")
    exact = fly(mission, tmp_path / "run")
    for k in ("1", "2"):
        print(k, paper["per_agent"][k]["max_error_mm"], exact["per_agent"][k]["max_error_mm"])
        assert exact["per_agent"][k]["max_error_mm"] <= paper["per_agent"][k]["max_error_mm"] + 0.05
    assert exact["per_agent"]["3"]["max_error_mm"] < 1.0


@pytest.mark.parametrize("name", ["chain.yaml", "hexagon_circle.yaml"])
def test_other_formations_converge(tmp_path: Path, name: str) -> None:
    summary = fly(MISSIONS / name, tmp_path / "run", "--duration", "40", "--clock", "lockstep")
    for aid, a in summary["per_agent"].items():
        assert a["final_error_mm"] < 10.0, (aid, a)


def test_a_vehicle_that_never_answers_is_named(tmp_path: Path) -> None:
    """Vehicles 1 and 3 answer (a real vehicle_sim); vehicle 2 never does."""
    from gcs.sitl.vehicle_sim import free_port_range
    from tests.helpers.simproc import spawn_vehicles

    with spawn_vehicles(count=2, extra_args=["--sysids", "1,3"]) as sim:
        # the station's ports of the others are free too until it binds them: not those
        silent_port = free_port_range(1)
        while silent_port in sim.target_ports:
            silent_port = free_port_range(1)
        data = yaml.safe_load((MISSIONS / "px4_sitl.yaml").read_text())
        urls = {1: f"udpin:127.0.0.1:{sim.target_ports[0]}",
                2: f"udpin:127.0.0.1:{silent_port}",
                3: f"udpin:127.0.0.1:{sim.target_ports[1]}"}
        for v in data["vehicles"]:
            v["connection"] = urls[v["id"]]
        mission = tmp_path / "silent.yaml"
        mission.write_text(yaml.safe_dump(data))
        proc = formation("gcs", str(mission), "--out", str(tmp_path / "run"), "--quiet",
                         "--connect-timeout", "2")
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert f"vehicle 2 at udpin:127.0.0.1:{silent_port}" in lines[0]
    assert "vehicle 1" not in lines[0] and "vehicle 3" not in lines[0]
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["status"] == "vehicle_lost"


@pytest.mark.serial  # a real-time flight: alone on quiet cores
def test_sigint_mid_flight_leaves_a_readable_record(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "gcs.cli", "run", str(MISSIONS / "paper_lemniscate.yaml"),
         "--out", str(out), "--quiet", "--clock", "realtime", "--speed", "2"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        log = out / "log.csv"
        if log.exists() and log.read_text().count("\n") > 100:
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    log = load_log(out)
    assert len(log["t"]) >= 100  # at least the rows seen before the signal
    from pymavlink import mavutil

    tlog = mavutil.mavlink_connection(str(out / "telemetry.tlog"))
    assert tlog.recv_match(type="LOCAL_POSITION_NED") is not None
