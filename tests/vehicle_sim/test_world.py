"""The simulated world: drag and rotor lag against their formulas, the world's configuration
errors, and the steady wind against the PD law's prediction in a real flight."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from gcs.record.log_csv import load_log
from tests.helpers.flight import MISSIONS, ROOT, fly, formation
from vehicle_sim.airframes import AIRFRAMES
from vehicle_sim.world import WorldConfig, parse_world, world_array
from vehicle_sim.world_kernel import aero_force, motor_step

PAPER = AIRFRAMES["paper"]


def _state(q_wxyz: np.ndarray, v_ned: np.ndarray) -> np.ndarray:
    s = np.zeros(13)
    s[3:6] = v_ned
    s[6:10] = q_wxyz
    return s


def test_aero_force_is_rotorpys_rotor_and_frame_drag_in_body_axes() -> None:
    w = world_array(WorldConfig(aerodynamics=True), PAPER, 0.002)
    rot = Rotation.from_euler("ZYX", [0.7, 0.2, -0.3])
    v, wind = np.array([1.0, -2.0, 0.5]), np.array([3.0, 1.0, -0.2])
    out = np.zeros(3)
    aero_force(_state(rot.as_quat(scalar_first=True), v), 1700.0, wind, w, out)
    air = rot.apply(v - wind, inverse=True)
    k = np.array([PAPER.rotor_drag, PAPER.rotor_drag, PAPER.induced_inflow])
    body = -1700.0 * k * air - np.linalg.norm(air) * np.array(PAPER.parasitic_drag) * air
    np.testing.assert_allclose(out, rot.apply(body), rtol=1e-12, atol=1e-15)


def test_rotors_lag_by_their_time_constant_and_saturate() -> None:
    tau = 0.05
    w = world_array(WorldConfig(motors=True, motor_time_constant=tau), PAPER, 0.002)
    omega = np.zeros(4)
    torque = np.zeros(3)
    hover = PAPER.weight
    for _ in range(round(tau / 0.002)):  # one time constant of a step to hover thrust
        torque[:] = 0.0
        f = motor_step(omega, hover, torque, w)
    # the speed is 1 - 1/e of the way there; the thrust goes with its square
    target = math.sqrt(hover / 4 / PAPER.thrust_coefficient)
    assert omega[0] == pytest.approx(target * (1 - math.exp(-1)), rel=1e-9)
    assert f == pytest.approx(hover * (1 - math.exp(-1)) ** 2, rel=1e-9)
    # a roll torque beyond what the rotors can give saturates at the rotor limits
    omega[:] = target
    for _ in range(2000):
        torque[:] = (10.0, 0.0, 0.0)
        f = motor_step(omega, hover, torque, w)
    a = PAPER.arm_length / math.sqrt(2)
    # two rotors at full thrust, two at their hover share's complement (clipped at 0)
    assert torque[0] == pytest.approx(2 * a * PAPER.rotor_max_thrust, rel=1e-6)


@pytest.mark.parametrize(("text", "message"), [
    ('{"wind": 3}', "--world: wind: expected a list of 3 finite numbers"),
    ('{"winds": [1, 2, 3]}', "--world: winds: unknown key"),
    ('{"turbulence": {"intensity": "stormy"}}', "--world: turbulence.intensity: expected"),
    ('{"sensors": {"position": [1, 2]}}', "--world: sensors.position: expected a list of 3"),
    ('{"motor_time_constant": 0}', "--world: motor_time_constant: expected a number > 0"),
    ("[1", "--world: not JSON"),
])
def test_bad_world_is_one_line_with_exit_2(text: str, message: str) -> None:
    proc = subprocess.run([sys.executable, "-m", "vehicle_sim", "--world", text,
                           "--listen-base", "1", "--quiet"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr


@pytest.mark.parametrize(("block", "field"), [
    ({"environment": {"wind": [1, 2]}}, "environment.wind: must be a list of 3"),
    ({"environment": {"turbulence": {"intensity": "stormy"}}},
     "environment.turbulence.intensity"),
    ({"vehicle": {"airframe": "jumbo"}}, "vehicle.airframe"),
    ({"vehicle": {"motors": {"time_constant": -1}}}, "vehicle.motors"),
    ({"vehicle": {"sensors": {"delay": -0.1}}}, "vehicle.sensors.delay: must be >= 0"),
])
def test_bad_world_in_a_mission_names_the_field(tmp_path: Path, block: dict, field: str
                                                 ) -> None:
    from gcs.mission.loading import MissionError, parse_mission

    data = yaml.safe_load((ROOT / "missions" / "paper_lemniscate.yaml").read_text())
    data.update(block)
    with pytest.raises(MissionError) as err:
        parse_mission(data, "m.yaml")
    assert field in str(err.value) and "\n" not in str(err.value)


def test_bad_world_in_a_mission_file_is_one_line_and_exit_2(tmp_path: Path) -> None:
    data = yaml.safe_load((ROOT / "missions" / "paper_lemniscate.yaml").read_text())
    data["environment"] = {"wind": [3.0, "east", 0.0]}
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(data))
    proc = formation("check", str(path))
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"formation: {path}: environment.wind: must be a list of 3 " \
        "finite numbers [x, y, z], got [3.0, 'east', 0.0]"


def test_paper_world_passes_nothing_to_the_simulator() -> None:
    from gcs.mission.loading import load_mission

    assert load_mission(ROOT / "missions" / "paper_lemniscate.yaml").world() is None
    assert parse_world(None) == WorldConfig()


def test_steady_wind_leaves_the_pd_laws_steady_error(tmp_path: Path) -> None:
    """A 3 m/s east wind on the drag of a hovering quad: the leader's law (17) settles where
    k_p e balances the drag per unit mass, e = d / (m k_p) downwind (and so does a follower
    that takes its neighbour's measured acceleration). d from the airframe: rotor drag at
    hover speed, sum omega k_d w, plus frame drag c_D w^2."""
    summary = fly(MISSIONS / "hover_wind_pd.yaml", tmp_path / "run", "--duration", "30",
                  "--no-figures")
    assert summary["status"] == "finished"
    log = load_log(tmp_path / "run")
    wind = 3.0
    omega = math.sqrt(PAPER.weight / 4 / PAPER.thrust_coefficient)
    d = 4 * omega * PAPER.rotor_drag * wind + PAPER.parasitic_drag[0] * wind**2
    predicted = d / (PAPER.mass * 1.0)  # k_p = 1 (the paper's gain, the mission's default)
    late = log["t"] >= 20.0
    for agent in (1, 2, 3):
        e = log[f"a{agent}_error"][late]
        print(agent, "steady error along the wind mm", 1e3 * e[:, 0].mean(), "predicted",
              1e3 * predicted, "spread mm", 1e3 * np.ptp(e[:, 0]))
        assert e[:, 0].mean() == pytest.approx(predicted, rel=0.2)
        assert np.ptp(e[:, 0]) < 0.01 * predicted  # settled
        assert abs(e[:, 1]).max() < 0.01 * predicted  # nothing across the wind
