"""A run's telemetry.tlog read quickly, and the real-time figures `formation bench` takes
from it: setpoint burst intervals, telemetry age and setpoints per second per vehicle.

A tlog is 8-byte big-endian microseconds (unix time) before each MAVLink 2 frame, as
gcs.record.tlog writes it; times here are wall seconds of the station's receipt, ages and
intervals milliseconds.
"""

from __future__ import annotations

import math
import statistics
import struct
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from gcs.record.tlog import tlog_frames

__all__ = ["realtime_figures", "tlog_figures", "tlog_frames"]
__all__ = ["rate_step_rms", "realtime_figures", "tlog_figures", "tlog_frames"]
SET_ATTITUDE_TARGET_ID, LOCAL_POSITION_NED_ID = 82, 32
_TARGET_SYSTEM_AT = 36  # SET_ATTITUDE_TARGET payload: u32, float[4], 3 floats, float, then u8


def tlog_figures(run_dir: Path) -> dict[str, float]:
    """From the tlog: setpoint bursts' interval p99 (ms), telemetry age p99 relative to the
    freshest sample of each vehicle (ms), SET_ATTITUDE_TARGET per second per vehicle (min,
    median)."""
    setpoints: dict[int, list[float]] = defaultdict(list)
    lag: dict[int, list[float]] = defaultdict(list)
    for stamp, sysid, msgid, payload in tlog_frames(run_dir / "telemetry.tlog"):
        if msgid == SET_ATTITUDE_TARGET_ID and len(payload) > _TARGET_SYSTEM_AT:
            setpoints[payload[_TARGET_SYSTEM_AT]].append(stamp)
        elif msgid == LOCAL_POSITION_NED_ID and len(payload) >= 4:
            lag[sysid].append(stamp - struct.unpack_from("<I", payload)[0] / 1000.0)
    first = min(setpoints, default=None)
    intervals = np.diff(setpoints[first]) if first is not None else np.array([])
    ages = [np.array(v) - min(v) for v in lag.values()]
    age = np.concatenate(ages) if ages else np.array([])
    # Each vehicle's rate over its own stream, first to last setpoint (arming included).
    rates = [(len(v) - 1) / (v[-1] - v[0])
             for v in setpoints.values() if len(v) > 1 and v[-1] > v[0]]  # fmt: skip
    return {
        "tick_p99_ms": 1e3 * float(np.percentile(intervals, 99)) if intervals.size else math.nan,
        "age_p99_ms": 1e3 * float(np.percentile(age, 99)) if age.size else math.nan,
        "setpoints_per_s_min": min(rates, default=math.nan),
        "setpoints_per_s_median": statistics.median(rates) if rates else math.nan,
    }


def _p99(timing: dict[str, Any], key: str) -> float | None:
    value = timing.get(key)
    return value.get("p99") if isinstance(value, dict) else None


def realtime_figures(run_dir: Path, summary: dict[str, Any]) -> dict[str, float | str]:
    """Tick and age p99 from summary.json's timing if recorded, else the tlog's estimates
    (ms), and where each came from (``tick_source``, ``age_source``)."""
    figures: dict[str, float | str] = dict(tlog_figures(run_dir))
    timing = summary.get("timing") or {}
    tick, age = _p99(timing, "tick_lateness_ms"), _p99(timing, "telemetry_age_ms")
    if tick is not None:
        figures["tick_p99_ms"], figures["tick_source"] = tick, "summary: tick lateness"
    else:
        figures["tick_source"] = "tlog: setpoint interval"
    compute = _p99(timing, "compute_ms")
    figures["compute_p99_ms"] = compute if compute is not None else math.nan
    if age is not None:
        figures["age_p99_ms"], figures["age_source"] = age, "summary"
    else:
        figures["age_source"] = "tlog: relative to freshest"
    return figures


_RATES = struct.Struct("<20x4f")  # SET_ATTITUDE_TARGET: body roll, pitch, yaw rates, thrust
_TARGET_FIELDS_END = 39  # payload length with every field (MAVLink 2 trims trailing zeros)


def rate_step_rms(run_dir: Path) -> float:
    """rms of the step-to-step change of the roll and pitch feed-forward rates (rad/s) of
    every SET_ATTITUDE_TARGET with thrust in the run's tlog, per target vehicle: the part of
    the rate setpoint that noise makes (the trajectory's own rates change by far less in a
    20 ms tick)."""
    rates: dict[int, list[tuple[float, float]]] = defaultdict(list)
    for _, _, msgid, payload in tlog_frames(run_dir / "telemetry.tlog"):
        if msgid != SET_ATTITUDE_TARGET_ID:
            continue
        full = payload.ljust(_TARGET_FIELDS_END, b"\0")
        roll, pitch, _, thrust = _RATES.unpack_from(full)
        if thrust > 0.0:
            rates[full[_TARGET_SYSTEM_AT]].append((roll, pitch))
    steps = np.concatenate([np.diff(np.array(r), axis=0) for r in rates.values()])
    return float(np.sqrt(np.mean(steps**2)))
