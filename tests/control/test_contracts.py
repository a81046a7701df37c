"""The contracts of the control core's two plug-in points (gcs.control.protocols), passed by
every implementation: the shipped trajectory kinds in both yaw modes, the shipped law kinds
(`LAW_KINDS`), the templates (gcs.control.templates) and the worked example of
docs/custom_law.md. A new implementation is covered by adding it to `TRAJECTORIES` or `LAWS`.

Trajectory: a FlatOutput of finite (3,) vectors, each derivative the central difference of
the one before, the yaw what it says it is, a pure function of t.
Law: FleetCommand shapes and finite values, agents on their slots get exactly the slot's
acceleration and jerk with zero error, a displaced agent is pulled back, errors() is
command's error and changes nothing, the integral hook is there, and the ideal model (7)
xi'' = r converges onto the formation."""

from __future__ import annotations

import functools
import itertools
import math
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from gcs.control.formation import (
    PAPER_C31,
    PAPER_C32,
    FormationGraph,
    offset,
    offset_jerk,
    paper_formation,
)
from gcs.control.integral import PositionIntegral
from gcs.control.kinds import (
    LAW_KINDS,
    FormationLawKind,
    FormationSetup,
    command_problem,
    flat_problem,
)
from gcs.control.laws import PAPER_GAINS, Gains
from gcs.control.protocols import FleetCommand, FleetState, NeighbourDerivatives, Trajectory
from gcs.control.templates.law_template import SlotTracking
from gcs.control.templates.trajectory_template import Ellipse
from gcs.control.trajectory import (
    TRAJECTORY_KINDS,
    Circle,
    Hover,
    Lemniscate,
    WaypointPath,
    make_trajectory,
    unwrap,
)
from tests.control.doc_example import load_module


@functools.cache
def doc() -> ModuleType:
    """docs/custom_law.md's example module, from the page."""
    return load_module(Path(tempfile.mkdtemp(prefix="custom_law_")))


# -- trajectories ------------------------------------------------------------------------------
SHIPPED_PARAMS: dict[str, dict] = {
    "lemniscate": {"period": 30.0, "center": (0.5, -0.5)},
    "circle": {"radius": 2.0, "altitude": 1.0, "period": 15.0, "center": (1.0, -1.0),
               "clockwise": True, "phase": 0.4},
    "hover": {"position": (1.0, 2.0, 3.0)},
    "line": {"start": (0.0, 1.0, 1.5), "velocity": (-0.3, 0.4, 0.1)},
    "waypoints": {"waypoints": [(0, 0, 1), (2, 1, 1.5), (3, -1, 2), (0, -2, 1)],
                  "times": [0.0, 4.0, 7.0, 12.0]},
}
FIXED_YAW = -2.0


@dataclass(frozen=True)
class TrajectoryCase:
    build: Callable[[], Trajectory]
    yaw: str | float
    """"heading": the yaw is atan2(m'_y, m'_x) wherever the horizontal speed is not small;
    a number: the yaw is that constant angle, rad."""
    times: tuple[float, ...] = tuple(np.linspace(0.05, 11.95, 41))
    """Where to check, s: the interior of the waypoint path, off its knots."""


def _shipped(kind: str, yaw_mode: str) -> TrajectoryCase:
    params = {**SHIPPED_PARAMS[kind], "yaw_mode": yaw_mode, "yaw": FIXED_YAW}
    heading = yaw_mode == "heading" and kind != "hover"  # a hover has no heading
    return TrajectoryCase(lambda: make_trajectory(kind, **params),
                          "heading" if heading else FIXED_YAW)


TRAJECTORIES: dict[str, TrajectoryCase] = {
    **{f"{kind}-{mode}": _shipped(kind, mode)
       for kind in TRAJECTORY_KINDS for mode in ("heading", "fixed")},
    "template-ellipse": TrajectoryCase(
        lambda: Ellipse(semi_x=2.5, semi_y=1.0, period=20.0, center=[1.0, -0.5]), "heading"),
    "doc-wavy-circle": TrajectoryCase(
        lambda: doc().WavyCircle(radius=1.5, wave=0.3, period=12.0, yaw=4.0),
        math.atan2(math.sin(4.0), math.cos(4.0))),
}


def test_every_shipped_trajectory_kind_is_covered() -> None:
    assert set(SHIPPED_PARAMS) == set(TRAJECTORY_KINDS)


@pytest.fixture(params=sorted(TRAJECTORIES))
def case(request: pytest.FixtureRequest) -> TrajectoryCase:
    return TRAJECTORIES[request.param]


