"""The `formation` command's own behaviour: one-line errors with exit code 2, schema, check."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tests.helpers.cli import _one_line_error
from tests.helpers.flight import MISSIONS, formation


@pytest.mark.parametrize("command", ["run", "check", "gcs"])
def test_a_malformed_mission_is_one_line_and_exit_2(tmp_path: Path, command: str) -> None:
    data = yaml.safe_load((MISSIONS / "paper_lemniscate.yaml").read_text())
    data["gains"]["position"]["kp"] = -1.0
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data))
    out = tmp_path / "run"
    proc = formation(command, str(bad), *(["--out", str(out)] if command != "check" else []))
    _one_line_error(proc, str(bad), "gains.position.kp")
    assert not out.exists()  # nothing started, nothing half-written


def test_bad_options_and_folders_are_one_line(tmp_path: Path) -> None:
    mission = str(MISSIONS / "paper_lemniscate.yaml")
    _one_line_error(formation("run", mission, "--duration", "0"), "--duration")
    _one_line_error(formation("run", mission, "--speed", "-2"), "--speed")
    _one_line_error(formation("plot", str(tmp_path)), str(tmp_path), "log.csv")
    _one_line_error(formation("check", str(tmp_path / "missing.yaml")), "missing.yaml")


def test_schema_is_json_for_editors() -> None:
    proc = formation("schema")
    assert proc.returncode == 0
    schema = json.loads(proc.stdout)
    assert {"vehicles", "leader", "formation", "trajectory"} <= set(schema["properties"])
    assert schema.get("additionalProperties") is False


def test_check_prints_graph_and_eigenvalues() -> None:
    proc = formation("check", str(MISSIONS / "chain.yaml"))
    assert proc.returncode == 0, proc.stderr
    assert "Laplacian (8):" in proc.stdout
    assert "-0.5000+0.8660j" in proc.stdout
    assert "on loss: a vehicle silent 3 s is lost; leader loss hold;" in proc.stdout


def test_check_counts_integral_states_and_refuses_ki_above_kp_kd(tmp_path: Path) -> None:
    """gains.position.ki (an extension of the paper): `formation check` adds one closed-loop
    state per integrated axis, s^3 + kd s^2 + kp s + ki; ki >= kp kd is refused (exit 2)."""
    data = yaml.safe_load((MISSIONS / "paper_lemniscate.yaml").read_text())
    data["gains"]["position"]["ki"] = 0.25
    data["gains"]["per_agent"] = {1: {"position": {"ki": [0.25, 0.25, 0.0]}}}
    path = tmp_path / "pi.yaml"
    path.write_text(yaml.safe_dump(data))
    proc = formation("check", str(path))
    assert proc.returncode == 0, proc.stderr
    assert "agent 1: kp [1, 1, 1] kd [1, 1, 1] ki [0.25, 0.25, 0]" in proc.stdout
    assert "26 in all, 8 of them integral states" in proc.stdout  # 18 (42) + 8
    # the real root of s^3 + s^2 + s + 0.25 (numpy.roots: -0.31945), and the paper's 2x2 one
    assert "-0.3194+0.0000j" in proc.stdout and "-0.5000+0.8660j" in proc.stdout
    data["gains"]["per_agent"] = {2: {"position": {"ki": [0.25, 1.0, 0.25]}}}
    path.write_text(yaml.safe_dump(data))
    _one_line_error(formation("check", str(path)), str(path), "gains: agent 2, axis y",
                    "ki 1 must be below kp kd = 1")


def test_check_into_a_closed_pipe_ends_quietly() -> None:
    """`formation check MISSION | head`: the reader leaves before the output is written (its
    end is closed before the command even starts); no BrokenPipeError traceback."""
    import os
    import subprocess
    import sys

    from tests.helpers.flight import ROOT

    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "gcs.cli", "check", str(MISSIONS / "swarm25.yaml")],
            stdout=write_end, stderr=subprocess.PIPE, text=True, timeout=120, cwd=ROOT)
    finally:
        os.close(write_end)
    assert proc.stderr == ""
    assert proc.returncode == 141  # as a command ended by SIGPIPE


def test_the_readme_test_command_is_one_line_and_what_ci_runs() -> None:
    from tests.helpers.flight import ROOT

    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Test (one command)", 1)[1].split("```sh\n", 1)[1]
    block = section.split("```", 1)[0].strip().splitlines()
    assert len(block) == 1, block
    command = block[0]
    assert 'uv pip install --compile-bytecode -e ".[test,docs]"' in command
    # every test in one of the two halves: the lockstep one, then the serial one after it
    assert command.endswith('&& python -m pytest -q -n 3 -m "not serial" '
                            '&& python -m pytest -q -n 3 -m serial')
    # .ci/run runs each step of it, in its order (lines continued with a backslash joined)
    ci = (ROOT / ".ci" / "run").read_text().replace("\\\n", " ")
    ci = " ".join(ci.split())
    at = 0
    for step in command.split(" && "):
        found = ci.find(step, at)
        assert found >= 0, f"{step!r} is not in .ci/run after position {at}"
        at = found + len(step)


def test_every_problem_of_a_mission_is_its_own_line(tmp_path: Path) -> None:
    data = yaml.safe_load((MISSIONS / "paper_lemniscate.yaml").read_text())
    data["gains"]["position"]["kp"] = -1.0
    data["duration"] = "long"
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data))
    for command in ("check", "run"):
        proc = formation(command, str(bad), *(["--out", str(tmp_path / "r")]
                                              if command == "run" else []))
        assert proc.returncode == 2 and "Traceback" not in proc.stderr
        assert sorted(proc.stderr.splitlines()) == [
            f"formation: {bad}: duration: must be a number, got 'long'",
            f"formation: {bad}: gains.position.kp: must be > 0, got -1.0",
        ], proc.stderr
    assert not (tmp_path / "r").exists()


def test_check_says_where_each_agent_starts_and_how_the_run_is_judged() -> None:
    proc = formation("check", str(MISSIONS / "paper_lemniscate.yaml"))
    assert proc.returncode == 0, proc.stderr
    assert "  agent 2: slot (+3.99, -0.99, +1.50) (m(0) + R(psi_n(0)) c_ni)" in proc.stdout
    assert "judged: errors over 50-100 s (mission time)" in proc.stdout
    quiet = formation("check", "-q", str(MISSIONS / "paper_lemniscate.yaml"))
    assert quiet.stdout.splitlines() == ["mission paper_lemniscate: 3 vehicles, leader 3"]


def test_a_clock_override_applies_before_the_file_is_validated(tmp_path: Path) -> None:
    """A lockstep file with external vehicles is refused as it is; with --clock realtime it
    is checked, and `formation gcs` goes on to wait for the vehicles (none answer here)."""
    data = yaml.safe_load((MISSIONS / "paper_lemniscate.yaml").read_text())
    for k, v in enumerate(data["vehicles"]):
        v["connection"] = f"udpin:127.0.0.1:{25640 + k}"
    path = tmp_path / "external.yaml"
    path.write_text(yaml.safe_dump(data))
    _one_line_error(formation("check", str(path)), "clock.mode: lockstep needs vehicles")
    assert formation("check", str(path), "--clock", "realtime").returncode == 0
    proc = formation("gcs", str(path), "--clock", "realtime", "--connect-timeout", "0.5",
                     "--quiet", "--out", str(tmp_path / "run"))
    assert proc.returncode == 2 and "clock.mode" not in proc.stderr, proc.stderr


def test_a_run_without_expectations_says_so_and_names_its_window(tmp_path: Path) -> None:
    data = yaml.safe_load((MISSIONS / "paper_lemniscate.yaml").read_text())
    del data["expect"]
    data["duration"] = 4.0
    path = tmp_path / "free.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "run"
    proc = formation("run", str(path), "--out", str(out), "--no-figures")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.splitlines()[-1] == f"finished (no expectations set); record in {out}"
    lines = proc.stdout.splitlines()
    # the evaluation window is the whole 4 s flight (shorter than the 50 s period)
    assert lines[0] == "errors over 0.0-4.0 s; convergence over the whole flight"
    assert lines[1].split("  ")[0] == "agent" and len(lines) == 5
    # none is within 5 cm yet: '-' in each time column, the columns still aligned
    assert [line.split()[:4] for line in lines[2:]] == [
        ["R1", "follower", "-", "-"], ["R2", "follower", "-", "-"], ["R3", "leader", "-", "-"]]
    assert len({line.index(" mm") for line in lines[2:]}) == 1
    assert re.fullmatch(r"R3 +leader +- +- +\d+ mm +1500 mm", lines[4]), lines[4]


LOADED_FROM_CACHE = """
import gcs.control.compiled as c, gcs.estimation.compiled as e
kernels = [c.paper_targets, c.formation_edges, e.place_rows]
print(all(sum(k.stats.cache_hits.values()) == 1 and not k.stats.cache_misses for k in kernels))
"""


def test_compile_caches_the_station_and_simulator_code_and_later_starts_load_it() -> None:
    done = formation("compile", timeout=600)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("station: compiled code cached (")
    assert lines[1].startswith("vehicle_sim: compiled code cached (")
    quiet = formation("compile", "-q", timeout=600)
    assert quiet.returncode == 0 and quiet.stdout == ""
    loaded = subprocess.run([sys.executable, "-c", LOADED_FROM_CACHE], capture_output=True,
                            text=True, timeout=120)
    assert loaded.stdout.strip() == "True", loaded.stderr


STARTS_LIGHT = """
import sys
import gcs.cli, gcs.run.fly, gcs.run.missions, gcs.sitl.vehicle_sim
print(sorted(m for m in ("numba", "vehicle_sim.server", "matplotlib") if m in sys.modules))
"""


def test_the_command_line_starts_without_numba_or_the_simulator() -> None:
    """What every formation command imports before it does anything: numba (0.25 s) is the
    station's kernels' to load, on a thread during a run, and the simulator's modules are
    its own process's; neither belongs to the start of `formation check`."""
    loaded = subprocess.run([sys.executable, "-c", STARTS_LIGHT], capture_output=True,
                            text=True, timeout=120)
    assert loaded.stdout.strip() == "[]", loaded.stdout + loaded.stderr


PARSES_LIGHT = """
import sys
import gcs.cli
gcs.cli.build_parser().parse_args(["run", "missions/paper_lemniscate.yaml"])
print(sorted(m for m in ("pydantic", "numpy", "pymavlink", "gcs.mission.schema", "gcs.run.fly")
             if m in sys.modules))
"""


def test_the_command_line_is_parsed_before_the_mission_schema_or_numpy_loads() -> None:
    """formation run starts its simulator once its arguments are parsed (gcs.sitl.early):
    the parser must not bring the schema, numpy or pymavlink (0.5 s) before it."""
    from tests.helpers.flight import ROOT

    loaded = subprocess.run([sys.executable, "-c", PARSES_LIGHT], capture_output=True,
                            text=True, timeout=120, cwd=ROOT)
    assert loaded.stdout.strip() == "[]", loaded.stdout + loaded.stderr
