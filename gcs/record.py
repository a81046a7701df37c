"""The run folder: everything a flight leaves on disk, written as the run goes.

Layout of a run folder::

    mission.yaml     the mission as flown, every default filled in (reloadable)
    telemetry.tlog   every MAVLink frame sent and received, pymavlink/MAVProxy tlog format:
                     per frame an 8-byte big-endian unix time in microseconds, then the raw
                     frame (readable by ``mavutil.mavlink_connection(path)`` and mavlogdump.py)
    log.csv          the numeric log, one row per control instant (layout below)
    events.log       one line per event: ``<t in s, sim time>\\t<text>`` (failsafes, modes, ...)
    summary.json     written at open with status "running", rewritten now and then during the
                     run and at close with the final status (finished, interrupted,
                     vehicle_lost, failsafe, ...)

``log.csv`` columns. The first column is ``t``, the sim time in s. Then, for every agent in
the order given to :class:`RunRecorder` (ids ascending in practice), 22 columns prefixed with
``a<id>_`` (all ENU world / FLU body, SI units):

    ===========================  ==============================================================
    ``x y z``                    position xi_i, m
    ``vx vy vz``                 velocity, m/s
    ``roll pitch yaw``           measured Euler angles (ZYX), rad
    ``roll_d pitch_d yaw_d``     desired Euler angles, rad
    ``ref_x ref_y ref_z``        where the law wants the agent: m(t) for the leader,
                                 xi_j + C_ji(t) for a follower of j, m
    ``ex ey ez``                 error e_n = xi_n - m(t) (35) or e_i = xi_i - xi_j - C_ji(t)
                                 (36), m
    ``rx ry rz``                 commanded acceleration r_i, m/s^2
    ``thrust``                   normalised collective thrust sent, 0..1
    ===========================  ==============================================================

After the agents, the station's deadlines at that tick (real time; empty in lockstep, which
has none): ``tick_late_ms`` how long after its deadline the tick started, ``telemetry_age_ms``
the age of the oldest sample it flew on (definition in :mod:`gcs.timing`), ``compute_ms`` the
time from the tick's start to this row.

An agent without a sample at an instant (a lost vehicle) gets empty cells, read back as NaN.
The file is flushed after every row, so a run that is killed leaves a readable log.

``summary.json`` per agent: ``convergence_time_5cm_s`` and ``convergence_time_1cm_s`` (the
first sample time after which |e| stays below the threshold until the end; null if it never
settles), ``rms_error_mm`` and ``max_error_mm`` over the evaluation window (the last
``evaluation_window`` seconds of the run, normally the last trajectory period),
``max_error_mm_run`` over the whole run, ``final_error_mm``, and ``max_attitude_error_deg``
(roll, pitch, yaw; |eta - eta_d| over the window, yaw wrapped to +-180). Memory stays
bounded: running values for the whole run, and a buffer of the window only.

``summary.json`` ``expectations``: one entry per bound of the mission's ``expect:`` block
(:mod:`gcs.expectations`): ``expectation`` (``leader.max_mm``, ``formation.rms_mm``,
``min_separation_m``, ...), ``bound``, ``measured`` (the worst agent's value), ``agent`` (or
``agents`` for a pair), ``t_s`` when it was worst, the judged ``span_s`` and ``pass``.
"""

from __future__ import annotations

import json
import math
import os
import struct
import threading
import time
import warnings
from collections import deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
import yaml

from gcs.expectations import ExpectationMonitor

#: Column suffixes of one agent's group in log.csv, in order.
AGENT_COLUMNS: tuple[str, ...] = (
    "x", "y", "z",
    "vx", "vy", "vz",
    "roll", "pitch", "yaw",
    "roll_d", "pitch_d", "yaw_d",
    "ref_x", "ref_y", "ref_z",
    "ex", "ey", "ez",
    "rx", "ry", "rz",
    "thrust",
)  # fmt: skip

#: The per-tick timing columns after the agents' (module docstring).
TIMING_COLUMNS: tuple[str, ...] = ("tick_late_ms", "telemetry_age_ms", "compute_ms")

#: How load_log groups an agent's columns: key suffix -> slice of AGENT_COLUMNS.
_GROUPS: dict[str, slice] = {
    "position": slice(0, 3),
    "velocity": slice(3, 6),
    "euler": slice(6, 9),
    "euler_d": slice(9, 12),
    "reference": slice(12, 15),
    "error": slice(15, 18),
    "r": slice(18, 21),
    "thrust": slice(21, 22),
}

