"""`formation run` / `formation gcs`: fly a mission end to end and leave its run record.

The runner has the mission's simulator backends (`gcs.sitl.backend`, chosen by name from the
mission: ``vehicle.simulator`` for spawned vehicles, ``external`` for connected ones) check
the run and start the vehicles, builds the paper's laws from the mission, opens one link per
vehicle, flies with the station, and always closes the record: a finished, failed or
interrupted run leaves mission.yaml, telemetry.tlog, log.csv and summary.json on disk.
Times are mission s (the vehicles' clock), speed a factor of wall time.
"""

from __future__ import annotations

import contextlib
import importlib
import sys
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from gcs.autopilots.profiles import make_profile
from gcs.control.laws import FollowerFormation, LeaderTracking
from gcs.errors import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE
from gcs.estimation.placement import GeodeticPoint
from gcs.link.network import LinkError, Network
from gcs.link.signing_setup import give_keys
from gcs.mission.schema import Mission
from gcs.mission.vehicles import Vehicle
from gcs.record.recorder import RunRecorder
from gcs.run.radio import command_retries, radio
from gcs.run.verdict import judged, watch_expectations
from gcs.sitl.autopilot import SitlError
from gcs.sitl.backend import Fleet, Launch, SimulatorBackend, assignment, backend, validate
from gcs.sitl.vehicle_sim import SimStartError
from gcs.station.config import Law, Progress, StationConfig, StationStop
from gcs.station.observers import Publisher
from gcs.station.station import Station


@dataclass
class RunResult:
    """How a run ended: status word, exit code, one-line reason, and the summary."""

    status: str
    exit_code: int
    reason: str
    summary: dict


def _load_kernels_meanwhile() -> None:
    """The station's compiled kernels (`gcs.control.compiled`, `gcs.estimation.compiled`)
    loaded on a thread while the vehicles start: numba's import and the kernels' load from
    its cache take about 0.6 s, which the first tick would otherwise wait for. A failure is
    left to that first use, which raises it. No thread where they are loaded already (a run
    forked from a warmed process, which may then fork its simulator: `gcs.sitl.forked`)."""
    if "gcs.estimation.compiled" in sys.modules:
        return

    def load() -> None:
        with contextlib.suppress(Exception):
            importlib.import_module("gcs.estimation.compiled")

    threading.Thread(target=load, name="load-kernels", daemon=True).start()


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
        hover_tau=mission.estimation.hover_tau_s,
        rotor_drag=mission.rotor_drag,
        neighbour_acceleration=mission.neighbour_acceleration,
        end_action=mission.end_action,
        drag_compensation=mission.drag_compensation,
        filter_hz=mission.estimation.filter_hz,
        predict=mission.predicts() and clock != "lockstep",
        velocity_hz=mission.velocity_hz(),
        attitude_lead=mission.attitude_lead_s,
        bias_tau=mission.estimation.bias_tau_s,
        position_source=mission.estimation.position,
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
        max_tilt=mission.safety.max_tilt_deg,
        tilt_time=mission.safety.tilt_time_s,
    )


class RunProgress(Protocol):
    """What follows a run as it flies (`gcs.view.progress.ProgressLine` on a terminal)."""

    def __call__(self, p: Progress) -> None:
        """After each tick."""
        ...

    def say(self, text: str) -> None:
        """A start-up line: the spawned simulators, an autopilot's waits."""
        ...


def _refused(reason: str) -> RunResult:
    return RunResult("refused", EXIT_USAGE, reason, {})


def _reporter(recorder: RunRecorder, progress: RunProgress | None) -> Callable[[str], None]:
    """Where start-up lines go (the spawned simulators, an autopilot profile's waits): the
    record's events, and the progress display unless the run is quiet (none)."""

    def report(text: str) -> None:
        recorder.event(0.0, text)
        if progress is not None:
            progress.say(text)

    return report


def _failure(fleets: Sequence[tuple[object, Fleet]]) -> str | None:
    """What the first simulator that died said, else None."""
    return next((why for _, f in fleets if (why := f.failure())), None)


LINK_ATTEMPTS = 3
"""Starts of spawned vehicle_sim vehicles when a port they were given is taken meanwhile."""


