"""The paper's figures drawn from a synthetic run folder: the files, what they mark (the
evaluation window, the expect bounds with their verdicts, the snapshot instants) and that
the marks are on the image."""

from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from gcs.record.expectations import ErrorBound, Expect, ExpectationMonitor
from gcs.record.log_csv import load_log
from gcs.record.recorder import RunRecorder
from gcs.record.samples import AgentSample
from gcs.view.figure import VERDICT_COLOUR, WINDOW_COLOUR
from gcs.view.plots import PlotError, _outline, plot_run
from gcs.view.run_marks import Bound, run_marks, snapshot_times, takeoff_end

C31 = np.array([-1.4 * math.sin(math.pi / 4), 1.4 * math.cos(math.pi / 4), 0.0])
C32 = np.array([-1.4 * math.sin(math.pi / 4), -1.4 * math.cos(math.pi / 4), 0.0])


def synthetic_run(out: Path, duration: float = 20.0, dt: float = 0.1,
                  expect: Expect | None = None) -> Path:
    """Three agents on the paper's lemniscate, followers in the rotated triangle, with
    errors decaying from 0.5 m (|e| = 0.58 m at t = 0, 0.58 exp(-t/3) m after); agent 2 is
    lost for a while (NaN rows). Evaluation window: the last 5 s; ``expect`` judged from
    its from_s (else the window)."""
    rec = RunRecorder(out, [1, 2, 3], 3, evaluation_window=5.0)
    if expect is not None:
        start = expect.from_s if expect.from_s is not None else duration - 5.0
        rec.watch(ExpectationMonitor(expect, [1, 2, 3], 3, [1.5] * 3, start, duration))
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
        "errors_overview.png",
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


def test_the_marks_come_from_the_summary(tmp_path: Path) -> None:
    # |e| = 0.58 exp(-t/3) m: 0.58 * exp(-12/3) = 10.6 mm at 12 s on, 0.74 mm at 20 s
    expect = Expect(from_s=12.0, leader=ErrorBound(max_mm=20.0),
                    formation=ErrorBound(max_mm=5.0, rms_mm=3.0))
    run = synthetic_run(tmp_path / "run", expect=expect)
    marks = run_marks(run, 20.0)
    assert marks.window == pytest.approx((15.0, 20.0))
    assert marks.bounds == [Bound("leader", "max", 20.0, 12.0, True),
                            Bound("formation", "max", 5.0, 12.0, False),
                            Bound("formation", "rms", 3.0, 12.0, False)]
    rms, top = marks.window_errors[3]  # the leader, 15-20 s
    e0 = 1e3 * 0.5 * math.sqrt(1 + 0.25 + 0.09)
    assert top == pytest.approx(e0 * math.exp(-15 / 3), rel=1e-6)
    assert e0 * math.exp(-20 / 3) < rms < e0 * math.exp(-15 / 3)
    assert marks.bounds[0].label() == "leader max 20 mm (held)"


def test_without_a_summary_the_mission_gives_the_window(tmp_path: Path) -> None:
    run = synthetic_run(tmp_path / "run")
    (run / "summary.json").unlink()
    (run / "mission.yaml").write_text(
        (Path(__file__).parents[2] / "missions" / "paper_lemniscate.yaml").read_text())
    marks = run_marks(run, 80.0)
    # the paper's period is 50 s; its expect block unjudged, from the window's start
    assert marks.window == (30.0, 80.0)
    assert [(b.role, b.mm, b.from_s, b.passed) for b in marks.bounds] == [
        ("leader", 1.0, 50.0, None), ("formation", 10.0, 50.0, None)]
    assert run_marks(tmp_path, 1.0).window is None  # neither: no marks


