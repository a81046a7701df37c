"""The run folder: everything a flight leaves on disk, written as the run goes.

Layout of a run folder (every file, column and summary field: docs/record.md)::

    mission.yaml      the mission as flown, every default filled in (reloadable)
    telemetry.tlog    every MAVLink frame sent and received, pymavlink/MAVProxy tlog format,
                      stamped on the flight's clock (`gcs.record.tlog`)
    log.csv           the numeric log, one row per control instant; its columns, units and
                      frames: `gcs.record.columns` (ENU world / FLU body, SI units, radians)
    datapackage.json  log.csv as a Frictionless Tabular Data Package (`gcs.record.datapackage`)
    events.log        one line per event: ``<t in s, mission time>\\t<text>``
    summary.json      written at open with status "running", rewritten every 10 s of mission
                      time and at close with the final status (finished, interrupted,
                      vehicle_lost, failsafe, ...)

An agent without a sample at an instant (a lost vehicle) gets empty cells, read back as NaN.
log.csv is flushed after every row, so a run that is killed leaves a readable log. A disk
that refuses a write (full, gone) stops the flight with status ``record_failed``
(`gcs.record.files`): the files keep what was flushed before, summary.json its last
complete version.

This module's :class:`RunRecorder` writes the folder; the pieces are their own modules:
``samples`` (an instant's samples), ``columns`` (log.csv's columns described), ``log_csv``
(the header and ``load_log``), ``datapackage``, ``tlog``, ``events``, ``stats`` (the
summary's error statistics), ``provenance`` (software version, mission hash) and ``summary``
(JSON), all in ``gcs.record``.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from gcs.errors import StationStop
from gcs.record.columns import TRUTH_FIELDS, log_columns
from gcs.record.datapackage import DATAPACKAGE, datapackage
from gcs.record.events import EventLog
from gcs.record.expectations import ExpectationMonitor
from gcs.record.files import RecordFile, record_failure
from gcs.record.log_csv import TIMING_COLUMNS
from gcs.record.provenance import sha256_hex, software
from gcs.record.samples import AGENT_COLUMNS, AgentSample, SampleTable
from gcs.record.stats import ErrorStatistics, attitude_error
from gcs.record.summary import finite_or_none, write_json_atomically
from gcs.record.tlog import TlogWriter
from gcs.safety.separation import closest_pair

# The recorder takes AgentSample/SampleTable instants: they are part of its interface.
__all__ = ["AgentSample", "RunRecorder", "SampleTable"]

#: Mission time between rewrites of summary.json during the run, s.
_SUMMARY_PERIOD = 10.0


class RunRecorder:
    """Writes one run folder incrementally (layout in the module docstring)."""

    def __init__(
        self, out_dir: Path, agents: list[int], leader: int, evaluation_window: float,
        truth: bool = False, clock: str = "realtime",
    ) -> None:
        """Create the folder and open its files.

        agents: MAVLink sysids in log column order; leader: the leader's sysid;
        evaluation_window: length of the final stretch the RMS/max errors are taken over, s
        (the trajectory period; <= 0 means the whole run); truth: log.csv gets the truth
        columns (``gcs.estimation.truth``) after the timing columns; clock: "lockstep" or
        "realtime", the clock the tlog is stamped on (`gcs.record.tlog`; a mission written
        with `write_mission` says which itself).
        """
        if leader not in agents:
            raise ValueError(f"leader {leader} is not one of the agents {agents}")
        if len(set(agents)) != len(agents):
            raise ValueError(f"agent ids must be unique, got {agents}")
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.agents = list(agents)
        self.leader = leader
        self.evaluation_window = float(evaluation_window)
        self._started_unix = time.time()
        self._started_wall = time.monotonic()
        # (mission s, wall s) of the first and the latest row of the flight (t >= 0)
        self._flight: list[tuple[float, float]] = []
        self._closed = False
        self._summary: dict[str, Any] = {}
        self.clock = clock
        self._mission_sha256: str | None = None

        self._csv = RecordFile(self.out_dir / "log.csv")
        self.truth = truth
        columns = log_columns(self.agents, truth)
        self._csv.write(",".join(c.name for c in columns) + "\n", flush=True)
        write_json_atomically(self.out_dir / DATAPACKAGE, datapackage(columns))
        self._events = EventLog(self.out_dir / "events.log")
        self._tlog: TlogWriter | None = None

        self._stats = ErrorStatistics(self.agents, leader, self.evaluation_window)
        self._next_summary_t = _SUMMARY_PERIOD
        self.timing: Callable[[], dict[str, Any]] | None = None
        """Gives the run's deadline measurements for summary.json's ``timing`` (the station's)."""
        self._monitor: ExpectationMonitor | None = None
        self.safety: Callable[[], dict[str, Any]] | None = None
        """Gives summary.json's ``safety`` block (the station's guard)."""
        self._closest: dict[str, Any] = {"m": math.inf, "agents": None, "t_s": None}
        self._pending: tuple[float, np.ndarray | None, np.ndarray | None, np.ndarray | None,
                             np.ndarray] | None = None
        """The latest row's numbers not yet folded into the statistics (`account`)."""
        self.flush_rows = True
        """Flush log.csv after every row (a killed run loses nothing; `gcs.bench.record`)."""
        self._row_format = ",".join(["%.9g"] * (len(AGENT_COLUMNS) * len(self.agents)))
        self._table_agents: list[int] = []
        self._table_index = np.arange(len(self.agents))
        self._write_summary("running", {}, [])

    # -- files -------------------------------------------------------------------------

    def write_mission(self, resolved: dict[str, Any]) -> None:
        """Write the mission as flown (defaults filled in) to mission.yaml; the summary names
        the file's sha256, and the tlog is stamped on the clock it names (``clock.mode``)."""
        text = yaml.safe_dump(resolved, sort_keys=False, default_flow_style=None)
        data = text.encode("utf-8")
        (self.out_dir / "mission.yaml").write_bytes(data)
        self._mission_sha256 = sha256_hex(data)
        clock = resolved.get("clock")
        if isinstance(clock, dict) and clock.get("mode") in ("lockstep", "realtime"):
            self.clock = clock["mode"]
        if self._tlog is not None and self.clock == "lockstep":
            self._tlog.stamp_lockstep(self._started_unix)

    def tlog(self) -> TlogWriter:
        """The run's telemetry.tlog writer, one for all links (created on first call)."""
        if self._tlog is None:
            self._tlog = TlogWriter(self.out_dir / "telemetry.tlog")
            if self.clock == "lockstep":
                self._tlog.stamp_lockstep(self._started_unix)
        return self._tlog

    # -- data --------------------------------------------------------------------------

    def log(self, t: float, samples: Mapping[int, AgentSample],
            timing: tuple[float, float, float] | None = None,
            truth: np.ndarray | None = None) -> None:
        """Append one control instant at mission time t (s); agents missing from samples get
        empty cells; ``timing`` is the tick's (lateness, telemetry age, compute time), ms
        (None in lockstep: empty cells); ``truth`` (agents, 6) the truth columns (with
        ``truth`` on; NaN cells empty)."""
        if self._closed:
            return
        self.account()
        if t >= 0.0:
            now = (t, time.monotonic())
            if self._flight:
                self._flight[1] = now
            else:
                self._flight = [now, now]
        cells = [f"{t:.6f}"]
        table = self._table_rows(samples)
        if table is not None:
            # the whole instant at once: one formatting call, the norms and errors by rows
            cells.append(self._row_format % tuple(table.ravel().tolist()))
            positions = table[:, 0:3]
            e_norms = att_errors = None  # from the table, in `account`
        else:
            e_norms = np.full(len(self.agents), np.nan)
            att_errors = np.full((len(self.agents), 3), np.nan)
            positions = np.full((len(self.agents), 3), np.nan)
            for k, agent in enumerate(self.agents):
                sample = samples.get(agent)
                if sample is None:
                    cells.extend([""] * len(AGENT_COLUMNS))
                    continue
                cells.extend(f"{v:.9g}" for v in sample.row())
                positions[k] = sample.position
                e_norms[k] = float(np.linalg.norm(sample.error))
                att_errors[k] = np.abs(attitude_error(sample.euler, sample.euler_d))
        if timing is None:
            cells.extend([""] * len(TIMING_COLUMNS))
        else:
            cells.extend("" if not math.isfinite(v) else f"{v:.3f}" for v in timing)
        d, a, b = closest_pair(positions)
        cells.append(f"{d:.6f}" if math.isfinite(d) else "")
        if d < self._closest["m"]:
            self._closest = {"m": d, "agents": [self.agents[a], self.agents[b]], "t_s": t}
        if self.truth:
            values = (np.full(len(self.agents) * len(TRUTH_FIELDS), np.nan) if truth is None
                      else np.asarray(truth, dtype=float).ravel())
            cells.extend("" if not math.isfinite(v) else f"{v:.9g}" for v in values.tolist())
        self._csv.write(",".join(cells) + "\n", flush=self.flush_rows)
        stop = self.failure()
        if stop is not None:
            raise stop
        self._pending = (t, table, e_norms, att_errors, positions)

    def account(self) -> None:
        """Fold the latest row into the summary's statistics and expectations (and rewrite
        summary.json every 10 s of mission time). `log` leaves this for later so that the
        station can do it while the vehicles step (lockstep) or before its next deadline;
        every reader of the statistics, and the next `log`, folds first."""
        pending, self._pending = self._pending, None
        if pending is None:
            return
        t, table, e_norms, att_errors, positions = pending
        if e_norms is None or att_errors is None:
            assert table is not None
            e_norms = np.linalg.norm(table[:, 15:18], axis=1)
            att_errors = np.abs(attitude_error(table[:, 6:9], table[:, 9:12]))
        if self._monitor is not None:
            self._monitor.update(t, e_norms, positions)
        self._stats.add(t, e_norms, att_errors)
        if t >= self._next_summary_t:
            self._next_summary_t = t + _SUMMARY_PERIOD
            self._write_summary("running", {}, [])

    def _table_rows(self, samples: Mapping[int, AgentSample]) -> np.ndarray | None:
        """A SampleTable's rows in this recorder's agent order, when it has every agent."""
        if not isinstance(samples, SampleTable):
            return None
        if samples.agents != self._table_agents:
            if set(samples.agents) != set(self.agents):
                return None
            self._table_agents = samples.agents
            self._table_index = np.array([samples.agents.index(a) for a in self.agents])
        return samples.table[self._table_index]

    def failure(self) -> StationStop | None:
        """The ``record_failed`` stop, once a file of the record could not be written."""
        return record_failure(self._csv, self._events.file,
                              self._tlog.file if self._tlog is not None else None)

    def flush(self) -> None:
        """Push every file's buffer to the disk (a failure shows in `failure`)."""
        self._csv.flush()
        self._events.file.flush()
        if self._tlog is not None:
            self._tlog.flush()

    def event(self, t: float, text: str) -> None:
        """Record an event (failsafe, mode change, vehicle lost, ...) at mission time t, s."""
        self._events.write(t, text)

    def close(self, status: str, link_stats: dict[str, Any],
              failsafes: list[dict[str, Any]]) -> dict[str, Any]:
        """Finish the run: flush and close every file, write the final summary.json.

        status: finished, interrupted, vehicle_lost, failsafe, ...; link_stats: per link
        counters (sent, received, dropped, ...); failsafes: what tripped, when.
        Returns the summary. Closing twice returns the first summary.
        """
        if self._closed:
            return self._summary
        self.account()
        self._closed = True
        self._csv.close()
        self._events.close()
        if self._tlog is not None:
            self._tlog.close()
        return self._write_summary(status, link_stats, failsafes)

    # -- expectations ------------------------------------------------------------------

    def watch(self, monitor: ExpectationMonitor) -> None:
        """Check the mission's expectations from every logged instant (gcs.record.expectations);
        the summary's ``expectations`` lists each with its measured value and pass/fail."""
        self._monitor = monitor

    def expectation_results(self) -> list[dict[str, Any]]:
        """Each expectation so far (empty without a monitor)."""
        self.account()
        return self._monitor.results() if self._monitor is not None else []

    # -- summary -----------------------------------------------------------------------

    def _write_summary(self, status: str, link_stats: dict[str, Any],
                       failsafes: list[dict[str, Any]]) -> dict[str, Any]:
        self.account()
        per_agent, span = self._stats.per_agent()
        self._summary = {
            "status": status,
            "software": software(),
            "mission_sha256": self._mission_sha256,
            "clock": self.clock,
            "started_unix": self._started_unix,
            "wall_time_s": time.monotonic() - self._started_wall,
            # the flight alone, first to last row: its own pace, without start-up or landing
            "flight_mission_s": self._flight[1][0] - self._flight[0][0] if self._flight else None,
            "flight_wall_s": self._flight[1][1] - self._flight[0][1] if self._flight else None,
            "duration_s": self._stats.duration(),
            "t_start_s": self._stats.t_first,
            "t_end_s": self._stats.t_last,
            "samples": self._stats.rows,
            "leader": self.leader,
            "agents": self.agents,
            "evaluation_window_s": self.evaluation_window,
            "evaluation_span_s": list(span),
            "per_agent": per_agent,
            "link_stats": link_stats,
            "failsafes": failsafes,
            "events_total": self._events.total,
            "events": self._events.recent(),
            "tlog_frames": self._tlog.frames if self._tlog is not None else 0,
            "expectations": self.expectation_results(),
            "min_separation": dict(self._closest),
        }
        if self.safety is not None:
            self._summary["safety"] = self.safety()
        if self.timing is not None:
            self._summary["timing"] = self.timing()
        with contextlib.suppress(OSError):
            # a full disk: the last complete summary.json stays; failure() says why
            write_json_atomically(self.out_dir / "summary.json", self._summary)
        return finite_or_none(self._summary)
