"""Mission files: the YAML schema (pydantic v2) and the mission's derived quantities.

A mission is one YAML mapping; every key is described (with its default) in the Field
descriptions below, and ``formation schema`` prints the JSON schema for editors. Frames are
the paper's: ENU world (x east, y north, z up, m) and yaw counter-clockwise from east.
Unknown keys anywhere are errors. Reading a file, the cross checks and the one-line errors
live in :mod:`gcs.mission_loading`; ``load_mission``, ``parse_mission`` and ``MissionError``
are importable from here too.
"""

from __future__ import annotations

import itertools
import math
import re
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationInfo,
    WithJsonSchema,
    field_validator,
    model_validator,
)

from gcs.control import Gains
from gcs.expectations import Expect
from gcs.formation import FormationGraph
from gcs.mission_link import LinkConfig
from gcs.mission_signing import SigningConfig
from gcs.trajectory import Trajectory, make_trajectory

if TYPE_CHECKING:
    from gcs.mission_loading import MissionError, load_mission, parse_mission

__all__ = [
    "PX4_SITL_HOME",
    "TRAJECTORY_KINDS",
    "G",
    "Mission",
    "MissionError",
    "load_mission",
    "mission_json_schema",
    "parse_mission",
]

G = 9.81
"""Gravity, m/s^2 (the paper's value), for the thrust-to-weight check."""

PX4_SITL_HOME = (47.397742, 8.545594, 488.0)
"""PX4 SITL's default home: lat, lon (deg), alt (m, AMSL)."""


# ------------------------------------------------------------------------------------------
# Value types
# ------------------------------------------------------------------------------------------
def _is_number(value: Any) -> bool:
    # bool is an int in Python; "true" for a gain is a mistake, not 1.
    return isinstance(value, int | float) and not isinstance(value, bool)


def _as_vector(value: Any, size: int, positive: bool = False) -> tuple[float, ...]:
    """A list of `size` finite numbers (each > 0 if positive) as a tuple; else ValueError."""
    shape = "[x, y]" if size == 2 else "[x, y, z]"
    need = f"a list of {size} finite numbers {shape}" + (", each > 0" if positive else "")
    if not isinstance(value, list | tuple) or len(value) != size:
        raise ValueError(f"must be {need}, got {value!r}")
    if not all(_is_number(v) and math.isfinite(v) for v in value):
        raise ValueError(f"must be {need}, got {value!r}")
    if positive and not all(v > 0 for v in value):
        raise ValueError(f"must be > 0 (each of {shape}), got {list(value)!r}")
    return tuple(float(v) for v in value)


def _vector(size: int, positive: bool = False) -> BeforeValidator:
    return BeforeValidator(lambda value: _as_vector(value, size, positive))


def _gain(value: Any) -> tuple[float, ...]:
    """A gain: one number for all three axes, or [x, y, z]; every entry > 0 (Theorem 1)."""
    if _is_number(value):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"must be > 0, got {value!r}")
        return (float(value),) * 3
    if isinstance(value, list | tuple):
        return _as_vector(value, 3, positive=True)
    raise ValueError(f"must be a number > 0 or a list [x, y, z] of numbers > 0, got {value!r}")


Number = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Positive = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0)]
Vec2 = Annotated[tuple[float, float], _vector(2)]
Vec3 = Annotated[tuple[float, float, float], _vector(3)]
PositiveVec3 = Annotated[tuple[float, float, float], _vector(3, positive=True)]
SysId = Annotated[int, Field(strict=True, ge=1, le=254)]
GainValue = Annotated[
    tuple[float, float, float],
    BeforeValidator(_gain),
    WithJsonSchema(
        {
            "anyOf": [
                {"type": "number", "exclusiveMinimum": 0},
                {
                    "type": "array",
                    "items": {"type": "number", "exclusiveMinimum": 0},
                    "minItems": 3,
                    "maxItems": 3,
                },
            ]
        }
    ),
]

