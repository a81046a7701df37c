"""docs/custom_law.md's worked example, flown from the page: its Python block written as the
module ``my_formation`` into a folder put on PYTHONPATH, its YAML block as the mission, and
``formation run`` in lockstep. The record must show the example's law and trajectory flown
(the bounded first command) and the formation converged: under the page's bounds."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.control.doc_example import ROOT, load_module, only_block, write_module


def test_the_pages_mission_flies_its_own_law_and_converges(tmp_path: Path) -> None:
    folder = tmp_path / "lib"
    folder.mkdir()
    write_module(folder)
    text = only_block("yaml")
    mission = tmp_path / "my_formation.yaml"
    mission.write_text(text)
    out = tmp_path / "run"
    path = os.pathsep.join([str(folder), str(ROOT), os.environ.get("PYTHONPATH", "")])
    proc = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "run", str(mission), "--out", str(out), "--quiet",
         "--no-figures"],
        capture_output=True, text=True, timeout=900, cwd=tmp_path,
        env={**os.environ, "MAVLINK20": "1", "PYTHONPATH": path})
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    # finished: the page's expect block held (5 mm for everyone over 20-40 s)
    assert summary["status"] == "finished", summary["status"]
    assert summary["evaluation_span_s"] == [20.0, 40.0]
    for agent in summary["per_agent"].values():
        # 2.75 mm max and 6.9 s to within 5 cm when written; the page says under 5 mm
        assert agent["max_error_mm"] < 5.0
        assert agent["convergence_time_5cm_s"] is not None
        assert agent["convergence_time_5cm_s"] < 9.0
    recorded = yaml.safe_load((out / "mission.yaml").read_text())
    assert recorded["law"] == "my_formation:BoundedSlots"
    assert recorded["trajectory"]["kind"] == "my_formation:WavyCircle"
    # the law that flew is the page's: the leader's first r is m''(0) plus a pull of A_MAX
    # (the paper's law would pull 1.5 m/s^2 up the 1.5 m climb)
    example = load_module(tmp_path)
    params = {k: v for k, v in yaml.safe_load(text)["trajectory"].items() if k != "kind"}
    m0 = example.WavyCircle(**params).sample(0.0)
    with (out / "log.csv").open() as f:
        first = next(csv.DictReader(f))
    leader = yaml.safe_load(text)["leader"]
    r0 = np.array([float(first[f"a{leader}_r{axis}"]) for axis in "xyz"])
    pull = r0 - m0.acceleration
    assert float(np.linalg.norm(pull)) == pytest.approx(example.BoundedSlots.A_MAX, abs=1e-6)
    # along the PD's own pull (k_p = k_d = 1, the default gains): from rest at the start,
    # towards the slot m(0) and its velocity m'(0)
    start = np.array([float(first[f"a{leader}_{axis}"]) for axis in "xyz"])
    pd = m0.velocity - (start - m0.position)
    np.testing.assert_allclose(pull, example.BoundedSlots.A_MAX * pd / np.linalg.norm(pd),
                               atol=1e-6)
