"""PX4's own position controller on a mission's m(t): what the station's laws are compared with
on PX4 SIH.

``python -m gcs.bench.px4_position MISSION --px4 DIR`` starts one PX4 SIH instance at the
leader's start and flies the leader's trajectory m(t) in OFFBOARD with
SET_POSITION_TARGET_LOCAL_NED at the mission's rate: the position, velocity and acceleration
of m(t) (NED about the vehicle's home, its start) and its yaw, with SIH's linear drag added to
the acceleration feed-forward, m'' + c m' (``--drag`` c, 1/s; default the mission's
``drag_compensation``). PX4 closes the loop itself (its multicopter position controller,
MPC_XY_P / MPC_Z_P over its velocity PID, on its EKF; on the mission's motion capture, an EKF
fed the truth as theirs are). The flight starts, as the station's,
when the vehicle is armed in OFFBOARD on the ground below m(0).

It prints and writes (``--out``/px4_position.json) |xi - m| over the mission's evaluation
window (the last trajectory period; ``--from S``: from mission time S): RMS per axis (ENU)
and the max of the norm, mm, from PX4's estimate (LOCAL_POSITION_NED) and from SIH's truth
(HIL_STATE_QUATERNION), each sample compared with m at its arrival. The station's leader on
the same mission is the row "as written" of ``formation budget`` (`gcs.campaign.px4_budget`).
The instance is PX4's number 9 (system id 10, offboard UDP 14589 -> 14549), so that it never
meets a mission's vehicles.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gcs.errors import EXIT_CODES_HELP, EXIT_USAGE
from gcs.estimation.placement import GeodeticPoint
from gcs.estimation.truth import truth_enu
from gcs.mission.loading import MissionError
from gcs.run.missions import load_mission
from gcs.sitl.autopilot import SitlError, SitlVehicle
from gcs.sitl.px4 import resolve_px4_dir, spawn_px4
from mavwire.frames import enu_to_ned, ned_to_enu

SYSID = 10
"""The comparison's vehicle: PX4 instance 9, away from a mission's ids."""
OFFBOARD = 6
"""PX4's main mode number of OFFBOARD (custom_mode bits 16-23)."""
ARM_TIMEOUT_S = 60.0
# SET_POSITION_TARGET_LOCAL_NED: position, velocity, acceleration and yaw used; the yaw rate
# ignored (bit 2048); the acceleration as an acceleration, not a force (bit 512 clear)
TYPE_MASK = 2048


def _command(conn: Any, command: int, *params: float) -> None:
    p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
    conn.mav.command_long_send(SYSID, 1, command, 0, *p)


def _target(conn: Any, t_boot_ms: int, m: Any, start: np.ndarray, drag: float) -> None:
    """m(t) as SET_POSITION_TARGET_LOCAL_NED about the home at ``start`` (ENU m)."""
    p = enu_to_ned(np.asarray(m.position) - start)
    v = enu_to_ned(np.asarray(m.velocity))
    a = enu_to_ned(np.asarray(m.acceleration) + drag * np.asarray(m.velocity))
    yaw_ned = math.pi / 2.0 - m.yaw  # ENU yaw from east -> NED heading from north
    conn.mav.set_position_target_local_ned_send(
        t_boot_ms, SYSID, 1, 1, TYPE_MASK, *map(float, p), *map(float, v), *map(float, a),
        yaw_ned, 0.0)


def _armed_offboard(msg: Any) -> bool:
    return bool(msg.base_mode & 128) and (msg.custom_mode >> 16) & 0xFF == OFFBOARD