def fly(
    mission: Mission,
    out_dir: Path,
    clock: str | None = None,
    speed: float | None = None,
    duration: float | None = None,
    progress: RunProgress | None = None,
    connect_timeout: float = 10.0,
    px4: str | None = None,
    ardupilot: str | None = None,
    live: Publisher | None = None,
) -> RunResult:
    """Fly ``mission`` and write its record to ``out_dir``; never raises for flight failures.

    A flight that ran to its end is ``finished`` only if every expectation of the mission's
    expect block held; else ``out_of_tolerance`` (exit 1) with the first violation's line.
    ``px4``, ``ardupilot``: the PX4 SITL folder for ``vehicle.simulator: px4`` (else
    $PX4_SITL, else the mission's ``vehicle.px4``), the ArduCopter SITL binary for
    ``vehicle.simulator: ardupilot`` (else $ARDUPILOT_SITL, else the mission's
    ``vehicle.binary``); ``progress``: called after each tick and given the start-up lines
    (None: a quiet run); ``live``: where the station publishes each tick for the live view
    (gcs.view.live)."""
    clock = clock or mission.clock.mode
    speed = speed or mission.clock.speed
    duration = duration or mission.duration
    # the mission checked again on the clock flown (the command line may change it)
    problem = validate(mission, clock)
    if problem is not None:
        return _refused(": ".join(problem))
    assigned = assignment(mission)
    programs = {"px4": px4, "ardupilot": ardupilot}  # a backend's --<name> option
    try:
        found = {b.name: b.prepare(mission, clock, speed, programs.get(b.name))
                 for b, _ in assigned}
    except SitlError as exc:
        return _refused(str(exc))
    try:
        signing_key = None if mission.signing is None else mission.signing.key()
    except ValueError as exc:
        return _refused(str(exc))
    laws = build_laws(mission)
    graph = mission.graph()
    truth = backend(mission.vehicle.simulator).truth(mission)
    resolved = mission.resolved()
    resolved["duration"] = duration
    resolved["clock"] = {"mode": clock, "speed": speed}
    try:
        recorder = RunRecorder(out_dir, sorted(mission.ids), mission.leader,
                               min(mission.evaluation_window(), duration), truth=truth.recorded)
        recorder.write_mission(resolved)
    except OSError as exc:
        where = exc.filename or out_dir
        return _refused(f"--out {out_dir}: cannot write the record ({where}: {exc.strerror})")
    watch_expectations(recorder, mission, duration)
    report = _reporter(recorder, progress)
    status, code, reason = "finished", EXIT_OK, "mission flown as planned"
    net: Network | None = None
    station: Station | None = None
    _load_kernels_meanwhile()
    try:
        with contextlib.ExitStack() as stack:
            # ArduPilot is keyed by the station itself (SETUP_SIGNING, once it answers); every
            # other vehicle has its key already and the link signs from the first frame
            keyed_here = signing_key is not None and mission.autopilot == "ardupilot"
            fleets, urls, radio_mark, net = _open_fleet(
                stack, mission, assigned,
                lambda name: Launch(clock, speed, out_dir, found[name], signing_key, report),
                out_dir, recorder, None if keyed_here else signing_key)
            net.retries = command_retries(mission.link, list(urls))
            for sysid, url in urls.items():
                recorder.event(0.0, f"station: vehicle {sysid} link {url}")
            # vehicle_sim's vehicles (spawned, or started by hand for `formation gcs`) are
            # sent the body rates as feed-forward; PX4 SITL's are not (gcs.autopilots.px4)
            profile = make_profile(mission.autopilot, speed, report, mission.rate_hz,
                                   truth_stream=truth.asked,
                                   vehicle_sim=mission.vehicle.simulator == "vehicle_sim",
                                   rate_mask=mission.setpoint_rate_mask)
            station = Station(station_config(mission, clock, speed, duration), graph, laws, net,
                              profile, recorder, progress)
            station.cfg.discovery_timeout = connect_timeout
            station.live = live
            station.on_flight = radio_mark  # the mission's outages count from mission time 0
            recorder.timing = station.timing
            recorder.safety = station.guard.summary
            try:
                net.discover(station.cfg.discovery_timeout)
            except LinkError as exc:
                raise LinkError(_failure(fleets) or str(exc)) from exc
            if keyed_here:
                assert signing_key is not None
                give_keys(net, list(net.links), signing_key, report)
            for sysid, link in net.links.items():
                peers = sorted(getattr(link.conn, "clients", ()))
                if peers:
                    recorder.event(0.0, f"station: vehicle {sysid} answers from "
                                   + ", ".join(f"{h}:{p}" for h, p in peers))
            for b, f in fleets:
                b.after_connect(net, mission, f)
            try:
                station.run()
            except StationStop as stop:
                # a simulator that died mid-flight says why (asked before the context stops
                # it, so a healthy one is never blamed); the station only saw the silence
                died = _failure(fleets)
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
        status, code, reason = judged(status, code, reason, recorder, station, mission,
                                      duration)
        if status != "finished":
            recorder.event(station.last_t if station is not None else 0.0, f"{status}: {reason}")
        summary = recorder.close(status, {str(k): v for k, v in stats.items()}, failsafes)
    return RunResult(status, code, reason, summary)


def _open_fleet(stack: contextlib.ExitStack, mission: Mission,
                assigned: Sequence[tuple[SimulatorBackend, list[Vehicle]]],
                launch: Callable[[str], Launch],
                out_dir: Path, recorder: RunRecorder, signing_key: bytes | None
                ) -> tuple[list[tuple[SimulatorBackend, Fleet]], dict[int, str], Callable[[], None],
                           Network]:
    """Start every backend's vehicles (``launch(name)``: how, for the backend ``name``) and
    the radio, and open the station's links (signing with ``signing_key``), their stops on
    ``stack``. The vehicle_sim backend picks free ports that the station binds only
    once the simulator is up; meanwhile another program (a parallel test, another run) may
    take one: then its vehicles start again on other ports, up to `LINK_ATTEMPTS` times."""
    ours = all(b.name == "vehicle_sim" for b, _ in assigned)
    for attempt in range(LINK_ATTEMPTS):
        with contextlib.ExitStack() as tries:  # what fails is stopped before the next try
            try:
                fleets = [(b, tries.enter_context(b.spawn(mission, vehicles, launch(b.name))))
                          for b, vehicles in assigned]
                started = {sysid: url for _, f in fleets for sysid, url in f.urls.items()}
                urls = {v.id: started[v.id] for v in mission.vehicles}
                urls, radio_mark = tries.enter_context(radio(mission.link, urls, out_dir))
                net = Network(urls, sink=recorder.tlog(), signing_key=signing_key)
            except LinkError as exc:
                if not ours or "already in use" not in str(exc) or attempt == LINK_ATTEMPTS - 1:
                    raise
                recorder.event(0.0, f"station: {exc}: the vehicles start again")
                continue
            stack.push(tries.pop_all().__exit__)  # flown: the run's stack stops them
            return fleets, urls, radio_mark, net
    raise AssertionError("unreachable")  # the last attempt returns or raises