_CONNECTION = re.compile(
    r"^(?:(?P<scheme>udpin|udpout|udp|udpbcast|tcp|tcpin):(?P<host>[A-Za-z0-9_.\-]+):"
    r"(?P<port>\d+)|(?P<serial>(?:/dev/\S+|COM\d+)(?:,\d+)?))$"
)


class _Block(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_default=True)


# ------------------------------------------------------------------------------------------
# Blocks
# ------------------------------------------------------------------------------------------
class Origin(_Block):
    """Geodetic origin of the mission's ENU frame (the local tangent plane's origin)."""

    lat: Annotated[Number, Field(ge=-90, le=90)] = Field(
        PX4_SITL_HOME[0], description="Latitude, deg (WGS-84). Default PX4 SITL home."
    )
    lon: Annotated[Number, Field(ge=-180, le=180)] = Field(
        PX4_SITL_HOME[1], description="Longitude, deg (WGS-84). Default PX4 SITL home."
    )
    alt: Number = Field(PX4_SITL_HOME[2], description="Altitude, m AMSL. Default 488.0.")


class Start(_Block):
    """Where a vehicle starts, in the mission's ENU frame."""

    x: Number = Field(0.0, description="East, m. Default 0.")
    y: Number = Field(0.0, description="North, m. Default 0.")
    z: Annotated[Number, Field(ge=0)] = Field(0.0, description="Up, m; 0 is on the ground.")
    yaw_deg: Number = Field(0.0, description="Heading, deg, counter-clockwise from east.")


class Vehicle(_Block):
    """One agent R_i: its MAVLink system id, start and link."""

    id: SysId = Field(description="MAVLink system id, 1..254, unique; the agent's name R<id>.")
    start: Start = Field(
        default_factory=Start,
        description="Start pose (ENU), default the origin: where a spawned vehicle is put; for "
        "an external one, where it is expected (the station uses its reported position).",
    )
    connection: str = Field(
        "spawn",
        description="'spawn' (default: a simulated vehicle started by the runner) or a "
        "pymavlink connection string: udpin:127.0.0.1:14541, udpout:HOST:PORT, "
        "tcp:127.0.0.1:5762, /dev/ttyUSB0,57600.",
    )

    @field_validator("connection")
    @classmethod
    def _connection(cls, value: str) -> str:
        match = _CONNECTION.match(value)
        if value != "spawn" and match is None:
            raise ValueError(
                f"must be 'spawn' or a pymavlink connection string such as "
                f"udpin:127.0.0.1:14540 or tcp:127.0.0.1:5760, got {value!r}"
            )
        if match is not None and match["port"] is not None and not 0 < int(match["port"]) < 65536:
            raise ValueError(f"port must be 1..65535, got {value!r}")
        return value


class Edge(_Block):
    """Edge (R_j R_i) of the formation graph: agent i (`to`) follows agent j (`from`)."""

    from_: int = Field(alias="from", strict=True, description="j: the agent being followed.")
    to: int = Field(strict=True, description="i: the follower.")
    offset: Vec3 = Field(
        description="c_ji = R_i - R_j, m, in the leader's yaw frame (x ahead, y left, z up)."
    )


class Formation(_Block):
    """The formation graph (Definition 1): give exactly one of `offsets` or `edges`."""

    offsets: dict[int, Vec3] | None = Field(
        None,
        description="Leader-centred graph (Fig. 2): follower id -> c_ni, m, in the leader's "
        "yaw frame (x ahead, y left, z up).",
    )
    edges: list[Edge] | None = Field(
        None,
        description="General graph: edges {from: j, to: i, offset: c_ji}. Trees (a follower "
        "following a follower) and extra edges whose labels are consistent are allowed.",
    )

    @model_validator(mode="after")
    def _one_form(self) -> Formation:
        if (self.offsets is None) == (self.edges is None):
            raise ValueError("give exactly one of 'offsets' (leader-centred) or 'edges'")
        return self


