"""A SampleTable logs exactly what the same samples one by one log: log.csv and summary."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gcs.record.recorder import RunRecorder
from gcs.record.samples import AGENT_COLUMNS, AgentSample, SampleTable


def _tables(rng: np.random.Generator, agents: list[int], ticks: int) -> list[SampleTable]:
    """Random instants whose errors shrink through 5 cm and 1 cm (convergence times) and
    whose yaws differ by whole turns (wrapped attitude errors); rows in a shuffled order."""
    out = []
    order = [int(a) for a in rng.permutation(agents)]
    for k in range(ticks):
        n = len(order)
        cols = [rng.normal(0.0, 3.0, (n, 3)) for _ in range(7)]
        cols[5] = rng.normal(0.0, 0.2, (n, 3)) * np.exp(-0.3 * k)  # error
        cols[3][:, 2] = cols[2][:, 2] + 2 * np.pi * rng.integers(-3, 4, n)  # yaw_d
        thrust = rng.uniform(0.0, 1.0, n)
        thrust[0] = 1e-7  # formats as an exponent
        out.append(SampleTable.of(order, *cols, thrust))
    return out


def test_sample_table_logs_as_its_samples(tmp_path: Path) -> None:
    agents = [1, 2, 3, 4, 5]
    tables = _tables(np.random.default_rng(7), agents, 40)
    fast = RunRecorder(tmp_path / "table", agents, 3, evaluation_window=0.4)
    slow = RunRecorder(tmp_path / "dict", agents, 3, evaluation_window=0.4)
    for k, table in enumerate(tables):
        t = 0.02 * k
        fast.log(t, table)
        slow.log(t, {a: AgentSample(**vars(table[a])) for a in table})
    summaries = [rec.close("finished", {}, []) for rec in (fast, slow)]
    fast_csv = (tmp_path / "table" / "log.csv").read_text()
    assert fast_csv == (tmp_path / "dict" / "log.csv").read_text()
    assert "e-07" in fast_csv
    for s in summaries:
        s.pop("started_unix", None)
        s.pop("wall_time_s", None)
        s.pop("flight_wall_s", None)
    per_agent = [s.pop("per_agent") for s in summaries]
    assert json.dumps(summaries[0], sort_keys=True) == json.dumps(summaries[1], sort_keys=True)
    assert per_agent[0]["1"]["convergence_time_1cm_s"] is not None
    for a in map(str, agents):
        for key, value in per_agent[1][a].items():
            if isinstance(value, float):  # norms by rows: equal to the last bit or so
                assert per_agent[0][a][key] == pytest.approx(value, rel=1e-14, abs=1e-14)
            else:
                assert per_agent[0][a][key] == value


def test_sample_table_reads_as_agent_samples_and_checks_its_shape() -> None:
    table = _tables(np.random.default_rng(1), [4, 9], 1)[0]
    sample = table[9]
    k = table.agents.index(9)
    assert sample.row() == table.table[k].tolist()
    assert set(table) == {4, 9} and len(table) == 2
    with pytest.raises(ValueError, match=f"shape \\(2, {len(AGENT_COLUMNS)}\\)"):
        SampleTable([1, 2], np.zeros((2, 3)))


def test_a_table_without_every_agent_leaves_their_cells_empty(tmp_path: Path) -> None:
    table = _tables(np.random.default_rng(2), [1, 2], 1)[0]
    rec = RunRecorder(tmp_path / "run", [1, 2, 3], 1, evaluation_window=1.0)
    rec.log(0.0, table)
    rec.close("finished", {}, [])
    row = (tmp_path / "run" / "log.csv").read_text().splitlines()[1].split(",")
    n = len(AGENT_COLUMNS)
    assert row[1 + 2 * n: 1 + 3 * n] == [""] * n
    assert all(cell != "" for cell in row[1: 1 + 2 * n])