def fly_position_controller(mission_path: str, px4: str | None, out: Path,
                            drag: float | None = None, from_s: float | None = None
                            ) -> dict[str, Any]:
    """Fly the comparison (module docstring); its figures, over mission time ``from_s`` s to
    the end (None: the evaluation window)."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    mission = load_mission(mission_path)
    folder = resolve_px4_dir(px4, mission.vehicle.px4)
    c = mission.drag_compensation if drag is None else drag
    leader = next(v for v in mission.vehicles if v.id == mission.leader)
    start = np.array([leader.start.x, leader.start.y, leader.start.z])
    o = mission.origin
    home = SitlVehicle.at_start(SYSID, (o.lat, o.lon, o.alt), tuple(start), leader.start.yaw_deg)
    trajectory = mission.build_trajectory()
    params = {name: float(value) for name, value in mission.vehicle.params.items()}
    period = 1.0 / mission.rate_hz
    out.mkdir(parents=True, exist_ok=True)
    rows: list[tuple[float, str, np.ndarray]] = []  # (t, "ekf" | "truth", ENU position)
    # on motion capture (vehicle.positioning: mocap) its EKF is fed the truth, as the
    # mission's vehicles' are
    with spawn_px4(folder, [home], out, params,
                   positioning=mission.vehicle.positioning) as fleet:
        conn = mavutil.mavlink_connection(fleet.urls[SYSID], source_system=255)
        conn.wait_heartbeat(timeout=30)
        for msg_id in (32, 115):  # LOCAL_POSITION_NED, HIL_STATE_QUATERNION at the rate
            _command(conn, 511, msg_id, 1e6 / mission.rate_hz)  # MAV_CMD_SET_MESSAGE_INTERVAL
        first = trajectory.sample(0.0)
        boot = time.monotonic()
        deadline = boot + ARM_TIMEOUT_S
        last_ask = 0.0
        while True:  # stream m(0), ask for OFFBOARD and arming once a second until both hold
            now = time.monotonic()
            if now > deadline:
                raise SitlError(f"PX4 did not arm in OFFBOARD within {ARM_TIMEOUT_S:.0f} s")
            _target(conn, int((now - boot) * 1e3), first, start, c)
            if now - last_ask > 1.0 and now - boot > 1.0:
                _command(conn, 176, 1, OFFBOARD)  # MAV_CMD_DO_SET_MODE, custom
                _command(conn, 400, 1)  # MAV_CMD_COMPONENT_ARM_DISARM
                last_ask = now
            hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=period)
            if hb is not None and hb.get_srcSystem() == SYSID and _armed_offboard(hb):
                break
        t0 = time.monotonic()
        next_tick = t0
        origin = GeodeticPoint(o.lat, o.lon, o.alt)
        while (t := time.monotonic() - t0) < mission.duration:
            if time.monotonic() >= next_tick:
                _target(conn, int((time.monotonic() - boot) * 1e3), trajectory.sample(t),
                        start, c)
                next_tick += period
            msg = conn.recv_match(type=["LOCAL_POSITION_NED", "HIL_STATE_QUATERNION"],
                                  blocking=True, timeout=max(0.0, next_tick - time.monotonic()))
            if msg is None or msg.get_srcSystem() != SYSID:
                continue
            if msg.get_type() == "LOCAL_POSITION_NED":
                rows.append((t, "ekf", start + ned_to_enu(np.array([msg.x, msg.y, msg.z]))))
            else:
                rows.append((t, "truth", truth_enu(msg, origin)[:3]))
        _command(conn, 21)  # MAV_CMD_NAV_LAND
        conn.close()
    window_start = (mission.duration - mission.evaluation_window() if from_s is None
                    else from_s)
    result: dict[str, Any] = {"mission": mission_path, "drag": c, "from_s": window_start}
    for source in ("ekf", "truth"):
        errors = np.array([xi - trajectory.sample(t).position for t, s, xi in rows
                           if s == source and t >= window_start])
        if errors.size == 0:
            raise SitlError(f"PX4 sent no {source} position in the window")
        norm = np.linalg.norm(errors, axis=1)
        result[source] = {"max_mm": float(norm.max()) * 1e3,
                          "rms_mm": float(np.sqrt(np.mean(norm**2))) * 1e3,
                          **{f"rms_{a}_mm": float(np.sqrt(np.mean(errors[:, k] ** 2))) * 1e3
                             for k, a in enumerate("xyz")},
                          "samples": len(errors)}
    (out / "px4_position.json").write_text(json.dumps(result, indent=2))
    return result


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gcs.bench.px4_position",
                                     description=__doc__.splitlines()[0],
                                     epilog=EXIT_CODES_HELP)
    parser.add_argument("mission", help="the mission whose leader's m(t) is flown "
                        "(missions/px4_sitl.yaml)")
    parser.add_argument("--px4", metavar="PATH", help="PX4 SITL folder (default: $PX4_SITL, "
                        "then the mission's vehicle.px4)")
    parser.add_argument("--out", default="runs/px4_position", help="folder for PX4's files "
                        "and px4_position.json (default runs/px4_position)")
    parser.add_argument("--drag", type=float, default=None, metavar="C",
                        help="c, 1/s, of the drag fed forward (default the mission's "
                        "drag_compensation)")
    parser.add_argument("--from", dest="from_s", type=float, default=None, metavar="S",
                        help="judge from mission time S s on (default: the evaluation window, "
                        "the last trajectory period)")
    args = parser.parse_args(argv)
    try:
        result = fly_position_controller(args.mission, args.px4, Path(args.out), args.drag,
                                         args.from_s)
    except MissionError as exc:
        for line in exc.lines:
            print(f"formation: {line}", file=sys.stderr)
        return EXIT_USAGE
    except SitlError as exc:
        print(f"formation: {exc}", file=sys.stderr)
        return EXIT_USAGE
    print("| PX4 position controller | RMS x / y / z | RMS | max |\n| --- | ---: | ---: | ---: |")
    for source, name in (("ekf", "its estimate"), ("truth", "SIH's truth")):
        f = result[source]
        print(f"| against {name} | {f['rms_x_mm']:.0f} / {f['rms_y_mm']:.0f} / "
              f"{f['rms_z_mm']:.0f} mm | {f['rms_mm']:.0f} mm | {f['max_mm']:.0f} mm |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