class _TrajectoryBase(_Block):
    yaw_mode: Literal["heading", "fixed"] = Field(
        "heading",
        description="'heading' (default): psi_nd = atan2(m'_y, m'_x); 'fixed': psi = yaw.",
    )
    yaw: Number = Field(
        0.0, description="Constant yaw, rad, ENU: used in 'fixed' mode and while at rest."
    )
    min_heading_speed: Positive = Field(
        1e-3, description="Horizontal speed, m/s, below which the heading is undefined."
    )


class Lemniscate(_TrajectoryBase):
    """Gerono lemniscate m(t) = [c_x + A_x cos(wt), c_y + A_y sin(2wt), h], w = 2 pi / T."""

    kind: Literal["lemniscate"]
    amplitude_x: Positive = Field(3.0, description="A_x, m. Default 3 (paper).")
    amplitude_y: Positive = Field(1.5, description="A_y, m. Default 1.5 (paper).")
    altitude: Positive = Field(1.5, description="h, m above the origin. Default 1.5 (paper).")
    period: Positive = Field(50.0, description="T, s. Default 50 (paper).")
    center: Vec2 = Field((0.0, 0.0), description="[c_x, c_y], m ENU. Default [0, 0].")


class Circle(_TrajectoryBase):
    """Circle of radius r about `center` at altitude h, period T."""

    kind: Literal["circle"]
    radius: Positive = Field(1.0, description="r, m. Default 1.")
    altitude: Positive = Field(1.5, description="h, m. Default 1.5.")
    period: Positive = Field(20.0, description="T, s. Default 20.")
    center: Vec2 = Field((0.0, 0.0), description="[c_x, c_y], m ENU. Default [0, 0].")
    clockwise: bool = Field(False, strict=True, description="Seen from above. Default false.")
    phase: Number = Field(0.0, description="Start angle about the centre, rad. Default 0.")


class Hover(_TrajectoryBase):
    """Hold `position` with the constant yaw `yaw`."""

    kind: Literal["hover"]
    position: Vec3 = Field((0.0, 0.0, 1.5), description="m, ENU. Default [0, 0, 1.5].")


class Line(_TrajectoryBase):
    """Constant velocity m(t) = start + velocity t."""

    kind: Literal["line"]
    start: Vec3 = Field((0.0, 0.0, 1.5), description="m, ENU. Default [0, 0, 1.5].")
    velocity: Vec3 = Field((0.5, 0.0, 0.0), description="m/s, ENU. Default [0.5, 0, 0].")


class Waypoints(_TrajectoryBase):
    """Quintic spline through waypoints at times, at rest at both ends."""

    kind: Literal["waypoints"]
    waypoints: list[Vec3] = Field(min_length=2, description="Points [x, y, z], m ENU (>= 2).")
    times: list[Annotated[Number, Field(ge=0)]] = Field(
        description="Time of each waypoint, s, strictly increasing."
    )

    @field_validator("times")
    @classmethod
    def _times(cls, times: list[float], info: ValidationInfo) -> list[float]:
        waypoints = info.data.get("waypoints")
        if waypoints is not None and len(times) != len(waypoints):
            raise ValueError(
                f"expected {len(waypoints)} times (one per waypoint), got {len(times)}"
            )
        if any(b <= a for a, b in itertools.pairwise(times)):
            raise ValueError(f"must be strictly increasing, got {times}")
        return times


TrajectoryConfig = Annotated[
    Lemniscate | Circle | Hover | Line | Waypoints, Field(discriminator="kind")
]
_KIND_MODELS: dict[str, type[BaseModel]] = {
    "lemniscate": Lemniscate,
    "circle": Circle,
    "hover": Hover,
    "line": Line,
    "waypoints": Waypoints,
}
TRAJECTORY_KINDS: tuple[str, ...] = tuple(_KIND_MODELS)


class PositionGains(_Block):
    """Outer loop (17)/(23): K_P xi, K_D xi, diagonal (a number or [x, y, z])."""

    kp: GainValue = Field(1.0, description="k_p, 1/s^2, > 0. Default 1 (paper).")
    kd: GainValue = Field(1.0, description="k_d, 1/s, > 0. Default 1 (paper).")