#: Convergence thresholds on |e|, m, and their summary names.
_THRESHOLDS: tuple[tuple[float, str], ...] = ((0.05, "5cm"), (0.01, "1cm"))

#: Events kept in summary.json (all of them are in events.log).
_MAX_SUMMARY_EVENTS = 200

#: Sim time between rewrites of summary.json during the run, s.
_SUMMARY_PERIOD = 10.0

#: Wall time between flushes of the tlog, s (frames arrive at hundreds per second).
_TLOG_FLUSH_PERIOD = 0.5


@dataclass
class AgentSample:
    """One agent at one control instant, ENU world / FLU body."""

    position: np.ndarray
    """Position xi_i in ENU, m."""
    velocity: np.ndarray
    """Velocity in ENU, m/s."""
    euler: np.ndarray
    """Measured roll, pitch, yaw (ZYX, FLU body in ENU), rad."""
    euler_d: np.ndarray
    """Desired roll, pitch, yaw, rad."""
    reference: np.ndarray
    """Where the law wants the agent: m(t) (leader) or xi_j + C_ji(t) (follower), ENU, m."""
    error: np.ndarray
    """Error e_n = xi_n - m(t) (35) or e_i = xi_i - xi_j - C_ji(t) (36), ENU, m."""
    r: np.ndarray
    """Commanded acceleration r_i, ENU, m/s^2."""
    thrust: float
    """Normalised collective thrust sent, 0..1."""

    def row(self) -> list[float]:
        """The 22 values of this sample in AGENT_COLUMNS order."""
        parts = (
            self.position, self.velocity, self.euler, self.euler_d,
            self.reference, self.error, self.r,
        )  # fmt: skip
        values = [float(v) for part in parts for v in np.asarray(part, dtype=float).reshape(3)]
        values.append(float(self.thrust))
        return values


class SampleTable(Mapping[int, AgentSample]):
    """Every agent's sample of one control instant as one table: row k is agent agents[k],
    its 22 columns in AGENT_COLUMNS order (m, m/s, rad, m/s^2; thrust 0..1). It reads as a
    mapping agent -> AgentSample (views of the row, built on access); the recorder formats
    and judges the table as a whole."""

    def __init__(self, agents: Sequence[int], table: np.ndarray) -> None:
        if table.shape != (len(agents), len(AGENT_COLUMNS)):
            raise ValueError(f"sample table: expected shape ({len(agents)}, "
                             f"{len(AGENT_COLUMNS)}), got {table.shape}")
        self.agents = list(agents)
        self.table = table
        self._row = {a: k for k, a in enumerate(self.agents)}

    @classmethod
    def of(cls, agents: Sequence[int], position: np.ndarray, velocity: np.ndarray,
           euler: np.ndarray, euler_d: np.ndarray, reference: np.ndarray, error: np.ndarray,
           r: np.ndarray, thrust: np.ndarray) -> SampleTable:
        """From (N, 3) columns of AgentSample's fields and (N,) thrusts, rows in agents order."""
        return cls(agents, np.concatenate([position, velocity, euler, euler_d, reference,
                                           error, r, thrust[:, None]], axis=1))

    def __getitem__(self, agent: int) -> AgentSample:
        row = self.table[self._row[agent]]
        return AgentSample(position=row[0:3], velocity=row[3:6], euler=row[6:9],
                           euler_d=row[9:12], reference=row[12:15], error=row[15:18],
                           r=row[18:21], thrust=float(row[21]))

    def __iter__(self) -> Iterator[int]:
        return iter(self.agents)

    def __len__(self) -> int:
        return len(self.agents)


def attitude_error(euler: np.ndarray, euler_d: np.ndarray) -> np.ndarray:
    """eta - eta_d for roll, pitch, yaw, rad, each wrapped to (-pi, pi].

    Wrapping matters for yaw: the leader's desired yaw is unwrapped while measured yaw comes
    back in -pi..pi, and a 2 pi difference is no error at all.
    """
    d = np.asarray(euler, dtype=float) - np.asarray(euler_d, dtype=float)
    return np.angle(np.exp(1j * d))


