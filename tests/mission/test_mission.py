"""Mission files: the shipped missions load, malformed ones fail with one clear line."""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from gcs.control.formation import offset
from gcs.mission.loading import MissionError
from gcs.mission.schema import Mission, mission_json_schema
from gcs.run.missions import load_mission, parse_mission
from tests.helpers.flight import ROOT

MISSIONS = sorted((ROOT / "missions").glob("*.yaml"))

C = 1.4 * math.sin(math.pi / 4)

BASE: dict[str, Any] = {
    "name": "base",
    "vehicles": [
        {"id": 1, "start": {"x": 2.0, "y": -1.0}},
        {"id": 2, "start": {"x": 4.0, "y": -1.0}},
        {"id": 3, "start": {"x": 3.0, "y": 0.0}},
    ],
    "leader": 3,
    "formation": {"offsets": {1: [-C, C, 0.0], 2: [-C, -C, 0.0]}},
    "trajectory": {"kind": "lemniscate", "period": 50.0},
    "duration": 10.0,
}


def write(tmp_path: Path, data: Any) -> Path:
    path = tmp_path / "mission.yaml"
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
    return path


def mutate(change: Callable[[dict], None]) -> dict:
    data = copy.deepcopy(BASE)
    change(data)
    return data


def setter(path: str, value: Any) -> Callable[[dict], None]:
    """Set a dotted path (list indices as numbers) in the mission dict."""

    def change(data: dict) -> None:
        *parents, last = path.split(".")
        node: Any = data
        for p in parents:
            node = node[int(p)] if isinstance(node, list) else node.setdefault(p, {})
        if isinstance(node, list):
            node[int(last)] = value
        else:
            node[last] = value

    return change


def drop(key: str) -> Callable[[dict], None]:
    return lambda data: data.pop(key)


def edges(*triples: tuple[int, int, list[float]], extra: int = 0) -> Callable[[dict], None]:
    def change(data: dict) -> None:
        data["formation"] = {"edges": [{"from": j, "to": i, "offset": c} for j, i, c in triples]}
        for k in range(extra):
            data["vehicles"].append({"id": 4 + k})

    return change


def four_vehicles(data: dict) -> None:
    data["vehicles"].append({"id": 4})


def duplicate_sysid(data: dict) -> None:
    data["vehicles"][1]["id"] = 1


BAD_YAML = "name: x\nvehicles:\n  - id: 1\n    start: {x: 1, y: [2}\nleader: 1\n"
DUPLICATE_KEY = "name: x\nduration: 1\nleader: 1\nduration: 2\n"
MAPPING_KEY = "name: x\nvehicles:\n  - ? {id: 1}\n    : 2\n"