class AttitudeGains(_Block):
    """Vehicle attitude loop (26): K_P eta, K_D eta for roll, pitch, yaw."""

    kp: GainValue = Field(2.0, description="k_p, 1/s^2, > 0. Default 2 (paper).")
    kd: GainValue = Field(3.0, description="k_d, 1/s, > 0. Default 3 (paper).")


class GainOverride(_Block):
    """Per-agent override; a missing kp or kd keeps the default."""

    kp: GainValue | None = Field(None, description="Replaces the default kp.")
    kd: GainValue | None = Field(None, description="Replaces the default kd.")


class AgentGains(_Block):
    position: GainOverride = Field(default_factory=GainOverride)
    attitude: GainOverride = Field(default_factory=GainOverride)


class GainsConfig(_Block):
    """Default gains of every agent, and per-agent overrides."""

    position: PositionGains = Field(default_factory=PositionGains)
    attitude: AttitudeGains = Field(default_factory=AttitudeGains)
    per_agent: dict[int, AgentGains] = Field(
        default_factory=dict, description="Agent id -> {position: ..., attitude: ...}."
    )


class Clock(_Block):
    mode: Literal["realtime", "lockstep"] = Field(
        "realtime",
        description="'realtime' (default): vehicles keep their own clocks; 'lockstep': the "
        "station steps every spawned vehicle (deterministic, faster than real time).",
    )
    speed: Positive = Field(1.0, description="Sim seconds per wall second (realtime). Default 1.")


class VehicleParams(_Block):
    """Airframe of spawned (simulated) vehicles; unset values keep the simulator's defaults."""

    mass: Positive = Field(0.42, description="m, kg. Default 0.42 (paper).")
    inertia: PositiveVec3 | None = Field(
        None, description="Diagonal of J, kg m^2 [Jxx, Jyy, Jzz]. Default: simulator's."
    )
    max_thrust: Positive | None = Field(
        None, description="Collective thrust at full throttle, N (> m g). Default: simulator's."
    )
    origins: Literal["shared", "distinct"] = Field(
        "shared",
        description="Local NED origin each spawned vehicle reports: 'shared' (default) the "
        "mission origin; 'distinct' the point under its own start, as separate autopilots have.",
    )
    simulator: Literal["vehicle_sim", "ardupilot", "px4"] = Field(
        "vehicle_sim",
        description="What `formation run` spawns: 'vehicle_sim' (default, this project's "
        "simulated PX4-like vehicles), 'ardupilot' (one ArduCopter SITL process per vehicle, "
        "at its start; needs autopilot: ardupilot and clock realtime) or 'px4' (one PX4 SITL "
        "instance with its SIH model per vehicle, at its start; clock realtime, speed 1; its "
        "folder from --px4, `px4` or $PX4_SITL).",
    )
    binary: str | None = Field(
        None,
        description="ArduCopter SITL executable for simulator 'ardupilot' (a path, relative to "
        "the working directory). Default: --ardupilot PATH or the ARDUPILOT_SITL variable.",
    )
    params: dict[Annotated[str, Field(pattern=r"^[A-Z][A-Z0-9_]{0,15}$")], Number] = Field(
        default_factory=dict,
        description="Autopilot parameters the spawned ArduCopter SITL vehicles boot with "
        "(name -> value, e.g. ATC_INPUT_TC: 0.1), after ArduPilot's SITL defaults.",
    )
    px4: str | None = Field(
        None, description="PX4 SITL folder for simulator px4 (relative to the current directory)."
    )
    attitude_loop: Literal["paper", "px4"] = Field(
        "paper",
        description="vehicle_sim's inner loop: 'paper' (default) the computed torque (26) with "
        "the attitude gains; 'px4' PX4's attitude P and rate PID as PX4 runs an attitude "
        "setpoint (roll/pitch rates ignored, yaw rate feed-forward, MC_* parameters).",
    )
    drag: Annotated[Number, Field(ge=0)] = Field(
        0.0,
        description="vehicle_sim: linear drag, N per m/s of velocity (PX4 SIH's SIH_KDV, 1.0 "
        "by default there). Default 0 (the paper's model).",
    )