def test_sample_is_a_flat_output_of_finite_enu_vectors(case: TrajectoryCase) -> None:
    trajectory = case.build()
    for t in (-1.0, 0.0, *case.times, 1e3):
        out = trajectory.sample(t)
        assert flat_problem(out) is None, (t, flat_problem(out))
        assert -math.pi < out.yaw <= math.pi, (t, out.yaw)


def _central(trajectory: Trajectory, name: str, t: float, h: float) -> np.ndarray:
    return (np.asarray(getattr(trajectory.sample(t + h), name))
            - np.asarray(getattr(trajectory.sample(t - h), name))) / (2.0 * h)


def test_each_derivative_is_the_central_difference_of_the_one_before(
        case: TrajectoryCase) -> None:
    """h = 1e-4 s: truncation h^2/6 |f'''| < 1e-9 for these slow references and rounding
    ~ 1e-16 |f| / h, so 1e-6 (absolute, and relative for large values) catches any wrong
    factor or sign."""
    trajectory, h = case.build(), 1e-4
    chain = ("position", "velocity", "acceleration", "jerk", "snap")
    for t in case.times:
        out = trajectory.sample(t)
        for lower, upper in itertools.pairwise(chain):
            np.testing.assert_allclose(getattr(out, upper), _central(trajectory, lower, t, h),
                                       rtol=1e-6, atol=1e-6, err_msg=f"{upper} at t={t}")
        yaw_fd = (unwrap(out.yaw, trajectory.sample(t + h).yaw)
                  - unwrap(out.yaw, trajectory.sample(t - h).yaw)) / (2.0 * h)
        assert out.yaw_rate == pytest.approx(yaw_fd, rel=1e-6, abs=1e-6), t
        for lower, upper in (("yaw_rate", "yaw_acceleration"), ("yaw_acceleration", "yaw_jerk")):
            assert getattr(out, upper) == pytest.approx(
                float(_central(trajectory, lower, t, h)), rel=1e-6, abs=1e-6), (upper, t)


def test_the_yaw_is_what_the_kind_says(case: TrajectoryCase) -> None:
    trajectory = case.build()
    for t in case.times:
        out = trajectory.sample(t)
        if case.yaw == "heading":
            if math.hypot(out.velocity[0], out.velocity[1]) > 1e-2:
                heading = math.atan2(out.velocity[1], out.velocity[0])
                assert unwrap(heading, out.yaw) == pytest.approx(heading, abs=1e-12), t
        else:
            assert out.yaw == pytest.approx(case.yaw, abs=1e-12), t
            assert (out.yaw_rate, out.yaw_acceleration, out.yaw_jerk) == (0.0, 0.0, 0.0)


def test_sample_is_a_pure_function_of_t(case: TrajectoryCase) -> None:
    trajectory = case.build()
    times = list(case.times)
    first = {t: trajectory.sample(t) for t in times}
    for t in reversed(times):  # again, in another order
        again = trajectory.sample(t)
        for f in fields(again):
            np.testing.assert_array_equal(getattr(again, f.name), getattr(first[t], f.name))


# -- laws --------------------------------------------------------------------------------------
LAWS: dict[str, Callable[[], FormationLawKind]] = {
    **{f"shipped-{name}": (lambda kind=kind: kind) for name, kind in LAW_KINDS.items()},
    "template-slot-tracking": lambda: SlotTracking,
    "doc-bounded-slots": lambda: doc().BoundedSlots,
}


def _mesh() -> FormationGraph:
    """Leader 5, followers 6 and 7 on it, 8 reading both 6 and 7 (two neighbours)."""
    place = {5: np.zeros(3), 6: np.array([-1.0, 1.0, 0.0]), 7: np.array([-1.0, -1.0, 0.2]),
             8: np.array([-2.0, 0.0, 0.1])}
    edges = [(5, 6), (5, 7), (6, 8), (7, 8)]
    graph = FormationGraph([5, 6, 7, 8], 5, {(j, i): place[i] - place[j] for j, i in edges})
    graph.validate()
    return graph


