"""The mission's ``estimation:`` block: how the station filters the telemetry it
differentiates or divides by (gcs/estimation/telemetry_filter.py), how fast the hover-thrust
estimate follows (gcs/control/mapping.py), whether it predicts each
vehicle's state to the instant its setpoint will be flown (gcs/estimation/prediction.py), and
which horizontal velocity it flies on (gcs/estimation/velocity_observer.py), whether it
corrects the acceleration's slow biases (gcs/estimation/acceleration_bias.py), and whether it
flies on the vehicles' estimates or on a motion-capture lab's poses."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BeforeValidator, Field

from gcs.mission.types import Block, Positive

__all__ = ["NOISY_IMU_FILTER_HZ", "Estimation", "Predict"]

NOISY_IMU_FILTER_HZ = 5.0
"""Hz: the cut-off measured for a noisy accelerometer (README, Telemetry filter)."""


def _switch(value: Any) -> Any:
    """YAML 1.1 reads a bare on/off as true/false: take those for the words they were."""
    if value is True:
        return "on"
    if value is False:
        return "off"
    return value


Predict = Annotated[Literal["auto", "on", "off"], BeforeValidator(_switch)]


class Estimation(Block):
    """Filtering of the measured acceleration (the laws' r', hence the feed-forward body
    rates) and of the specific force the hover-thrust estimate divides by."""

    filter_hz: Positive | None = Field(
        None,
        description="Cut-off, Hz, of the first-order low-pass on every vehicle's measured "
        "acceleration (filtered around the law's command) and specific force; below half "
        "the outer-loop rate. Default null: unfiltered, which flies clean telemetry best "
        "(with 30 Hz positions in real time the filter doubled the followers' error); "
        f"{NOISY_IMU_FILTER_HZ:g} for a noisy accelerometer. Far below the attitude loop's "
        "bandwidth (about 1 Hz) the acceleration no longer shows the attitude lag the laws "
        "need (0.05 Hz: the paper mission diverged).",
    )
    predict: Predict = Field(
        "auto",
        description="Carry every vehicle's state forward to the instant its setpoint will "
        "be flown (the sample's age plus the uplink, from TIMESYNC) and evaluate the laws "
        "there, for autopilots that fly a setpoint on arrival and ignore its time stamp "
        "(PX4, ArduPilot): 'on', 'off', or 'auto' (default): on unless every vehicle is a "
        "spawned vehicle_sim with the paper's attitude loop that honours the stamp "
        "(vehicle.setpoint_stamp), which compensates the latency itself. Real time only "
        "(lockstep has no latency).",
    )
    velocity: Literal["auto", "reported", "observer"] = Field(
        "auto",
        description="Which horizontal velocity the laws damp with and the rotor-drag "
        "feed-forward multiplies: 'reported' (LOCAL_POSITION_NED's), 'observer' (observed "
        "from the reported position and the accelerometer, gcs/estimation/velocity_observer.py)"
        ", or 'auto' (default): the observer on ArduPilot, whose reported velocity is about "
        "3 % smaller than its true one and ahead of it, the reported one elsewhere.",
    )
    hover_tau_s: Positive = Field(
        2.0,
        description="Time constant, s, of the in-flight hover-thrust estimate "
        "(hover_thrust: estimate): a wrong initial value fades with it, and the "
        "accelerometer's noise leaves the estimate with about (sigma / g) sqrt(dt / (2 tau)) "
        "of relative noise, a slow thrust error the position loop flies as an altitude error. "
        "Default 2; about 20 for a noisy accelerometer (PX4 SIH's, 1.2 m/s^2 per sample).",
    )
    bias_tau_s: Positive | None = Field(
        None,
        description="Time constant, s, of the estimates of every vehicle's slow horizontal "
        "acceleration biases in its yaw frame, against its velocity's own derivative "
        "(gcs/estimation/acceleration_bias.py): the measured acceleration's (an estimator's "
        "attitude off by delta reads g delta) and what the vehicle flies short of what it was "
        "sent (the same tilt), each corrected in the open loop. Default null: off. About 5 "
        "(slower than the vehicle's estimator corrects its velocity). The bias is taken as the "
        "estimator's tilt: leave it off where the accelerometer itself is biased and the "
        "attitude estimate is not (it would then tilt the thrust by the bias).",
    )
    position: Literal["estimate", "mocap"] = Field(
        "estimate",
        description="Where the laws' positions and velocities come from: 'estimate' (default), "
        "each autopilot's own (LOCAL_POSITION_NED); 'mocap', the motion-capture system's "
        "(vehicle.positioning: mocap), as a lab's ground station reads its tracking system "
        "beside the vehicles' EKFs: the same poses the EKFs are fed (PX4 SIH's ground truth, "
        "HIL_STATE_QUATERNION). On PX4 SIH the EKF is 2-5 cm off the truth, twice as much "
        "at the relative positions a formation is judged by; 'mocap' takes that out of the "
        "loop (missions/px4_mocap.yaml). The attitude, yaw and accelerometer stay the "
        "vehicle's.",
    )
    velocity_hz: Positive = Field(
        2.0,
        description="Bandwidth of the velocity observer, Hz: the position's errors above it "
        "are filtered, the accelerometer's below it corrected.",
    )
