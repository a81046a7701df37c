"""What flushing log.csv after every row costs: `RunRecorder.log` per row, flushed (as the
recorder writes, so that a killed run loses nothing) against buffered, for 3 and 100 agents.

    python -m gcs.bench.record [--rows 5000] [--runs 5]

Prints a table of the median cost per row (us) over ``--runs`` runs of each, and the price of
the flush (one write system call a row): the median of the differences of runs taken in turn,
flushed then buffered, so that the machine's slow drift cancels, with their range. Where the
range spans 0 the machine's noise is larger than the flush: a negative median is that noise.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from gcs.record.recorder import RunRecorder, SampleTable


def _table(agents: list[int], rng: np.random.Generator) -> SampleTable:
    n = len(agents)
    p, v, e, ed, ref, err, r = (rng.normal(size=(n, 3)) for _ in range(7))
    return SampleTable.of(agents, p, v, e, ed, ref, err, r, rng.uniform(0.3, 0.6, n))


def per_row_us(agents: int, rows: int, flush: bool) -> float:
    """One run: us per `RunRecorder.log` call over ``rows`` rows (a temporary folder)."""
    ids = list(range(1, agents + 1))
    rng = np.random.default_rng(0)
    tables = [_table(ids, rng) for _ in range(16)]
    with tempfile.TemporaryDirectory() as tmp:
        rec = RunRecorder(Path(tmp) / "run", ids, 1, 0.0)
        rec.flush_rows = flush
        t0 = time.perf_counter()
        for k in range(rows):
            rec.log(k * 0.02, tables[k % 16])
        elapsed = time.perf_counter() - t0
        rec.close("finished", {}, [])
    return 1e6 * elapsed / rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=5000)
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args(argv)
    print("| agents | row, flushed (us) | row, buffered (us) | flush cost (us/row) "
          "| its range over the pairs (us) |")
    print("| ---: | ---: | ---: | ---: | ---: |")
    for agents in (3, 100):
        pairs = [(per_row_us(agents, args.rows, True), per_row_us(agents, args.rows, False))
                 for _ in range(args.runs)]
        flushed = statistics.median(f for f, _ in pairs)
        buffered = statistics.median(b for _, b in pairs)
        costs = [f - b for f, b in pairs]
        print(f"| {agents} | {flushed:.1f} | {buffered:.1f} | {statistics.median(costs):.1f} "
              f"| {min(costs):.1f} to {max(costs):.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