def _setups() -> dict[str, Callable[[], FormationSetup]]:
    def paper() -> FormationSetup:
        graph = paper_formation()
        return FormationSetup(graph, Lemniscate(), {a: PAPER_GAINS for a in graph.vertices})

    def chain() -> FormationSetup:
        graph = FormationGraph.tree(1, {2: (1, PAPER_C31), 3: (2, PAPER_C32), 4: (3, PAPER_C31)})
        gains = {a: Gains.of([1.0, 1.2, 1.5], [1.4, 1.3, 2.0]) for a in graph.vertices}
        return FormationSetup(graph, Circle(radius=2.0, period=18.0), gains)

    def mesh() -> FormationSetup:
        graph = _mesh()
        gains = {a: Gains.of(1.0 + 0.1 * a, 1.5, ki=0.2, zone=0.05) for a in graph.vertices}
        # fixed yaw: a heading spins as a rest-to-rest path comes to a stop
        path = WaypointPath(waypoints=((0, 0, 1), (3, 1, 1.5), (5, -1, 1.2)), times=(0, 8, 16),
                            yaw_mode="fixed", yaw=0.5)
        return FormationSetup(graph, path, gains)

    def hover() -> FormationSetup:
        graph = FormationGraph.leader_centred(2, {1: [1.0, 0.0, 0.0], 3: [0.0, -1.0, 0.5]})
        return FormationSetup(graph, Hover(position=(1.0, 2.0, 1.5), yaw=2.5),
                              {a: PAPER_GAINS for a in graph.vertices})

    return {"paper": paper, "chain": chain, "mesh": mesh, "hover": hover}


SETUPS = _setups()


@pytest.fixture(params=sorted(LAWS))
def kind(request: pytest.FixtureRequest) -> FormationLawKind:
    return LAWS[request.param]()


@pytest.fixture(params=sorted(SETUPS))
def setup(request: pytest.FixtureRequest) -> FormationSetup:
    return SETUPS[request.param]()


@dataclass(frozen=True)
class Reference:
    """The formation flown perfectly at t, rows in the setup's order: slot xi_i* = m +
    R(psi_m) c_ni (11) with its derivatives, and the reference yaw with its own."""

    state: FleetState
    acceleration: np.ndarray
    jerk: np.ndarray
    yaw: np.ndarray  # (4,) psi, psi', psi'', psi'''


def reference(setup: FormationSetup, t: float) -> Reference:
    m = setup.trajectory.sample(t)
    place = setup.graph.offsets_from_leader()
    w = (m.yaw, m.yaw_rate, m.yaw_acceleration)
    rows = [(*offset(place[a], *w), offset_jerk(place[a], *w, m.yaw_jerk))
            for a in setup.agents]
    n = len(rows)
    state = FleetState(np.array([m.position + r[0] for r in rows]),
                       np.array([m.velocity + r[1] for r in rows]),
                       np.full(n, m.yaw), np.full(n, m.yaw_rate), np.full((n, 3), np.nan))
    return Reference(state, np.array([m.acceleration + r[2] for r in rows]),
                     np.array([m.jerk + r[3] for r in rows]),
                     np.array([m.yaw, m.yaw_rate, m.yaw_acceleration, m.yaw_jerk]))


def _shifted(state: FleetState, dx: np.ndarray, dv: np.ndarray | None = None,
             acceleration: np.ndarray | None = None) -> FleetState:
    return FleetState(state.position + dx, state.velocity + (0.0 if dv is None else dv),
                      state.yaw.copy(), state.yaw_rate.copy(),
                      state.acceleration if acceleration is None else acceleration)


def test_every_shipped_law_kind_is_covered() -> None:
    assert {f"shipped-{name}" for name in LAW_KINDS} <= set(LAWS)


def test_command_gives_every_row_finite_values_of_the_protocols_shapes(
        kind: FormationLawKind, setup: FormationSetup) -> None:
    rng = np.random.default_rng(3)
    n = len(setup.agents)
    law = kind(setup)
    ref = reference(setup, 2.0)
    for k in range(6):  # without and with measured derivatives, sample times, accelerations
        state = _shifted(ref.state, rng.normal(0, 0.3, (n, 3)), rng.normal(0, 0.2, (n, 3)),
                         rng.normal(0, 0.5, (n, 3)) if k % 2 else None)
        measured = None if k < 3 else NeighbourDerivatives(
            rng.normal(0, 0.3, (n, 3)), rng.normal(0, 0.3, (n, 3)), rng.normal(0, 0.1, n),
            np.zeros(n))
        t = 2.0 + 0.02 * k
        times = None if k in (0, 3) else t + rng.uniform(-0.02, 0.0, n)
        out = law.command(t, state, measured, times)
        assert command_problem(out, n) is None, command_problem(out, n)
        errors = law.errors(t, state, measured, times)
        assert errors.shape == (n, 3) and np.all(np.isfinite(errors))