# (case id, mission data or text or a change to BASE, expected field path, message fragment)
MALFORMED: list[tuple[str, Any, str, str]] = [
    ("wrong type", setter("duration", "long"), "duration", "must be a number"),
    ("bool for a number", setter("gains.position.kp", True), "gains.position.kp", "a number > 0"),
    ("nan", setter("duration", float("nan")), "duration", "finite"),
    ("missing leader", drop("leader"), "leader", "required"),
    ("missing trajectory", drop("trajectory"), "trajectory", "required"),
    ("leader not a vehicle", setter("leader", 7), "leader", "7 is not a vehicle id"),
    ("unknown top-level key", setter("speed", 3), "speed", "unknown key (expected one of: name,"),
    ("unknown nested key", setter("gains.position.kx", 1), "gains.position.kx",
     "unknown key (expected one of: kp, kd, ki, integral_limit, integral_zone, integral_frame)"),
    ("unknown key in a list item", setter("vehicles.0.start.w", 1), "vehicles.0.start.w",
     "expected one of: x, y, z, yaw_deg"),
    ("unknown trajectory param", setter("trajectory.speed", 1), "trajectory.speed",
     "expected one of: yaw_mode, yaw, min_heading_speed, kind, amplitude_x"),
    ("link loss over 1", setter("link", {"loss": 1.5}), "link.loss", "1"),
    ("unknown link key", setter("link", {"latency": 3}), "link.latency", "unknown key"),
    ("negative link delay", setter("link", {"uplink": {"delay_ms": -1}}),
     "link.uplink.delay_ms", "0"),
    ("link of no vehicle", setter("link", {"vehicles": {9: {"loss": 0.1}}}),
     "link.vehicles.9", "9 is not a vehicle id"),
    ("outage of no vehicle",
     setter("link", {"outages": [{"vehicle": 9, "at_s": 3, "duration_s": 2}]}),
     "link.outages.0.vehicle", "9 is not a vehicle id"),
    ("outage of no duration",
     setter("link", {"outages": [{"vehicle": 1, "at_s": 3, "duration_s": 0}]}),
     "link.outages.0.duration_s", "0"),
    ("outage of an unknown direction",
     setter("link", {"outages": [{"vehicle": 1, "at_s": 3, "duration_s": 1, "direction": "up"}]}),
     "link.outages.0.direction", "uplink"),
    ("radio with a tcp vehicle",
     lambda d: (d["vehicles"][0].update(connection="tcp:127.0.0.1:5760"),
                d.update(link={"delay_ms": 20}, clock={"mode": "realtime"})),
     "vehicles.0.connection", "needs udpin: connections"),
    ("signing key in the mission", setter("signing", {"key": "abc"}), "signing.key",
     "unknown key"),
    ("signing with two sources", setter("signing", {"key_file": "k", "key_env": "K"}),
     "signing", "exactly one of key_file and key_env"),
    ("disconnected graph",
     edges((3, 2, [-1, 0, 0]), (4, 1, [0, 1, 0]), (1, 4, [0, -1, 0]), extra=1),
     "formation", "not connected"),
    ("inconsistent labels c_ji != -c_ij",
     edges((3, 1, [0, 1, 0]), (3, 2, [0, -1, 0]), (1, 2, [0, -2, 0]), (2, 1, [0, 1, 0])),
     "formation", "is not -c_"),
    ("cycle labels not summing to zero",
     edges((3, 1, [0, 1, 0]), (3, 2, [0, -1, 0]), (1, 2, [0, -1.5, 0])),
     "formation", "do not sum to zero"),
    ("negative gain", setter("gains.position.kp", -1.0), "gains.position.kp", "must be > 0"),
    ("zero gain", setter("gains.attitude.kd", 0), "gains.attitude.kd", "must be > 0"),
    ("zero gain on one axis", setter("gains.per_agent", {1: {"position": {"kd": [1, 0, 1]}}}),
     "gains.per_agent.1.position.kd", "must be > 0"),
    ("gain vector too short", setter("gains.position.kd", [1, 2]), "gains.position.kd",
     "a list of 3 finite numbers"),
    ("per-agent gains of no vehicle", setter("gains.per_agent", {9: {"attitude": {"kp": 1}}}),
     "gains.per_agent.9", "9 is not a vehicle id"),
    ("zero duration", setter("duration", 0), "duration", "must be > 0"),
    ("unknown trajectory kind", setter("trajectory.kind", "spiral"), "trajectory.kind",
     "unknown trajectory kind 'spiral' (expected one of: lemniscate, circle"),
    ("missing trajectory kind", setter("trajectory", {"period": 3}), "trajectory.kind",
     "required (one of: lemniscate,"),
    ("bad trajectory param", setter("trajectory.period", -5), "trajectory.period", "must be > 0"),
    ("bad trajectory vector", setter("trajectory.center", [1, 2, 3]), "trajectory.center",
     "a list of 2 finite numbers [x, y]"),
    ("waypoint times not increasing",
     setter("trajectory", {"kind": "waypoints", "waypoints": [[0, 0, 1], [1, 0, 1]],
                           "times": [2, 1]}),
     "trajectory.times", "must be strictly increasing"),
    ("waypoint times miscounted",
     setter("trajectory", {"kind": "waypoints", "waypoints": [[0, 0, 1], [1, 0, 1]],
                           "times": [0, 1, 2]}),
     "trajectory.times", "expected 2 times (one per waypoint), got 3"),
    ("misspelt key", setter("duraton", 5), "duraton", "unknown key (did you mean 'duration'?)"),
    ("duplicated sysid", duplicate_sysid, "vehicles.1.id", "duplicate sysid 1 (also vehicles.0)"),
    ("sysid out of range", setter("vehicles.0.id", 255), "vehicles.0.id", "must be <= 254"),
    ("bad YAML syntax", BAD_YAML, "line 4, column 24", "invalid YAML"),
    ("duplicate YAML key", DUPLICATE_KEY, "line 4, column 1", "duplicate key 'duration'"),
    ("a mapping as a key", MAPPING_KEY, "line 3, column 7", "a key must be a name, got dict"),
    ("not a mapping", "- just\n- a list\n", "mission", "must be a mapping"),
    ("empty file", "", "mission", "empty"),
    ("bad connection string", setter("vehicles.0.connection", "udp-in:127.0.0.1:14540"),
     "vehicles.0.connection", "must be 'spawn' or a pymavlink connection string"),
    ("connection port out of range", setter("vehicles.0.connection", "tcp:127.0.0.1:70000"),
     "vehicles.0.connection", "port must be 1..65535"),
    ("connection used twice",
     lambda d: [v.update(connection="udpin:127.0.0.1:14540") for v in d["vehicles"][:2]],
     "vehicles.1.connection", "already used by vehicle 1"),
    ("follower not in the graph", four_vehicles, "formation",
     "vehicle 4 is not in the formation graph"),
    ("offset of a non-vehicle", setter("formation.offsets", {1: [0, 1, 0], 2: [0, -1, 0],
                                                             5: [1, 1, 0]}),
     "formation.offsets.5", "5 is not a vehicle id"),
    ("offset for the leader", setter("formation.offsets", {1: [0, 1, 0], 2: [0, -1, 0],
                                                           3: [0, 0, 0]}),
     "formation.offsets.3", "the leader has no offset"),
    ("both offsets and edges", setter("formation.edges", [{"from": 3, "to": 1,
                                                          "offset": [0, 1, 0]}]),
     "formation", "give exactly one of 'offsets'"),
    ("edge to a non-vehicle", edges((3, 1, [0, 1, 0]), (3, 2, [0, -1, 0]), (3, 8, [1, 0, 0])),
     "formation.edges.2.to", "8 is not a vehicle id"),
    ("rate_hz zero", setter("rate_hz", 0), "rate_hz", "must be > 0"),
    ("filter at Nyquist", setter("estimation.filter_hz", 25.0), "estimation.filter_hz",
     "must be below half the outer-loop rate (25 Hz), got 25"),
    ("filter zero", setter("estimation.filter_hz", 0.0), "estimation.filter_hz", "> 0"),
    ("predict unknown", setter("estimation.predict", "sometimes"), "estimation.predict",
     "'auto', 'on' or 'off'"),
    ("setpoint stamp unknown", setter("vehicle", {"setpoint_stamp": "maybe"}),
     "vehicle.setpoint_stamp", "'honour' or 'ignore'"),
    ("negative ki", setter("gains.position.ki", -0.1), "gains.position.ki", "must be >= 0"),
    ("ki above kp kd", setter("gains.position.ki", 1.5), "gains",
     "ki 1.5 must be below kp kd = 1"),
    ("rate_hz negative", setter("rate_hz", -50), "rate_hz", "must be > 0, got -50"),
    ("start below ground", setter("vehicles.0.start.z", -1), "vehicles.0.start.z",
     "must be >= 0"),
    ("mapping unknown", setter("mapping", "magic"), "mapping", "must be 'paper' or 'exact'"),
    ("thrust below weight", setter("vehicle", {"mass": 1.0, "max_thrust": 9.0}),
     "vehicle.max_thrust", "must exceed the weight m g = 9.810 N"),
    ("lockstep with ardupilot", lambda d: d.update(autopilot="ardupilot",
                                                   clock={"mode": "lockstep"}),
     "clock.mode", "use realtime"),
    ("lockstep with an external vehicle",
     lambda d: d.update(vehicles=[*d["vehicles"][:2], {"id": 3, "connection": "tcp:h:5760"}],
                        clock={"mode": "lockstep"}),
     "clock.mode", "vehicles [3] are external"),
    ("safe action unknown", setter("safety", {"safe_action": "panic"}), "safety.safe_action",
     "must be 'hold' or 'land'"),
    ("missed tick fraction above 1", setter("safety", {"max_missed_tick_fraction": 2}),
     "safety.max_missed_tick_fraction", "must be <= 1"),
    ("telemetry age bound zero", setter("safety", {"max_telemetry_age_s": 0}),
     "safety.max_telemetry_age_s", "must be > 0"),
    ("mocap without px4", setter("vehicle", {"positioning": "mocap"}), "vehicle.positioning",
     "needs vehicle.simulator 'px4', got 'vehicle_sim'"),
    ("station on mocap without mocap", setter("estimation.position", "mocap"),
     "estimation.position", "needs vehicle.positioning 'mocap', got 'gps'"),
    ("position source unknown", setter("estimation.position", "gps"), "estimation.position",
     "'estimate' or 'mocap'"),
    ("tilt limit zero", setter("safety", {"max_tilt_deg": 0}), "safety.max_tilt_deg",
     "must be > 0"),
    ("tilt limit past upside down", setter("safety", {"max_tilt_deg": 200}),
     "safety.max_tilt_deg", "must be <= 180"),
    ("vehicle_sim parameter unknown", setter("vehicle", {"params": {"ATC_INPUT_TC": 0.1}}),
     "vehicle.params.ATC_INPUT_TC", "not a vehicle_sim parameter"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("data", "field", "fragment"),
    [pytest.param(data, field, fragment, id=name) for name, data, field, fragment in MALFORMED],
)
def test_malformed_mission_is_one_line(
    tmp_path: Path, data: Any, field: str, fragment: str
) -> None:
    if callable(data):
        data = mutate(data)
    path = write(tmp_path, data)
    with pytest.raises(MissionError) as info:
        load_mission(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: {field}: "), message
    assert fragment in message, message


def test_enough_malformed_cases() -> None:
    assert len(MALFORMED) >= 15


def test_base_is_valid(tmp_path: Path) -> None:
    """The malformed cases fail because of their change, not because BASE is broken."""
    mission = load_mission(write(tmp_path, BASE))
    assert mission.leader == 3 and mission.ids == [1, 2, 3]


def test_missing_file_names_it(tmp_path: Path) -> None:
    path = tmp_path / "nope.yaml"
    with pytest.raises(MissionError, match=f"^{path}: no such mission file$"):
        load_mission(path)


@pytest.mark.parametrize("path", MISSIONS, ids=[p.name for p in MISSIONS])
def test_shipped_mission_loads(path: Path) -> None:
    mission = load_mission(path)
    graph = mission.graph()
    assert sorted(graph.vertices) == sorted(mission.ids)
    assert graph.leader == mission.leader
    for agent in mission.ids:
        gains, att_kp, att_kd = mission.gains_for(agent)
        assert np.all(gains.kp > 0) and np.all(gains.kd > 0)
        assert att_kp.shape == (3,) and att_kd.shape == (3,)
    sample = mission.build_trajectory().sample(0.0)
    assert np.all(np.isfinite(sample.position))
    # The record's mission.yaml (every default filled in) loads back to the same mission.
    again = parse_mission(yaml.safe_load(yaml.safe_dump(mission.resolved())), "resolved")
    assert again == mission


def test_shipped_missions_are_all_there() -> None:
    names = {p.stem for p in MISSIONS}
    assert {"paper_lemniscate", "hexagon_circle", "chain", "waypoints", "swarm25",
            "px4_sitl", "ardupilot_sitl"} <= names  # fmt: skip
    assert len(load_mission(MISSIONS[0].parent / "swarm25.yaml").vehicles) == 25


def test_paper_mission_is_section_5() -> None:
    m = load_mission(MISSIONS[0].parent / "paper_lemniscate.yaml")
    assert m.leader == 3 and m.ids == [1, 2, 3]
    offsets = m.formation.offsets
    assert offsets is not None
    s, c = math.sin(math.pi / 4), math.cos(math.pi / 4)
    np.testing.assert_allclose(offsets[1], [-1.4 * s, 1.4 * c, 0.0], atol=1e-13)
    np.testing.assert_allclose(offsets[2], [-1.4 * s, -1.4 * c, 0.0], atol=1e-13)
    t = m.trajectory
    assert (t.kind, t.amplitude_x, t.amplitude_y, t.altitude, t.period) == (
        "lemniscate", 3.0, 1.5, 1.5, 50.0
    )  # fmt: skip
    for agent in m.ids:
        gains, att_kp, att_kd = m.gains_for(agent)
        np.testing.assert_array_equal(gains.kp, [1, 1, 1])
        np.testing.assert_array_equal(gains.kd, [1, 1, 1])
        np.testing.assert_array_equal(att_kp, [2, 2, 2])
        np.testing.assert_array_equal(att_kd, [3, 3, 3])
    assert m.vehicle.mass == 0.42 and m.rate_hz == 50 and m.duration == 100.0
    assert (m.clock.mode, m.mapping) == ("lockstep", "paper")
    assert m.evaluation_window() == 50.0
    # The leader starts under m(0) = (3, 0) with the initial heading pi/2, and every follower
    # within 5 cm (horizontally) of its slot m(0) + R(psi_n(0)) c_3i.
    flat = m.build_trajectory().sample(0.0)
    assert flat.yaw == pytest.approx(math.pi / 2)
    for v in m.vehicles:
        assert v.start.z == 0.0 and v.start.yaw_deg == pytest.approx(90.0)
        c_ni = np.zeros(3) if v.id == m.leader else np.array(offsets[v.id])
        slot = flat.position + offset(c_ni, flat.yaw, flat.yaw_rate, flat.yaw_acceleration)[0]
        assert math.dist(slot[:2], (v.start.x, v.start.y)) < 0.05, (v.id, slot)


def test_shipped_starts_are_near_their_slots() -> None:
    """For spawned missions the starts were computed by hand: check them against the
    trajectory and the graph (within 0.1 m horizontally)."""
    for path in MISSIONS:
        m = load_mission(path)
        if any(v.connection != "spawn" for v in m.vehicles):
            continue
        flat = m.build_trajectory().sample(0.0)
        slots = m.graph().offsets_from_leader()
        for v in m.vehicles:
            slot = flat.position + offset(slots[v.id], flat.yaw, 0.0, 0.0)[0]
            assert math.dist(slot[:2], (v.start.x, v.start.y)) < 0.1, (path.name, v.id, slot)


def test_defaults_and_overrides(tmp_path: Path) -> None:
    data = mutate(
        setter("gains", {"position": {"kp": [1, 2, 3]},
                         "per_agent": {2: {"position": {"kd": 4}, "attitude": {"kp": 5}}}})
    )  # fmt: skip
    m = load_mission(write(tmp_path, data))
    g1, a1_kp, _ = m.gains_for(1)
    np.testing.assert_array_equal(a1_kp, [2, 2, 2])
    np.testing.assert_array_equal(g1.kp, [1, 2, 3])
    np.testing.assert_array_equal(g1.kd, [1, 1, 1])
    g2, a2_kp, a2_kd = m.gains_for(2)
    np.testing.assert_array_equal(g2.kp, [1, 2, 3])  # not overridden: the default
    np.testing.assert_array_equal(g2.kd, [4, 4, 4])
    np.testing.assert_array_equal(a2_kp, [5, 5, 5])
    np.testing.assert_array_equal(a2_kd, [3, 3, 3])
    with pytest.raises(KeyError):
        m.gains_for(9)
    r = m.resolved()
    assert r["origin"] == {"lat": 47.397742, "lon": 8.545594, "alt": 488.0}
    assert r["clock"] == {"mode": "realtime", "speed": 1.0}
    assert r["vehicles"][0]["connection"] == "spawn"
    assert r["trajectory"]["amplitude_x"] == 3.0 and r["trajectory"]["center"] == [0.0, 0.0]
    assert (r["mapping"], r["autopilot"], r["end_action"]) == ("paper", "px4", "land")
    assert r["signing"] is None and r["takeoff"] is None
    assert r["link"]["seed"] == 0 and r["link"]["vehicles"] == {} and r["link"]["loss"] is None
    assert not m.link.active(m.ids)  # an empty block is a perfect link: no relay
    assert m.evaluation_window() == 10.0  # the flight is shorter than the period


def test_link_levels_the_more_specific_wins(tmp_path: Path) -> None:
    data = mutate(setter("link", {
        "delay_ms": 20, "jitter_ms": 10, "uplink": {"loss": 0.1, "delay_ms": 30},
        "vehicles": {2: {"delay_ms": 5, "downlink": {"jitter_ms": 3}, "uplink": {"loss": 0}}},
    }))  # fmt: skip
    m = load_mission(write(tmp_path, data))
    up1, down1 = m.link.impairments(1)
    assert (up1.delay_s, up1.jitter_s, up1.loss) == (0.030, 0.010, 0.1)
    assert (down1.delay_s, down1.jitter_s, down1.loss) == (0.020, 0.010, 0.0)
    up2, down2 = m.link.impairments(2)
    assert (up2.delay_s, up2.jitter_s, up2.loss) == (0.005, 0.010, 0.0)
    assert (down2.delay_s, down2.jitter_s) == (0.005, 0.003)
    assert m.link.active(m.ids)
    assert load_mission(write(tmp_path, m.resolved())).link == m.link


def test_edges_form_builds_the_general_graph(tmp_path: Path) -> None:
    """A tree plus an extra, consistent edge (R1 reads both R3 and R2)."""
    data = mutate(edges((3, 2, [-1, -1, 0]), (2, 1, [0, 2, 0]), (3, 1, [-1, 1, 0])))
    graph = load_mission(write(tmp_path, data)).graph()
    assert graph.neighbours(1) == [2, 3] and graph.neighbours(2) == [3]
    np.testing.assert_allclose(graph.offsets_from_leader()[1], [-1, 1, 0])
    np.testing.assert_allclose(
        graph.laplacian(), [[2, -1, -1], [0, 1, -1], [0, 0, 0]]
    )  # fmt: skip


def test_json_schema_describes_the_file() -> None:
    schema = mission_json_schema()
    json.dumps(schema)
    props = schema["properties"]
    assert {"vehicles", "leader", "formation", "trajectory", "gains", "clock"} <= set(props)
    assert "description" in props["rate_hz"] and "50" in props["rate_hz"]["description"]
    assert schema["additionalProperties"] is False
    assert "from" in schema["$defs"]["Edge"]["properties"]


def test_mission_equality_is_by_value(tmp_path: Path) -> None:
    a = load_mission(write(tmp_path, BASE))
    b = Mission.model_validate(copy.deepcopy(BASE))
    assert a == b
