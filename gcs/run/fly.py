"""`formation run` / `formation gcs`: fly a mission end to end and leave its run record.

The runner spawns the simulated vehicles the mission asks for (one vehicle_sim process),
builds the paper's laws from the mission, opens one link per vehicle, flies with the station,
and always closes the record: a finished, failed or interrupted run leaves mission.yaml,
telemetry.tlog, log.csv and summary.json on disk.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

from gcs.autopilots.profiles import make_profile
from gcs.control.laws import FollowerFormation, LeaderTracking
from gcs.estimation.placement import GeodeticPoint
from gcs.link.network import LinkError, Network
from gcs.link.signing_setup import give_keys
from gcs.mission.schema import Mission
from gcs.record.expectations import ExpectationMonitor, verdict
from gcs.record.recorder import RunRecorder
from gcs.run.radio import command_retries, radio
from gcs.sitl.autopilot import (
    SitlError,
    SitlFleet,
    SitlVehicle,
    find_ardupilot,
    spawn_ardupilot,
)
from gcs.sitl.px4 import resolve_px4_dir, spawn_px4
from gcs.sitl.vehicle_sim import SimProcess, SimStartError, SpawnedVehicle, spawn_vehicles
from gcs.station.config import Law, Progress, StationConfig, StationStop
from gcs.station.station import Station

if TYPE_CHECKING:
    from gcs.view.live import LivePublisher

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
ATTITUDE_PARAMS = ("SIM_ATT_KP_R", "SIM_ATT_KP_P", "SIM_ATT_KP_Y",
                   "SIM_ATT_KD_R", "SIM_ATT_KD_P", "SIM_ATT_KD_Y")  # fmt: skip


@dataclass
class RunResult:
    """How a run ended: status word, exit code, one-line reason, and the summary."""

    status: str
    exit_code: int
    reason: str
    summary: dict


def build_laws(mission: Mission) -> dict[int, Law]:
    """Leader: tracking law (17) on m(t); followers: formation law (23) per graph edge. These
    describe the formation (m(t), labels, gains); the mission's ``law:`` kind flies them
    (`gcs.control.kinds.MissionLaws`: the paper's own by default)."""
    from gcs.control.kinds import MissionLaws, law_kind

    graph = mission.graph()
    laws: dict[int, Law] = {
        graph.leader: LeaderTracking(mission.build_trajectory(), mission.gains_for(graph.leader)[0])
    }
    for i in graph.vertices:
        if i != graph.leader:
            labels = {j: graph.labels[(j, i)] for j in graph.neighbours(i)}
            laws[i] = FollowerFormation(labels, mission.gains_for(i)[0])
    return MissionLaws(laws, law_kind(mission.law))


def station_config(mission: Mission, clock: str, speed: float, duration: float) -> StationConfig:
    o = mission.origin
    return StationConfig(
        rate_hz=mission.rate_hz,
        duration=duration,
        clock=clock,
        speed=speed,
        mapping=mission.mapping,
        hover_thrust=mission.hover_thrust,
        rotor_drag=mission.rotor_drag,
        neighbour_acceleration=mission.neighbour_acceleration,
        end_action=mission.end_action,
        drag_compensation=mission.drag_compensation,
        filter_hz=mission.estimation.filter_hz,
        predict=mission.predicts() and clock != "lockstep",
        attitude_lead=mission.attitude_lead_s,
        origin=GeodeticPoint(o.lat, o.lon, o.alt),
        max_telemetry_age=mission.safety.max_telemetry_age_s,
        telemetry_grace=mission.safety.telemetry_grace_s,
        max_missed_fraction=mission.safety.max_missed_tick_fraction,
        safe_action=mission.safety.safe_action,
        vehicle_timeout=mission.safety.vehicle_timeout_s,
        leader_loss=mission.safety.leader_loss,
        promotion_order=mission.safety.promotion_order or [
            i for i in mission.ids if i != mission.leader],
        min_separation=mission.safety.min_separation_m,
        geofence=None if mission.safety.geofence is None else (
            mission.safety.geofence.min, mission.safety.geofence.max),
        stop_horizon=mission.safety.stop_horizon_s,
        link_loss=mission.safety.link_loss,
    )


def _sim_params(mission: Mission) -> dict[str, float]:
    """Boot parameters of spawned vehicle_sim vehicles: airframe, default attitude gains, and
    the mission's own ``vehicle.params`` over them."""
    v = mission.vehicle
    params: dict[str, float] = {} if v.mass is None else {"SIM_MASS": v.mass}
    if v.inertia is not None:
        params |= dict(zip(("SIM_JXX", "SIM_JYY", "SIM_JZZ"), v.inertia, strict=True))
    if v.max_thrust is not None:
        params["SIM_THRUST_MAX"] = v.max_thrust
    att = mission.gains.attitude
    params |= dict(zip(ATTITUDE_PARAMS, (*att.kp, *att.kd), strict=True))
    if v.attitude_loop == "px4":
        params["SIM_ATT_MODE"] = 2
    if v.setpoint_stamp == "ignore":
        params["SIM_SP_STAMP"] = 0
    if v.drag:
        params["SIM_DRAG"] = v.drag
    return params | {name: float(value) for name, value in v.params.items()}


def _sitl_homes(mission: Mission, spawned: list) -> list[SitlVehicle]:
    """Where each spawned autopilot is put: its start in the mission's tangent plane."""
    o = mission.origin
    return [
        SitlVehicle.at_start(v.id, (o.lat, o.lon, o.alt), (v.start.x, v.start.y, v.start.z),
                             v.start.yaw_deg)
        for v in spawned
    ]


@contextlib.contextmanager
def _vehicles(
    mission: Mission, clock: str, speed: float, run_dir: Path, sitl: Path | None,
    report: Callable[[str], None] | None = None, signing_key: bytes | None = None,
) -> Iterator[SimProcess | SitlFleet | None]:
    """The mission's spawned vehicles: one vehicle_sim process for all, or one ArduCopter or
    PX4 SITL process each (``vehicle.simulator``; ``sitl`` its binary or folder); all stopped
    when the context ends. ``report`` gets start-up progress lines."""
    spawned = [v for v in mission.vehicles if v.connection == "spawn"]
    if not spawned:
        yield None
        return
    o = mission.origin
    if mission.vehicle.simulator == "px4":
        assert sitl is not None
        params = {name: float(value) for name, value in mission.vehicle.params.items()}
        with spawn_px4(sitl, _sitl_homes(mission, spawned), run_dir, params, progress=report,
                       positioning=mission.vehicle.positioning) as fleet:
            yield fleet
        return
    home = (o.lat, o.lon, o.alt)
    if mission.vehicle.simulator == "ardupilot":
        assert sitl is not None
        params = mission.vehicle.params
        with spawn_ardupilot(sitl, _sitl_homes(mission, spawned), run_dir, speed, params,
                             signing_key is not None) as fleet:
            yield fleet
        return
    poses = [
        SpawnedVehicle(v.id, v.start.x, v.start.y, v.start.z, v.start.yaw_deg) for v in spawned
    ]
    distinct = mission.vehicle.origins == "distinct"
    with spawn_vehicles(poses, clock, speed, home, _sim_params(mission), distinct,
                        signing_key, mission.vehicle.airframe, mission.world(),
                        per_vehicle=mission.vehicle.processes == "per_vehicle") as sim:
        if report is not None:
            report("station: simulated by vehicle_sim: " + ", ".join(
                f"vehicle {s} process {pid} at {sim.urls[s]}" for s, pid in sim.pids.items()))
        yield sim


def _set_agent_attitude_gains(net: Network, mission: Mission, spawned: list[int]) -> None:
    """Per-agent attitude gain overrides go to the simulated vehicles as parameters."""
    for sysid in spawned:
        if sysid not in mission.gains.per_agent:
            continue
        _, kp, kd = mission.gains_for(sysid)
        for name, value in zip(ATTITUDE_PARAMS, (*kp, *kd), strict=True):
            net.param_set(sysid, name, float(value), 9, bytewise=True)  # REAL32


def _watch_expectations(recorder: RunRecorder, mission: Mission, duration: float) -> None:
    """The mission's expect block, checked from every logged instant (gcs.record.expectations)."""
    if mission.expect is None:
        return
    start_z = {v.id: v.start.z for v in mission.vehicles}
    agents = sorted(mission.ids)
    recorder.watch(
        ExpectationMonitor(
            mission.expect,
            agents,
            mission.leader,
            [start_z[a] for a in agents],
            mission.expectation_start(),
            duration,
        )
    )


def fly(
    mission: Mission,
    out_dir: Path,
    clock: str | None = None,
    speed: float | None = None,
    duration: float | None = None,
    progress: Callable[[Progress], None] | None = None,
    connect_timeout: float = 10.0,
    px4: str | None = None,
    ardupilot: str | None = None,
    live: LivePublisher | None = None,
) -> RunResult:
    """Fly ``mission`` and write its record to ``out_dir``; never raises for flight failures.

    A flight that ran to its end is ``finished`` only if every expectation of the mission's
    expect block held; else ``out_of_tolerance`` (exit 1) with the first violation's line.
    ``ardupilot``: the ArduCopter SITL binary for ``vehicle.simulator: ardupilot`` (else
    $ARDUPILOT_SITL, else the mission's ``vehicle.binary``); ``live``: where the station
    publishes each tick for the live view (gcs.view.live)."""
    clock = clock or mission.clock.mode
    speed = speed or mission.clock.speed
    duration = duration or mission.duration
    external = [v.id for v in mission.vehicles if v.connection != "spawn"]
    if clock == "lockstep" and external:
        return RunResult(
            "refused",
            EXIT_USAGE,
            f"clock lockstep needs simulated vehicles; {external} are external",
            {},
        )
    sitl_binary: Path | None = None
    # the simulator is only needed for the vehicles the run spawns itself
    simulator = mission.vehicle.simulator if any(
        v.connection == "spawn" for v in mission.vehicles) else None
    if simulator == "px4":
        if clock == "lockstep" or speed != 1.0:
            return RunResult(
                "refused", EXIT_USAGE, "vehicle.simulator px4 runs in real time only "
                "(clock realtime, speed 1)", {},
            )  # fmt: skip
        try:
            sitl_binary = resolve_px4_dir(px4, mission.vehicle.px4)
        except SitlError as exc:
            return RunResult("refused", EXIT_USAGE, str(exc), {})
    if simulator == "ardupilot":
        if clock == "lockstep":
            return RunResult(
                "refused", EXIT_USAGE,
                "clock lockstep: ArduCopter SITL runs on its own clock: use realtime", {},
            )  # fmt: skip
        try:
            sitl_binary = find_ardupilot(ardupilot, mission.vehicle.binary)
        except SitlError as exc:
            return RunResult("refused", EXIT_USAGE, str(exc), {})
    signing_key = None
    if mission.signing is not None:
        if simulator == "px4" or (simulator == "ardupilot" and mission.autopilot != "ardupilot"):
            return RunResult("refused", EXIT_USAGE, f"signing: spawned {simulator} SITL "
                             "vehicles are given keys only with autopilot: ardupilot; sign "
                             "with vehicle_sim, or fly autopilots set up for signing as "
                             "external vehicles", {})
        try:
            signing_key = mission.signing.key()
        except ValueError as exc:
            return RunResult("refused", EXIT_USAGE, str(exc), {})
    laws = build_laws(mission)
    graph = mission.graph()
    # the truth beside the reports, where the spawned vehicles report an estimator's output
    truth = mission.vehicle.simulator == "vehicle_sim" and mission.vehicle.sensors is not None
    # PX4's SIH streams its ground truth (HIL_STATE_QUATERNION) when asked
    truth = truth or mission.vehicle.simulator == "px4"
    resolved = mission.resolved()
    resolved["duration"] = duration
    resolved["clock"] = {"mode": clock, "speed": speed}
    try:
        recorder = RunRecorder(out_dir, sorted(mission.ids), mission.leader,
                               min(mission.evaluation_window(), duration), truth=truth)
        recorder.write_mission(resolved)
    except OSError as exc:
        where = exc.filename or out_dir
        return RunResult("refused", EXIT_USAGE, f"--out {out_dir}: cannot write the record "
                         f"({where}: {exc.strerror})", {})
    _watch_expectations(recorder, mission, duration)
    status, code, reason = "finished", EXIT_OK, "mission flown as planned"
    net: Network | None = None
    station: Station | None = None
    try:
        with contextlib.ExitStack() as stack:
            sim = stack.enter_context(_vehicles(mission, clock, speed, out_dir, sitl_binary,
                                                _reporter(recorder, progress), signing_key))
            urls = {
                v.id: (sim.urls[v.id] if v.connection == "spawn" and sim else v.connection)
                for v in mission.vehicles
            }
            urls, radio_mark = stack.enter_context(radio(mission.link, urls, out_dir))
            # ArduPilot is keyed by the station itself (SETUP_SIGNING, once it answers); every
            # other vehicle has its key already and the link signs from the first frame
            keyed_here = signing_key is not None and mission.autopilot == "ardupilot"
            net = Network(urls, sink=recorder.tlog(),
                          signing_key=None if keyed_here else signing_key)
            net.retries = command_retries(mission.link, list(urls))
            for sysid, url in urls.items():
                recorder.event(0.0, f"station: vehicle {sysid} link {url}")
            station = Station(
                station_config(mission, clock, speed, duration),
                graph,
                laws,
                net,
                make_profile(mission.autopilot, speed, _reporter(recorder, progress),
                             mission.rate_hz, truth_stream=mission.vehicle.simulator == "px4"),
                recorder,
                progress,
            )
            station.cfg.discovery_timeout = connect_timeout
            station.live = live
            station.on_flight = radio_mark  # the mission's outages count from mission time 0
            recorder.timing = station.timing
            recorder.safety = station.guard.summary
            try:
                net.discover(station.cfg.discovery_timeout)
            except LinkError as exc:
                failure = sim.failure() if sim else None
                raise LinkError(failure or str(exc)) from exc
            if keyed_here:
                assert signing_key is not None
                give_keys(net, list(net.links), signing_key, _reporter(recorder, progress))
            for sysid, link in net.links.items():
                peers = sorted(getattr(link.conn, "clients", ()))
                if peers:
                    recorder.event(0.0, f"station: vehicle {sysid} answers from "
                                   + ", ".join(f"{h}:{p}" for h, p in peers))
            if mission.vehicle.simulator == "vehicle_sim":
                _set_agent_attitude_gains(
                    net, mission, [v.id for v in mission.vehicles if v.connection == "spawn"]
                )
            try:
                station.run()
            except StationStop as stop:
                # a simulator that died mid-flight says why (asked before the context stops
                # it, so a healthy one is never blamed); the station only saw the silence
                died = sim.failure() if sim else None
                if died:
                    stop.reason = f"{stop.reason}; the simulator reported: {died}"
                raise
    except StationStop as stop:
        status, code, reason = stop.status, EXIT_FAILED, stop.reason
    except (LinkError, SitlError) as exc:
        status, code, reason = "vehicle_lost", EXIT_USAGE, str(exc)
    except SimStartError as exc:
        status, code, reason = "start_failed", EXIT_USAGE, str(exc)
    except KeyboardInterrupt:
        status, code, reason = "interrupted", EXIT_INTERRUPTED, "interrupted"
    finally:
        stats = net.stats() if net is not None else {}
        failsafes = station.failsafes if station is not None else []
        if net is not None:
            net.close()
        recorder.flush()
        broken = recorder.failure()
        if broken is not None and status in ("finished", "interrupted"):
            status, code, reason = broken.status, EXIT_FAILED, broken.reason
        lost = station.guard.policy.losses if station is not None else []
        if status == "finished" and lost:
            status, code = "vehicle_lost", EXIT_FAILED
            reason = ("lost " + ", ".join(f"vehicle {x.vehicle} at t={x.t:.2f} s" for x in lost)
                      + "; the others flew the mission to its end")
        if status == "finished":
            violated = verdict(recorder.expectation_results())
            if violated is not None:
                status, code, reason = "out_of_tolerance", EXIT_FAILED, violated
            elif any(r["pass"] is None for r in recorder.expectation_results()):
                reason = (
                    f"flown for {duration:g} s of the planned {mission.duration:g} s; error "
                    f"expectations not judged (they start at t="
                    f"{mission.expectation_start():g} s)"
                )
        if status != "finished":
            recorder.event(station.last_t if station is not None else 0.0, f"{status}: {reason}")
        summary = recorder.close(status, {str(k): v for k, v in stats.items()}, failsafes)
    return RunResult(status, code, reason, summary)


def _reporter(
    recorder: RunRecorder, progress: Callable[[Progress], None] | None
) -> Callable[[str], None]:
    """Where an autopilot profile's waiting lines go: the record's events, and stderr unless
    the run is quiet (no progress display)."""

    def report(text: str) -> None:
        recorder.event(0.0, text)
        if progress is not None:
            print(text, file=sys.stderr, flush=True)

    return report


class ProgressLine:
    """Sim time, wall time and worst formation error: a live line on a TTY, plain lines
    (every 10 s of sim time) otherwise. When the station has fallen behind since the last
    line (late or missed ticks, or telemetry older than the mission's bound), the line says
    so at once: "behind: 12 late ticks, 3 missed, telemetry 84 ms old"."""

    def __init__(self, duration: float, stream: TextIO = sys.stderr) -> None:
        self.duration = duration
        self.stream = stream
        self.tty = stream.isatty()
        self._next = 0.0
        self._ticks_seen = (0, 0)
        self._next_behind = 0.0

    def _behind(self, p: Progress) -> str:
        late = p.late_ticks - self._ticks_seen[0]
        missed = p.missed_ticks - self._ticks_seen[1]
        self._ticks_seen = (p.late_ticks, p.missed_ticks)
        if not late and not missed and p.telemetry_age <= p.max_telemetry_age:
            return ""
        parts = [f"{late} late ticks"] + ([f"{missed} missed"] if missed else [])
        return f"  behind: {', '.join(parts)}, telemetry {1000 * p.telemetry_age:.0f} ms old"

    def __call__(self, p: Progress) -> None:
        trouble = (p.late_ticks, p.missed_ticks) != self._ticks_seen or (
            p.telemetry_age > p.max_telemetry_age)
        due = p.t >= self._next or p.t >= self.duration - 1e-9
        if not due and not (trouble and p.t >= self._next_behind):
            return
        if trouble:
            # a line about falling behind at once, then at most one per sim second
            self._next_behind = p.t + 1.0
        behind = self._behind(p)
        if self.tty:
            self._next = p.t + 0.25
            frac = min(1.0, max(0.0, p.t / self.duration))
            bar = "#" * int(30 * frac)
            self.stream.write(
                f"\r[{bar:<30}] sim {p.t:7.2f} s  wall {p.wall:6.1f} s  "
                f"worst error {1000 * p.worst_error:8.2f} mm{behind:<48}"
            )
            if p.t >= self.duration - 1e-9:
                self.stream.write("\n")
        else:
            if due:
                self._next = p.t + 10.0
            self.stream.write(
                f"sim {p.t:7.2f} s  wall {p.wall:6.1f} s  worst error "
                f"{1000 * p.worst_error:8.2f} mm{behind}\n"
            )
        self.stream.flush()