def test_agents_on_their_slots_get_the_slot_acceleration_and_no_error(
        kind: FormationLawKind, setup: FormationSetup) -> None:
    """With every agent exactly on its slot, moving with it, the command is the slot's own
    acceleration and jerk (1e-9), the error is 0, and the yaw is the reference's; for the
    hover setup that is r = 0."""
    for t in (0.5, 3.0, 7.5):
        law, ref = kind(setup), reference(setup, t)
        out = law.command(t, ref.state)
        np.testing.assert_allclose(out.r, ref.acceleration, atol=1e-9, err_msg=f"r at {t}")
        np.testing.assert_allclose(out.r_dot, ref.jerk, atol=1e-9, err_msg=f"r' at {t}")
        np.testing.assert_allclose(out.error, 0.0, atol=1e-9)
        np.testing.assert_allclose(out.error_rate, 0.0, atol=1e-9)
        yaw = np.array([unwrap(ref.yaw[0], y) for y in out.yaw])
        np.testing.assert_allclose(yaw, ref.yaw[0], atol=1e-12)
        for column, name in enumerate(("yaw_rate", "yaw_acceleration", "yaw_jerk"), start=1):
            np.testing.assert_allclose(getattr(out, name), ref.yaw[column], atol=1e-12)


def test_a_displaced_agent_is_pulled_back_towards_its_slot(
        kind: FormationLawKind, setup: FormationSetup) -> None:
    n = len(setup.agents)
    ref = reference(setup, 4.0)
    for k in range(n):
        for d in (np.array([0.2, 0.0, 0.0]), np.array([0.0, -0.1, 0.05])):
            shift = np.zeros((n, 3))
            shift[k] = d
            out = kind(setup).command(4.0, _shifted(ref.state, shift))
            assert float(np.dot(out.r[k] - ref.acceleration[k], d)) < -0.5 * 0.1 * d @ d, k
            np.testing.assert_allclose(out.error[k], d, atol=1e-9)


def test_errors_are_commands_errors_and_change_nothing(
        kind: FormationLawKind, setup: FormationSetup) -> None:
    rng = np.random.default_rng(11)
    n = len(setup.agents)
    probed, plain = kind(setup), kind(setup)
    for tick in range(8):
        t = 1.0 + 0.02 * tick
        state = _shifted(reference(setup, t).state, rng.normal(0, 0.3, (n, 3)))
        elsewhere = _shifted(state, rng.normal(0, 0.5, (n, 3)))
        probed.errors(t, elsewhere)  # another state: must leave no trace
        errors = probed.errors(t, state)
        a, b = probed.command(t, state), plain.command(t, state)
        np.testing.assert_array_equal(errors, a.error)
        for f in fields(FleetCommand):
            np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name), f.name)


def test_the_integral_is_the_stations_hook(kind: FormationLawKind,
                                           setup: FormationSetup) -> None:
    n = len(setup.agents)
    law = kind(setup)
    assert isinstance(law.integral, PositionIntegral)
    assert law.integral.hold.shape == (n,)
    law.integral.hold[:] = True  # what the station does on saturated rows
    out = law.command(1.0, reference(setup, 1.0).state)
    assert command_problem(out, n) is None
    assert law.integral.z.shape == (n, 3) and law.integral.ki.shape == (n, 3)


def test_the_ideal_model_converges_onto_the_formation(kind: FormationLawKind,
                                                      setup: FormationSetup) -> None:
    """xi_i'' = r_i (7), r held over each 20 ms step, and the yaw flying the commanded psi_d
    with its derivatives over the step (an ideal yaw loop: the paper's followers place
    themselves by their neighbours' actual yaw), from 0.3 m off every slot: after 20 s every
    agent is within 5 mm of its slot, and the law says so."""
    rng = np.random.default_rng(5)
    law, dt = kind(setup), 0.02
    state = reference(setup, 0.0).state
    position = state.position + rng.uniform(-0.3, 0.3, state.position.shape)
    velocity = state.velocity.copy()
    yaw, yaw_rate = state.yaw.copy(), state.yaw_rate.copy()
    for k in range(1000):
        t = k * dt
        out = law.command(t, FleetState(position, velocity, yaw, yaw_rate,
                                        np.full(position.shape, np.nan)))
        position = position + velocity * dt + out.r * dt * dt / 2.0
        velocity = velocity + out.r * dt
        yaw = out.yaw + (out.yaw_rate + (out.yaw_acceleration + out.yaw_jerk * dt / 3.0)
                         * dt / 2.0) * dt
        yaw_rate = out.yaw_rate + (out.yaw_acceleration + out.yaw_jerk * dt / 2.0) * dt
    ref = reference(setup, 1000 * dt)
    slot_error = np.linalg.norm(position - ref.state.position, axis=1)
    assert np.max(slot_error) < 5e-3, slot_error
    assert np.max(np.linalg.norm(out.error, axis=1)) < 5e-3, out.error