class TlogWriter:
    """Appends MAVLink frames to a tlog, safely from several links (threads) at once.

    Format (pymavlink/MAVProxy): for every frame, its receive/send time as an unsigned 64-bit
    big-endian count of microseconds since the unix epoch, then the raw frame bytes.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._file: IO[bytes] | None = open(self.path, "wb")  # noqa: SIM115 (lives with self)
        self._lock = threading.Lock()
        self._last_flush = time.monotonic()
        self.frames = 0

    def write(self, frame: bytes, t_unix: float | None = None) -> None:
        """Record one raw MAVLink frame seen at unix time t_unix (s; now if None)."""
        stamp = time.time() if t_unix is None else t_unix
        data = struct.pack(">Q", round(stamp * 1e6)) + bytes(frame)
        with self._lock:
            if self._file is None:
                return  # frames racing the close of the run are dropped, not an error
            self._file.write(data)
            self.frames += 1
            now = time.monotonic()
            if now - self._last_flush >= _TLOG_FLUSH_PERIOD:
                self._file.flush()
                self._last_flush = now

    def flush(self) -> None:
        """Push buffered frames to the file."""
        with self._lock:
            if self._file is not None:
                self._file.flush()

    def close(self) -> None:
        """Flush and close; later writes are ignored."""
        with self._lock:
            if self._file is not None:
                self._file.close()
                self._file = None


class _AgentStats:
    """Running statistics of one agent's error over the whole run (bounded memory)."""

    def __init__(self) -> None:
        # Per threshold: the time since which |e| has stayed below it (None while above).
        self.settled_since: list[float | None] = [None] * len(_THRESHOLDS)
        self.max_error = 0.0
        self.final_error = math.nan

    def update(self, t: float, e_norm: float) -> None:
        if not math.isfinite(e_norm):
            return
        for k, (threshold, _) in enumerate(_THRESHOLDS):
            if e_norm >= threshold:
                self.settled_since[k] = None
            elif self.settled_since[k] is None:
                self.settled_since[k] = t
        self.max_error = max(self.max_error, e_norm)
        self.final_error = e_norm


