"""The results table `formation run` prints from a run's summary.json: per agent the
convergence times (s, mission time, from the whole flight) and the RMS and max formation /
tracking error (mm) over the evaluation window the header names, then each expectation.

Values are rounded to what they mean: times to 0.01 s (a tick is 0.02 s at 50 Hz), errors to
3 significant digits (whole mm from 100 mm up); a missing value is ``-``; columns are aligned
whatever the widths.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["expectation_lines", "millimetres", "results_lines"]


def millimetres(value: float | None) -> str:
    """An error in mm to 3 significant digits (whole mm from 100 up, at most 4 decimals)."""
    if value is None or not math.isfinite(value):
        return "-"
    if abs(value) >= 100.0 or value == 0.0:
        return f"{value:.0f} mm" if value else "0 mm"
    decimals = min(4, max(0, 2 - math.floor(math.log10(abs(value)))))
    return f"{value:.{decimals}f} mm"


def _seconds(value: float | None) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.2f} s"


def _table(rows: Sequence[Sequence[str]], left: int) -> list[str]:
    """Rows of cells in columns as wide as their widest cell: the first ``left`` columns
    left-aligned (names), the others right-aligned (numbers)."""
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
    return ["  ".join(c.ljust(w) if k < left else c.rjust(w)
                      for k, (c, w) in enumerate(zip(r, widths, strict=True))).rstrip()
            for r in rows]


def results_lines(summary: Mapping[str, Any], verbose: bool = False) -> list[str]:
    """The per-agent table of a summary (with ``verbose``, also the whole flight's max error
    and the final error), headed by the span its errors are taken over."""
    agents: Mapping[str, Mapping[str, Any]] = summary.get("per_agent", {})
    if not agents:
        return []
    span = summary.get("evaluation_span_s") or [math.nan, math.nan]
    if all(isinstance(t, int | float) and math.isfinite(t) for t in span):
        head = f"errors over {span[0]:.1f}-{span[1]:.1f} s; convergence over the whole flight"
    else:
        head = "errors: no samples in the evaluation window"
    names = ["agent", "role", "error < 5 cm from", "error < 1 cm from", "RMS error", "max error"]
    if verbose:
        names += ["max error (flight)", "final error"]
    rows = [names]
    for aid, a in agents.items():
        row = [f"R{aid}", str(a.get("role", "")), _seconds(a.get("convergence_time_5cm_s")),
               _seconds(a.get("convergence_time_1cm_s")), millimetres(a.get("rms_error_mm")),
               millimetres(a.get("max_error_mm"))]
        if verbose:
            row += [millimetres(a.get("max_error_mm_run")), millimetres(a.get("final_error_mm"))]
        rows.append(row)
    return [head, *_table(rows, 2)]


def expectation_lines(results: Sequence[Mapping[str, Any]]) -> list[str]:
    """One line per expectation: its bound, what was measured, ok / VIOLATED / not judged."""
    lines = []
    for e in results:
        unit = e.get("unit", "mm")
        measured = e.get("measured")
        if measured is None:
            shown = "-"
        elif unit == "mm":
            shown = millimetres(measured)
        else:
            shown = f"{measured:.3g} {unit}"
        sign = ">=" if e["expectation"] == "min_separation_m" else "<="
        verdict = {True: "ok", False: "VIOLATED", None: "not judged"}[e.get("pass")]
        lines.append(f"expect {e['expectation']} {sign} {e['bound']:g} {unit}: measured "
                     f"{shown} ({verdict})")
    return lines
