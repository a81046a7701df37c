"""How a run is judged: the mission's expect block watched from every logged instant, and
the run's final status once its record is flushed.

The exit codes of `formation run` are here: ``finished`` (0) only when the flight ran
to its end, lost no vehicle and met every expectation (reason ``mission flown as planned``;
``no expectations set`` when the mission has no expect block); ``vehicle_lost`` or
``out_of_tolerance`` (1) otherwise, with a one-line reason (times in mission s); a run
refused or unable to start its vehicles 2, an interrupted one 130.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from gcs.errors import EXIT_FAILED
from gcs.record.expectations import ExpectationMonitor, verdict

__all__ = ["NO_EXPECTATIONS", "judged", "watch_expectations"]

NO_EXPECTATIONS = "no expectations set"
"""The reason of a finished run whose mission has no expect block: flown, not judged."""

if TYPE_CHECKING:
    from gcs.mission.schema import Mission
    from gcs.record.recorder import RunRecorder
    from gcs.station.station import Station



def watch_expectations(recorder: RunRecorder, mission: Mission, duration: float) -> None:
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


def judged(status: str, code: int, reason: str, recorder: RunRecorder,
            station: Station | None, mission: Mission, duration: float) -> tuple[str, int, str]:
    """How the run ended, once its record is flushed: a broken record fails a run that
    finished or was interrupted; a finished one with lost vehicles is ``vehicle_lost``, one
    whose expectations failed ``out_of_tolerance``."""
    broken = recorder.failure()
    if broken is not None and status in ("finished", "interrupted"):
        status, code, reason = broken.status, EXIT_FAILED, broken.reason
    lost = station.guard.policy.losses if station is not None else []
    if status == "finished" and lost:
        status, code = "vehicle_lost", EXIT_FAILED
        reason = ("lost " + ", ".join(f"vehicle {x.vehicle} at t={x.t:.2f} s" for x in lost)
                  + "; the others flew the mission to its end")
    if status == "finished" and mission.expect is None:
        reason = NO_EXPECTATIONS
    elif status == "finished":
        violated = verdict(recorder.expectation_results())
        if violated is not None:
            status, code, reason = "out_of_tolerance", EXIT_FAILED, violated
        elif any(r["pass"] is None for r in recorder.expectation_results()):
            reason = (
                f"flown for {duration:g} s of the planned {mission.duration:g} s; error "
                f"expectations not judged (they start at t="
                f"{mission.expectation_start():g} s)"
            )
    return status, code, reason