def _finite_or_none(value: Any) -> Any:
    """JSON-safe copy: numpy scalars to Python, NaN/inf to null (JSON has no NaN)."""
    if isinstance(value, dict):
        return {str(k): _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite_or_none(v) for v in value]
    if isinstance(value, np.ndarray):
        return [_finite_or_none(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _write_json_atomically(path: Path, data: dict) -> None:
    """Write JSON through a temporary file and a rename, so readers never see half a file."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(_finite_or_none(data), f, indent=2, allow_nan=False)
        f.write("\n")
    os.replace(tmp, path)


class RunRecorder:
    """Writes one run folder incrementally (layout in the module docstring)."""

    def __init__(
        self, out_dir: Path, agents: list[int], leader: int, evaluation_window: float
    ) -> None:
        """Create the folder and open its files.

        agents: MAVLink sysids in log column order; leader: the leader's sysid;
        evaluation_window: length of the final stretch the RMS/max errors are taken over, s
        (the trajectory period; <= 0 means the whole run).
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
        self._closed = False
        self._summary: dict[str, Any] = {}

        self._csv = open(self.out_dir / "log.csv", "w", encoding="utf-8")  # noqa: SIM115
        header = ["t"] + [f"a{i}_{c}" for i in self.agents for c in AGENT_COLUMNS]
        header += TIMING_COLUMNS
        self._csv.write(",".join(header) + "\n")
        self._csv.flush()
        self._events_file = open(self.out_dir / "events.log", "w", encoding="utf-8")  # noqa: SIM115
        self._tlog: TlogWriter | None = None

        self._t_first: float | None = None
        self._t_last: float | None = None
        self._rows = 0
        self._stats = {i: _AgentStats() for i in self.agents}
        # Window buffer: (t, |e| per agent, |eta - eta_d| per agent and axis).
        self._window: deque[tuple[float, np.ndarray, np.ndarray]] = deque()
        self._events: deque[dict[str, Any]] = deque(maxlen=_MAX_SUMMARY_EVENTS)
        self._events_total = 0
        self._next_summary_t = _SUMMARY_PERIOD
        # Window statistics as running sums, used when the window is the whole run.
        self.timing: Callable[[], dict[str, Any]] | None = None
        """Gives the run's deadline measurements for summary.json's ``timing`` (the station's)."""
        self._sum_sq = np.zeros(len(self.agents))
        self._count = np.zeros(len(self.agents))
        self._max_e = np.full(len(self.agents), np.nan)
        self._max_att = np.full((len(self.agents), 3), np.nan)
        self._monitor: ExpectationMonitor | None = None
        self._row_format = ",".join(["%.9g"] * (len(AGENT_COLUMNS) * len(self.agents)))
        self._table_agents: list[int] = []
        self._table_index = np.arange(len(self.agents))
        self._write_summary("running", {}, [])

    # -- files -------------------------------------------------------------------------

    def write_mission(self, resolved: dict) -> None:
        """Write the mission as flown (defaults filled in) to mission.yaml."""
        with open(self.out_dir / "mission.yaml", "w", encoding="utf-8") as f:
            yaml.safe_dump(resolved, f, sort_keys=False, default_flow_style=None)

    def tlog(self) -> TlogWriter:
        """The run's telemetry.tlog writer, one for all links (created on first call)."""
        if self._tlog is None:
            self._tlog = TlogWriter(self.out_dir / "telemetry.tlog")
        return self._tlog

    # -- data --------------------------------------------------------------------------

    def log(self, t: float, samples: Mapping[int, AgentSample],
            timing: tuple[float, float, float] | None = None) -> None:
        """Append one control instant at sim time t (s); agents missing from samples get
        empty cells; ``timing`` is the tick's (lateness, telemetry age, compute time), ms
        (None in lockstep: empty cells)."""
        if self._closed:
            return
        cells = [f"{t:.6f}"]
        table = self._table_rows(samples)
        if table is not None:
            # the whole instant at once: one formatting call, the norms and errors by rows
            cells.append(self._row_format % tuple(table.ravel().tolist()))
            positions = table[:, 0:3]
            e_norms = np.linalg.norm(table[:, 15:18], axis=1)
            att_errors = np.abs(attitude_error(table[:, 6:9], table[:, 9:12]))
            for agent, e_norm in zip(self.agents, e_norms.tolist(), strict=True):
                self._stats[agent].update(t, e_norm)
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
                self._stats[agent].update(t, e_norms[k])
        if timing is None:
            cells.extend([""] * len(TIMING_COLUMNS))
        else:
            cells.extend("" if not math.isfinite(v) else f"{v:.3f}" for v in timing)
        self._csv.write(",".join(cells) + "\n")
        self._csv.flush()
        if self._monitor is not None:
            self._monitor.update(t, e_norms, positions)

        if self._t_first is None:
            self._t_first = t
        self._t_last = t
        self._rows += 1
        self._window.append((t, e_norms, att_errors))
        if self.evaluation_window > 0:
            # Keep samples with t >= t_last - window: exactly the final stretch at close.
            while self._window and self._window[0][0] < t - self.evaluation_window - 1e-9:
                self._window.popleft()
        else:
            # The window is the whole run: fold into running sums instead of keeping history.
            self._fold_whole_run()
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

    def event(self, t: float, text: str) -> None:
        """Record an event (failsafe, mode change, vehicle lost, ...) at sim time t, s."""
        line = " ".join(str(text).split())  # one event, one line
        self._events_file.write(f"{t:.6f}\t{line}\n")
        self._events_file.flush()
        self._events.append({"t": float(t), "text": line})
        self._events_total += 1

    def close(self, status: str, link_stats: dict, failsafes: list[dict]) -> dict:
        """Finish the run: flush and close every file, write the final summary.json.

        status: finished, interrupted, vehicle_lost, failsafe, ...; link_stats: per link
        counters (sent, received, dropped, ...); failsafes: what tripped, when.
        Returns the summary. Closing twice returns the first summary.
        """
        if self._closed:
            return self._summary
        self._closed = True
        self._csv.close()
        self._events_file.close()
        if self._tlog is not None:
            self._tlog.close()
        return self._write_summary(status, link_stats, failsafes)

    # -- expectations ------------------------------------------------------------------

    def watch(self, monitor: ExpectationMonitor) -> None:
        """Check the mission's expectations from every logged instant (gcs.expectations);
        the summary's ``expectations`` lists each with its measured value and pass/fail."""
        self._monitor = monitor

    def expectation_results(self) -> list[dict[str, Any]]:
        """Each expectation so far (empty without a monitor)."""
        return self._monitor.results() if self._monitor is not None else []

    # -- summary -----------------------------------------------------------------------

    def _fold_whole_run(self) -> None:
        """Move the newest window entry into the whole-run running sums."""
        _, e, att = self._window.pop()
        ok = np.isfinite(e)
        self._sum_sq[ok] += e[ok] ** 2
        self._count[ok] += 1
        self._max_e = np.fmax(self._max_e, e)
        self._max_att = np.fmax(self._max_att, att)

    def _window_stats(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[float, float]]:
        """RMS |e|, max |e| (m) and max attitude error per axis (rad) over the window."""
        n = len(self.agents)
        if self.evaluation_window <= 0:
            with np.errstate(invalid="ignore", divide="ignore"):
                rms = np.sqrt(self._sum_sq / self._count)
            if self._t_first is None or self._t_last is None:
                return rms, self._max_e, self._max_att, (math.nan, math.nan)
            return rms, self._max_e, self._max_att, (self._t_first, self._t_last)
        if not self._window:
            return (np.full(n, np.nan), np.full(n, np.nan), np.full((n, 3), np.nan),
                    (math.nan, math.nan))  # fmt: skip
        e = np.array([row[1] for row in self._window])
        att = np.array([row[2] for row in self._window])
        with warnings.catch_warnings():
            # All-NaN columns (an agent lost for the whole window) give NaN, and warn.
            warnings.simplefilter("ignore", RuntimeWarning)
            rms = np.sqrt(np.nanmean(e**2, axis=0))
            max_e = np.nanmax(e, axis=0)
            max_att = np.nanmax(att, axis=0)
        return rms, max_e, max_att, (self._window[0][0], self._window[-1][0])

    def _write_summary(self, status: str, link_stats: dict, failsafes: list[dict]) -> dict:
        rms, max_e, max_att, span = self._window_stats()
        per_agent: dict[str, Any] = {}
        for k, agent in enumerate(self.agents):
            stats = self._stats[agent]
            entry: dict[str, Any] = {"role": "leader" if agent == self.leader else "follower"}
            for (_, name), since in zip(_THRESHOLDS, stats.settled_since, strict=True):
                entry[f"convergence_time_{name}_s"] = since
            entry["rms_error_mm"] = 1e3 * float(rms[k])
            entry["max_error_mm"] = 1e3 * float(max_e[k])
            entry["max_error_mm_run"] = 1e3 * stats.max_error if self._rows else math.nan
            entry["final_error_mm"] = 1e3 * stats.final_error
            entry["max_attitude_error_deg"] = dict(
                zip(("roll", "pitch", "yaw"), np.degrees(max_att[k]).tolist(), strict=True)
            )
            per_agent[str(agent)] = entry
        duration = (
            (self._t_last - self._t_first)
            if self._t_first is not None and self._t_last is not None
            else 0.0
        )
        self._summary = {
            "status": status,
            "started_unix": self._started_unix,
            "wall_time_s": time.monotonic() - self._started_wall,
            "duration_s": duration,
            "t_start_s": self._t_first,
            "t_end_s": self._t_last,
            "samples": self._rows,
            "leader": self.leader,
            "agents": self.agents,
            "evaluation_window_s": self.evaluation_window,
            "evaluation_span_s": list(span),
            "per_agent": per_agent,
            "link_stats": link_stats,
            "failsafes": failsafes,
            "events_total": self._events_total,
            "events": list(self._events),
            "tlog_frames": self._tlog.frames if self._tlog is not None else 0,
            "expectations": self.expectation_results(),
        }
        if self.timing is not None:
            self._summary["timing"] = self.timing()
        _write_json_atomically(self.out_dir / "summary.json", self._summary)
        return _finite_or_none(self._summary)


def load_log(run_dir: Path) -> dict[str, np.ndarray]:
    """Read a run folder's log.csv back.

    Returns ``t`` (N,), s; ``agents`` (sysids, int array); ``leader`` (0-d int array, -1 if
    summary.json is missing); per agent ``a<id>_position``, ``_velocity``, ``_euler``,
    ``_euler_d``, ``_reference``, ``_error``, ``_r`` as (N, 3) and ``a<id>_thrust`` as (N,);
    also every raw column by its header name. A truncated last row (killed run) is dropped.
    """
    run_dir = Path(run_dir)
    with open(run_dir / "log.csv", encoding="utf-8") as f:
        header = f.readline().strip().split(",")
        rows = []
        for line in f:
            cells = line.rstrip("\n").split(",")
            if len(cells) != len(header) or not line.endswith("\n"):
                break  # the row being written when the run died
            rows.append([float(c) if c else math.nan for c in cells])
    data = np.array(rows, dtype=float).reshape(-1, len(header))
    out: dict[str, np.ndarray] = {name: data[:, k] for k, name in enumerate(header)}
    agents = sorted(
        {int(name.split("_", 1)[0][1:]) for name in header[1:] if name not in TIMING_COLUMNS},
        key=lambda i: header.index(f"a{i}_x"),
    )
    out["agents"] = np.array(agents, dtype=int)
    for agent in agents:
        first = header.index(f"a{agent}_x")
        for group, cols in _GROUPS.items():
            block = data[:, first + cols.start : first + cols.stop]
            out[f"a{agent}_{group}"] = block[:, 0] if group == "thrust" else block
    leader = -1
    try:
        with open(run_dir / "summary.json", encoding="utf-8") as f:
            leader = int(json.load(f)["leader"])
    except (OSError, ValueError, KeyError, TypeError):
        pass
    out["leader"] = np.array(leader)
    return out