def test_snapshots_are_a_few_round_instants_after_take_off() -> None:
    t = np.arange(0.0, 100.0 + 1e-9, 0.02)
    climb = np.minimum(t / 8.0, 1.0) * 1.5  # on the ground at 0, at 1.5 m from 8 s on
    ref = np.column_stack([np.cos(t), np.sin(t), np.full_like(t, 1.5)])
    pos = ref.copy()
    pos[:, 2] = climb
    log = {"t": t, "agents": np.array([1, 2]), "a1_position": pos, "a1_reference": ref,
           "a2_position": np.full_like(pos, np.nan), "a2_reference": ref}  # 2: lost
    assert takeoff_end(log) == pytest.approx(8.0 * 1.4 / 1.5, abs=0.02)  # 10 cm below
    # one period after take-off: 50 s in steps of 10 s, the end (= the start) left out
    np.testing.assert_allclose(snapshot_times(log, (50.0, 100.0)), [50, 60, 70, 80, 90])
    # a short flight: from take-off (7.47 s) to 30 s, every 5 s
    short = {k: v[: 1501] if v.ndim else v for k, v in log.items() if k != "agents"}
    short["agents"] = log["agents"]
    np.testing.assert_allclose(snapshot_times(short, (0.0, 30.0)), [10, 15, 20, 25])
    np.testing.assert_allclose(snapshot_times(log, None), [20, 40, 60, 80])


def _share(png: Path, colour: str, columns: slice = slice(None)) -> float:
    """The fraction of the image's pixels (in these columns) of this colour (#rrggbb)."""
    rgb = np.asarray(Image.open(png).convert("RGB"), dtype=int)[:, columns]
    want = np.array([int(colour[k:k + 2], 16) for k in (1, 3, 5)])
    return float(np.mean(np.all(np.abs(rgb - want) <= 2, axis=2)))


def _line(png: Path, colour: str) -> float:
    """The longest horizontal line of this colour (#rrggbb), in widths of the image: a
    dashed bound over a quarter of the time axis is > 0.05, text and curves are not."""
    rgb = np.asarray(Image.open(png).convert("RGB"), dtype=int)
    want = np.array([int(colour[k:k + 2], 16) for k in (1, 3, 5)])
    near = np.all(np.abs(rgb - want) <= 12, axis=2)
    return float(near.sum(axis=1).max() / rgb.shape[1])


def test_the_error_figures_shade_the_window_and_draw_the_bounds(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    # over 10-20 s every |e| is 0.58 exp(-t/3) m <= 20.7 mm: under 30 mm, over 2 mm
    expect = Expect(from_s=10.0, leader=ErrorBound(max_mm=30.0),
                    formation=ErrorBound(max_mm=2.0))
    run = synthetic_run(tmp_path / "run", expect=expect)
    plot_run(run)
    overview = run / "errors_overview.png"
    width = Image.open(overview).size[0]
    # the window is the last quarter of the time axis: shaded on the right, not the left
    assert _share(overview, WINDOW_COLOUR, slice(int(0.8 * width), None)) > 0.2
    assert _share(overview, WINDOW_COLOUR, slice(None, int(0.6 * width))) == 0.0
    held, violated = VERDICT_COLOUR[True], VERDICT_COLOUR[False]
    lines = {name: (_line(run / name, held), _line(run / name, violated))
             for name in ("errors_overview.png", "errors_agent1.png", "errors_agent3.png")}
    # both bounds on the overview; a follower's has its role's (violated), the leader's its own
    assert min(lines["errors_overview.png"]) > 0.15, lines
    assert lines["errors_agent1.png"][0] < 0.05 and lines["errors_agent1.png"][1] > 0.1, lines
    assert lines["errors_agent3.png"][1] < 0.05 and lines["errors_agent3.png"][0] > 0.1, lines
    assert load_log(run)["t"][-1] == pytest.approx(20.0)


def test_a_fleet_of_twelve_held_still_on_one_axis_draws_without_a_warning(
        tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    agents = list(range(1, 13))
    rec = RunRecorder(tmp_path / "run", agents, 1, evaluation_window=2.0)
    for t in np.arange(0.0, 5.0 + 1e-9, 0.1):
        samples = {}
        for k, agent in enumerate(agents):
            ref = np.array([math.cos(k), math.sin(k), 1.0]) * (k > 0) + [0, 0, 1.0]
            e = 0.1 * math.exp(-t) * np.array([1.0, 0.0, 0.0])  # e_y, e_z, attitude: 0
            samples[agent] = AgentSample(
                position=ref + e, velocity=np.zeros(3), euler=np.zeros(3),
                euler_d=np.zeros(3), reference=ref, error=e, r=np.zeros(3), thrust=0.5,
            )  # fmt: skip
        rec.log(float(t), samples)
    rec.close("finished", {}, [])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # log axes of exact zeros: left out, not warned of
        paths = plot_run(tmp_path / "run")
    assert len(paths) == 3 + 12
    assert all(p.stat().st_size > 20_000 for p in paths)