class Takeoff(_Block):
    """Optional climb before the formation law starts (by default the law itself lifts the
    vehicles off the ground)."""

    altitude: Positive = Field(description="Climb to this height above the start, m.")
    speed: Positive = Field(0.5, description="Climb rate, m/s. Default 0.5.")


class Safety(_Block):
    """When a real-time flight must stop (the station cannot fly on stale data), and how.

    Times are vehicle seconds. The station stops the formation with ``safe_action`` and ends
    with status ``degraded`` (exit code 1) when any vehicle's telemetry stays older than
    ``max_telemetry_age_s`` for longer than ``telemetry_grace_s``, or when more than
    ``max_missed_tick_fraction`` of its ticks over the last 2 s were missed. Lockstep has no
    deadlines and never trips these."""

    max_telemetry_age_s: Positive | None = Field(
        None, description="Oldest telemetry the station flies on, s. Default 3 ticks "
        "(3 / rate_hz: 60 ms at 50 Hz).")
    telemetry_grace_s: Positive = Field(
        0.5, description="How long telemetry may stay older than the bound before the "
        "station stops, s. Default 0.5: rides out a scheduling stall or a lost burst of "
        "packets, short beside the formation's closed-loop time constants (about 2 s with "
        "the paper's gains).")
    max_missed_tick_fraction: Annotated[float, Field(gt=0, le=1)] = Field(
        0.2, description="Fraction of missed ticks over the last 2 s beyond which the "
        "station has fallen behind. Default 0.2 (below 40 of 50 ticks/s).")
    safe_action: Literal["hold", "land"] = Field(
        "hold", description="What the vehicles do when the station stops: 'hold' (default; "
        "the autopilot's position hold) or 'land'.")


class Mission(_Block):
    """A formation flight: who flies, in what formation, along which m(t), with which gains."""

    name: str = Field(min_length=1, description="Short name, used for the run folder.")
    description: str = Field("", description="Free text.")
    origin: Origin = Field(default_factory=Origin, description="Geodetic origin of ENU.")
    vehicles: list[Vehicle] = Field(min_length=1, description="The agents.")
    leader: int = Field(strict=True, description="Id of the leader R_n (tracks m(t)).")
    formation: Formation = Field(description="The formation graph: offsets or edges.")
    trajectory: TrajectoryConfig = Field(description="The leader's reference m(t); by kind.")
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
    drag_compensation: Annotated[Number, Field(ge=0)] = Field(
        0.0,
        description="c, 1/s: linear drag per unit mass the station feeds forward (asks for "
        "r + c v). Default 0 (the paper's drag-free model); PX4 SIH has SIH_KDV / SIH_MASS = 1.",
    )
    end_action: Literal["land", "hold"] = Field(
        "land", description="After `duration`: 'land' (default) or 'hold'."
    )
    vehicle: VehicleParams = Field(
        default_factory=VehicleParams, description="Airframe of spawned vehicles."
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
        """The leader's reference m(t) (raises ValueError on parameters it rejects)."""
        params = self.trajectory.model_dump()
        return make_trajectory(params.pop("kind"), **params)

    def evaluation_window(self) -> float:
        """Final stretch the RMS/max errors are taken over, s: one period for periodic
        trajectories, else 10 s; never longer than the flight."""
        period = getattr(self.trajectory, "period", 10.0)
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
        att_kp = np.array(over.attitude.kp or att.kp)
        att_kd = np.array(over.attitude.kd or att.kd)
        return Gains(kp=np.array(kp), kd=np.array(kd)), att_kp, att_kd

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


# The loader imports this module, so it is re-exported lazily (PEP 562): importing either
# module first works, and neither imports the other while it is being initialised.
_LOADING_NAMES = frozenset({"MissionError", "load_mission", "parse_mission"})


def __getattr__(name: str) -> Any:
    if name in _LOADING_NAMES:
        from gcs import mission_loading

        return getattr(mission_loading, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LOADING_NAMES})
