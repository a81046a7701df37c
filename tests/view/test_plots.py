"""The paper's figures drawn from a synthetic run folder."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from gcs.record.recorder import RunRecorder
from gcs.record.samples import AgentSample
from gcs.view.plots import PlotError, _outline, plot_run

C31 = np.array([-1.4 * math.sin(math.pi / 4), 1.4 * math.cos(math.pi / 4), 0.0])
C32 = np.array([-1.4 * math.sin(math.pi / 4), -1.4 * math.cos(math.pi / 4), 0.0])


def synthetic_run(out: Path, duration: float = 20.0, dt: float = 0.1) -> Path:
    """Three agents on the paper's lemniscate, followers in the rotated triangle, with
    errors decaying from 0.5 m; agent 2 is lost for a while (NaN rows)."""
    rec = RunRecorder(out, [1, 2, 3], 3, evaluation_window=5.0)
    w = 2 * math.pi / 50.0
    for t in np.arange(0.0, duration + dt / 2, dt):
        m = np.array([3 * math.cos(w * t), 1.5 * math.sin(2 * w * t), 1.5])
        dm = np.array([-3 * w * math.sin(w * t), 3 * w * math.cos(2 * w * t), 0.0])
        psi = math.atan2(dm[1], dm[0])
        rot = np.array([[math.cos(psi), -math.sin(psi), 0], [math.sin(psi), math.cos(psi), 0],
                        [0, 0, 1]])  # fmt: skip
        decay = 0.5 * math.exp(-t / 3)
        e = decay * np.array([1.0, -0.5, 0.3])
        euler_d = np.array([0.05 * math.sin(t), 0.04 * math.cos(t), psi])
        samples = {}
        for agent, ref in ((3, m), (1, m + rot @ C31), (2, m + rot @ C32)):
            if agent == 2 and 8.0 < t < 9.0:
                continue
            samples[agent] = AgentSample(
                position=ref + e, velocity=dm, euler=euler_d + decay * 0.1, euler_d=euler_d,
                reference=ref, error=e, r=np.zeros(3), thrust=0.55,
            )  # fmt: skip
        rec.log(float(t), samples)
    rec.close("finished", {}, [])
    return out


def test_plot_run_writes_the_figures(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    run = synthetic_run(tmp_path / "run")
    paths = plot_run(run)
    names = [p.name for p in paths]
    assert names == [
        "fig4_trajectories.png",
        "fig5_formation.png",
        "errors_agent1.png",
        "errors_agent2.png",
        "errors_agent3.png",
    ]
    for p in paths:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n", p
        assert len(data) > 20_000, (p, len(data))  # drawn, not an empty canvas


def test_outline_is_the_triangle_and_handles_lines() -> None:
    tri = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    poly = _outline(tri)
    assert len(poly) == 4 and np.array_equal(poly[0], poly[-1])
    assert {tuple(p) for p in poly} == {tuple(p) for p in tri}
    grid = np.array([[x, y] for x in range(5) for y in range(5)], dtype=float)
    assert len(_outline(grid)) == 5  # the 4 corners of a 5x5 grid, closed
    line = np.array([[0.0, 0.0], [2.0, 2.0], [1.0, 1.0]])
    np.testing.assert_allclose(sorted(_outline(line).tolist()), [[0, 0], [2, 2]])


def test_not_a_run_folder(tmp_path: Path) -> None:
    with pytest.raises(PlotError, match=str(tmp_path)) as info:
        plot_run(tmp_path)
    assert "\n" not in str(info.value)


def test_missing_matplotlib_is_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    run = synthetic_run(tmp_path / "run", duration=1.0)
    # None in sys.modules makes the import fail, as on an install without the extra.
    for name in list(sys.modules):
        if name == "matplotlib" or name.startswith("matplotlib."):
            monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(PlotError, match=r"install the plot extra") as info:
        plot_run(run)
    assert "\n" not in str(info.value)
