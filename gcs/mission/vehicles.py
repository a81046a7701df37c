"""The mission's agents and airframe: the ENU origin, each vehicle (id, start, connection),
the optional climb first, and the ``vehicle:`` block (what `formation run` spawns, with which
airframe and simulator)."""

from __future__ import annotations

import re
from typing import Annotated, Literal

from pydantic import Field, field_validator

from gcs.constants import DEFAULT_HOME
from gcs.mission.types import Block, Number, Positive, PositiveVec3, SysId
from gcs.mission.world import Aerodynamics, AirframeName, Motors, Sensors

__all__ = ["Origin", "Start", "Takeoff", "Vehicle", "VehicleConfig"]



_CONNECTION = re.compile(
    r"^(?:(?P<scheme>udpin|udpout|udp|udpbcast|tcp|tcpin):(?P<host>[A-Za-z0-9_.\-]+):"
    r"(?P<port>\d+)|(?P<serial>(?:/dev/\S+|COM\d+)(?:,\d+)?))$"
)



class Origin(Block):
    """Geodetic origin of the mission's ENU frame (the local tangent plane's origin)."""

    lat: Annotated[Number, Field(ge=-90, le=90)] = Field(
        DEFAULT_HOME[0], description="Latitude, deg (WGS-84). Default PX4 SITL home."
    )
    lon: Annotated[Number, Field(ge=-180, le=180)] = Field(
        DEFAULT_HOME[1], description="Longitude, deg (WGS-84). Default PX4 SITL home."
    )
    alt: Number = Field(DEFAULT_HOME[2], description="Altitude, m AMSL. Default 488.0.")


class Start(Block):
    """Where a vehicle starts, in the mission's ENU frame."""

    x: Number = Field(0.0, description="East, m. Default 0.")
    y: Number = Field(0.0, description="North, m. Default 0.")
    z: Annotated[Number, Field(ge=0)] = Field(0.0, description="Up, m; 0 is on the ground.")
    yaw_deg: Number = Field(0.0, description="Heading, deg, counter-clockwise from east.")


class Vehicle(Block):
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



class VehicleConfig(Block):
    """Airframe of spawned (simulated) vehicles; unset values keep the simulator's defaults."""

    airframe: AirframeName = Field(
        "paper",
        description="vehicle_sim's airframe preset, with its published mass, inertia, arm, "
        "rotor and drag coefficients: 'paper' (default, the paper's 0.42 kg quad), "
        "'crazyflie' (Crazyflie 2.x, RotorPy's parameters), 'x500' (PX4's x500, its Gazebo "
        "model). The vehicles report the matching hover thrust (MPC_THR_HOVER).",
    )
    mass: Positive | None = Field(
        None, description="m, kg, overriding the airframe's (0.42 for 'paper'); the "
        "vehicles' MPC_THR_HOVER stays the airframe's, as with a payload.")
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
    processes: Literal["fleet", "per_vehicle"] = Field(
        "fleet",
        description="vehicle_sim processes `formation run` starts: 'fleet' (default) one for "
        "all, stepped as one batch; 'per_vehicle' one each, so that one vehicle can be "
        "stopped or killed alone (its process id is in events.log).",
    )
    binary: str | None = Field(
        None,
        description="ArduCopter SITL executable for simulator 'ardupilot' (a path, relative to "
        "the working directory). Default: --ardupilot PATH or the ARDUPILOT_SITL variable.",
    )
    params: dict[Annotated[str, Field(pattern=r"^[A-Z][A-Z0-9_]{0,15}$")], Number] = Field(
        default_factory=dict,
        description="Autopilot parameters every spawned vehicle boots with (name -> value): "
        "vehicle_sim's (e.g. COM_OF_LOSS_T: 0.5, checked when the mission loads), PX4 SITL's "
        "(PX4_PARAM_ variables) or ArduCopter SITL's (e.g. ATC_INPUT_TC: 0.1, after its SITL "
        "defaults). External vehicles keep their own.",
    )
    px4: str | None = Field(
        None, description="PX4 SITL folder for simulator px4 (relative to the current directory)."
    )
    positioning: Literal["gps", "mocap"] = Field(
        "gps",
        description="simulator px4: what each EKF fuses: 'gps' (default) SIH's GPS and baro; "
        "'mocap' SIH's ground truth as external vision, as a motion-capture lab feeds it "
        "(gcs.sitl.px4_mocap).",
    )
    attitude_loop: Literal["paper", "px4"] = Field(
        "paper",
        description="vehicle_sim's inner loop: 'paper' (default) the computed torque (26) with "
        "the attitude gains; 'px4' PX4's attitude P and rate PID as PX4 runs an attitude "
        "setpoint (roll/pitch rates ignored, yaw rate feed-forward, MC_* parameters).",
    )
    setpoint_stamp: Literal["honour", "ignore"] = Field(
        "honour",
        description="vehicle_sim: a setpoint's time_boot_ms is the instant it is for "
        "('honour', default: the loop's latency is compensated on the vehicle), or every "
        "setpoint is of the moment it arrives ('ignore', SIM_SP_STAMP 0), as PX4 and "
        "ArduPilot fly it.",
    )
    aerodynamics: bool | Aerodynamics = Field(
        False,
        description="vehicle_sim: rotor drag and parasitic frame drag against the air "
        "(environment.wind) with the airframe's coefficients (true), or with those given. "
        "Default false (the paper's drag-free model).",
    )
    motors: bool | Motors = Field(
        False,
        description="vehicle_sim: first-order rotor-speed lag (the airframe's time constant, "
        "or the one given) and per-rotor thrust saturation. Default false (ideal actuators).",
    )
    sensors: Sensors | None = Field(
        None,
        description="vehicle_sim: report an estimator's output (noise, bias, delay) instead "
        "of the truth; the truth is recorded beside it. Default none (perfect sensors).",
    )
    drag: Annotated[Number, Field(ge=0)] = Field(
        0.0,
        description="vehicle_sim: linear drag, N per m/s of velocity (PX4 SIH's SIH_KDV, 1.0 "
        "by default there). Default 0 (the paper's model).",
    )


class Takeoff(Block):
    """Optional climb before the formation law starts (by default the law itself lifts the
    vehicles off the ground)."""

    altitude: Positive = Field(description="Climb to this height above the start, m.")
    speed: Positive = Field(0.5, description="Climb rate, m/s. Default 0.5.")

