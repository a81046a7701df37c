"""Mission files: the top of the YAML schema (pydantic v2) and the mission's derived
quantities.

A mission is one YAML mapping; every key is described (with its default) in the Field
descriptions of :class:`Mission` and of its blocks (``gcs.mission.vehicles``,
``gcs.mission.formation``, ``gcs.mission.trajectory``, ``gcs.mission.gains``,
``gcs.mission.clock``, ``gcs.mission.estimation``, ``gcs.mission.link``,
``gcs.mission.signing``; value types in ``gcs.mission.types``), and ``formation schema``
prints the JSON schema for editors. Frames are the paper's: ENU world (x east, y north,
z up, m) and yaw counter-clockwise from east.
Unknown keys anywhere are errors. Reading a file, the cross checks and the one-line errors
(``load_mission``, ``parse_mission``, ``MissionError``) live in :mod:`gcs.mission.loading`.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, field_validator

from gcs.control.formation import FormationGraph
from gcs.control.kinds import LAW_KINDS, PAPER, build_trajectory, name_problem
from gcs.control.laws import Gains
from gcs.control.protocols import Trajectory
from gcs.mission.clock import Clock, Safety
from gcs.mission.estimation import Estimation
from gcs.mission.formation import Formation
from gcs.mission.gains import AgentGains, GainsConfig
from gcs.mission.link import LinkConfig
from gcs.mission.signing import SigningConfig
from gcs.mission.trajectory import CustomTrajectoryConfig, TrajectoryConfig
from gcs.mission.types import Block, Number, Positive
from gcs.mission.vehicles import Origin, Takeoff, Vehicle, VehicleConfig
from gcs.mission.world import Environment, world_json
from gcs.record.expectations import Expect

__all__ = ["Mission", "mission_json_schema"]


class Mission(Block):
    """A formation flight: who flies, in what formation, along which m(t), with which gains."""

    name: str = Field(min_length=1, description="Short name, used for the run folder.")
    description: str = Field("", description="Free text.")
    origin: Origin = Field(default_factory=Origin, description="Geodetic origin of ENU.")
    vehicles: list[Vehicle] = Field(min_length=1, description="The agents.")
    leader: int = Field(strict=True, description="Id of the leader R_n (tracks m(t)).")
    formation: Formation = Field(description="The formation graph: offsets or edges.")
    trajectory: TrajectoryConfig = Field(
        description="The leader's reference m(t): a shipped kind, or a user's by dotted path "
        "'module:Class' (gcs.control.protocols.Trajectory) with its parameters.",
    )
    law: str = Field(
        PAPER,
        description="The outer-loop formation law: 'paper' (default) the paper's (17) for the "
        "leader and (23) for the followers; or a user's by dotted path 'module:Class' "
        "(gcs.control.protocols.FormationLaw).",
    )
    gains: GainsConfig = Field(
        default_factory=GainsConfig,
        description="Position and attitude gains; defaults are the paper's (1, 1; 2, 3).",
    )
    mapping: Literal["paper", "exact"] = Field(
        "paper",
        description="r -> attitude+thrust: 'paper' (default) the linearised (6); 'exact' the "
        "thrust-vector mapping F = m|r + g e3|.",
    )
    rate_hz: Annotated[Positive, Field(le=1000)] = Field(
        50.0, description="Outer loop rate, Hz. Default 50."
    )
    duration: Positive = Field(description="Flight time, s (> 0).")
    clock: Clock = Field(default_factory=Clock, description="Real time (default) or lockstep.")
    autopilot: Literal["px4", "ardupilot"] = Field(
        "px4", description="Wire profile: 'px4' (default; also vehicle_sim) or 'ardupilot'."
    )
    setpoint_rate_mask: Annotated[int, Field(ge=0, le=7)] | None = Field(
        None,
        description="The body-rate bits of SET_ATTITUDE_TARGET's type_mask sent to every "
        "vehicle (1 roll, 2 pitch, 4 yaw rate ignored), in place of the autopilot profile's "
        "(px4: 3; vehicle_sim, ardupilot: 0; docs/autopilots.md says why): for measuring what "
        "each costs. Default: the profile's.",
    )
    hover_thrust: Literal["param", "estimate"] = Field(
        "param",
        description="'param' (default): read MPC_THR_HOVER/MOT_THST_HOVER; 'estimate': learn "
        "it in flight from commanded thrust vs measured specific force.",
    )
    rotor_drag: Literal["none", "estimate"] = Field(
        "none",
        description="'none' (default; the paper's model has no drag) or 'estimate': learn the "
        "rotor drag coefficient in flight from the accelerometer and add it to the thrust "
        "vector (real and ArduPilot SITL vehicles).",
    )
    neighbour_acceleration: Literal["commanded", "measured"] = Field(
        "commanded",
        description="xi_j'' in (23): 'commanded' (default) the neighbour's r_j; 'measured' "
        "from its telemetry.",
    )
    estimation: Estimation = Field(
        default_factory=Estimation,
        description="Low-pass filtering of the measured acceleration and specific force.",
    )
    drag_compensation: Annotated[Number, Field(ge=0)] = Field(
        0.0,
        description="c, 1/s: linear drag per unit mass the station feeds forward (asks for "
        "r + c v). Default 0 (the paper's drag-free model); PX4 SIH has SIH_KDV / SIH_MASS = 1.",
    )
    attitude_lead_s: Annotated[Number, Field(ge=0, le=1)] = Field(
        0.0,
        description="tau, s: the attitude is asked for tau ahead (r_h + tau r_h'), for an "
        "attitude loop that ignores the rate feed-forward and lags by about tau (PX4: "
        "1 / MC_ROLL_P). Default 0.",
    )
    end_action: Literal["land", "hold"] = Field(
        "land", description="After `duration`: 'land' (default) or 'hold'."
    )
    vehicle: VehicleConfig = Field(
        default_factory=VehicleConfig, description="Airframe of spawned vehicles."
    )
    environment: Environment = Field(
        default_factory=Environment,
        description="Wind and turbulence around spawned vehicle_sim vehicles (they push only "
        "with vehicle.aerodynamics). Default still air.",
    )
    takeoff: Takeoff | None = Field(None, description="Optional climb first. Default none.")
    safety: Safety = Field(
        default_factory=Safety, description="Real-time deadlines and the safe action.")
    expect: Expect | None = Field(
        None,
        description="What the flight must show (error bounds per role, minimum separation); "
        "a violated expectation ends the run out_of_tolerance, exit code 1. Default none.",
    )
    link: LinkConfig = Field(
        default_factory=LinkConfig,
        description="A simulated radio between station and vehicles (loss, delay, jitter, "
        "duplication, bandwidth). Default: a perfect link.",
    )
    signing: SigningConfig | None = Field(
        None,
        description="MAVLink 2 signing with a key from a file or the environment: the station "
        "signs everything and accepts only signed frames. Default none.",
    )

    @field_validator("law")
    @classmethod
    def _law_name(cls, law: str) -> str:
        problem = name_problem(law, tuple(LAW_KINDS))
        if problem is not None:
            raise ValueError(problem)
        return law

    # -- derived ---------------------------------------------------------------------------
    @property
    def ids(self) -> list[int]:
        """Vehicle sysids in file order."""
        return [v.id for v in self.vehicles]

    def graph(self) -> FormationGraph:
        """The formation graph, validated (raises FormationError)."""
        if self.formation.offsets is not None:
            return FormationGraph.leader_centred(self.leader, dict(self.formation.offsets))
        labels = {(e.from_, e.to): np.array(e.offset) for e in self.formation.edges or []}
        graph = FormationGraph(sorted(self.ids), self.leader, labels)
        graph.validate()
        return graph

    def build_trajectory(self) -> Trajectory:
        """The leader's reference m(t) (raises ValueError on parameters it rejects, a
        `gcs.control.kinds.KindError` for a user's kind that cannot be used)."""
        if isinstance(self.trajectory, CustomTrajectoryConfig):
            return build_trajectory(self.trajectory.kind, self.trajectory.params())
        params = self.trajectory.model_dump()
        return build_trajectory(params.pop("kind"), params)

    def evaluation_window(self) -> float:
        """Final stretch the RMS/max errors are taken over, s: one period for periodic
        trajectories (a ``period`` parameter, s, also of a user's kind), else 10 s; never
        longer than the flight."""
        period = getattr(self.trajectory, "period", 10.0)
        if isinstance(period, bool) or not isinstance(period, int | float) or not period > 0:
            period = 10.0  # a user's kind may mean something else by it
        return min(float(period), self.duration)

    def expectation_start(self) -> float:
        """Mission time, s, from which the expect block's errors are judged: its from_s, else
        the start of the planned flight's evaluation window (a flight shortened with
        ``--duration`` keeps the mission's span, so its bounds mean what they say)."""
        if self.expect is not None and self.expect.from_s is not None:
            return self.expect.from_s
        return self.duration - self.evaluation_window()

    def gains_for(self, agent: int) -> tuple[Gains, np.ndarray, np.ndarray]:
        """(position Gains, attitude kp, attitude kd) of one agent, defaults overridden by
        gains.per_agent; attitude gains as arrays (roll, pitch, yaw)."""
        if agent not in self.ids:
            raise KeyError(f"agent {agent} is not a vehicle of mission {self.name!r}")
        over = self.gains.per_agent.get(agent, AgentGains())
        pos, att = self.gains.position, self.gains.attitude
        kp = over.position.kp or pos.kp
        kd = over.position.kd or pos.kd
        ki = pos.ki if over.position.ki is None else over.position.ki
        limit = over.position.integral_limit or pos.integral_limit
        zone = over.position.integral_zone or pos.integral_zone
        att_kp = np.array(over.attitude.kp or att.kp)
        att_kd = np.array(over.attitude.kd or att.kd)
        position = Gains(kp=np.array(kp), kd=np.array(kd), ki=np.array(ki),
                         limit=np.array(limit), zone=np.array(zone),
                         frame=pos.integral_frame)
        return position, att_kp, att_kd

    def predicts(self) -> bool:
        """Whether the station predicts the state to the setpoint's instant
        (``estimation.predict``): 'auto' is on unless every vehicle is a spawned vehicle_sim
        that honours the setpoint's stamp (``vehicle.setpoint_stamp``, or SIM_SP_STAMP in
        ``vehicle.params``) with the paper's attitude loop: the only vehicles known to
        compensate the latency themselves (the PX4 stand-in, ``attitude_loop: px4``, holds
        each setpoint as sent); an external vehicle may be any autopilot."""
        mode = self.estimation.predict
        if mode != "auto":
            return mode == "on"
        v = self.vehicle
        stamp = v.params.get("SIM_SP_STAMP", 1 if v.setpoint_stamp == "honour" else 0)
        # PX4's attitude loop (the stand-in) holds each setpoint as sent: no compensation
        loop = v.params.get("SIM_ATT_MODE", 2 if v.attitude_loop == "px4" else 0)
        compensates = v.simulator == "vehicle_sim" and stamp == 1 and loop != 2
        return not (compensates and all(v.connection == "spawn" for v in self.vehicles))

    def velocity_hz(self) -> float | None:
        """The velocity observer's bandwidth, Hz, when the station observes the horizontal
        velocity (``estimation.velocity``: 'auto' observes it on ArduPilot, whose reported
        velocity is not its position's derivative); None: the reported velocity."""
        est = self.estimation
        observe = (est.velocity == "observer"
                   or (est.velocity == "auto" and self.autopilot == "ardupilot"))
        return est.velocity_hz if observe else None

    def world(self) -> str | None:
        """The simulator's ``--world`` JSON for this mission (None: the paper's world)."""
        v = self.vehicle
        return world_json(self.environment, v.airframe, v.aerodynamics, v.motors, v.sensors)

    def resolved(self) -> dict:
        """The mission with every default filled in (plain lists and dicts, YAML-safe);
        loading it again gives the same mission."""
        return _plain(self.model_dump(mode="python", by_alias=True))


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def mission_json_schema() -> dict:
    """JSON schema of mission files (for editors)."""
    schema = Mission.model_json_schema(by_alias=True)
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "Formation flight mission"
    return schema

