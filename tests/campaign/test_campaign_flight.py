"""Campaigns flown: a gain sweep of the paper's mission on a LocalCluster of 2 workers,
interrupted and started again; the same campaign on a scheduler and a worker started
separately on loopback (identical rows: lockstep is deterministic); a run that outlives its
timeout; the wind Monte Carlo cut to a few short runs, its report's percentiles against the
table's. The 200-run sweep of campaigns/paper_gains.yaml is behind --runslow."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from gcs import cli
from gcs.campaign.expand import expand
from gcs.campaign.spec import load_campaign
from tests.helpers.flight import ROOT, formation

SHORT = ROOT / "campaigns" / "paper_gains_short.yaml"
WIND = ROOT / "campaigns" / "monte_carlo_wind.yaml"
DURATION = "14"
TIMING = ["wall_s", "flight_wall_s", "worker_host", "r1_link_rx"]
"""Columns that differ between identical flights: wall clock, host, and a frame count (the
station's heartbeat runs on the wall clock, so a slower run may see one more frame)."""


def _campaign_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "gcs.cli", "campaign", *args]


def _env() -> dict[str, str]:
    return {**os.environ, "MAVLINK20": "1", "MPLBACKEND": "Agg"}


def _journal(out: Path) -> list[dict]:
    path = out / "journal.jsonl"
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _check_verdict(mission: dict, tmp: Path, capsys: pytest.CaptureFixture[str]) -> bool:
    """formation check on this mission: exit 0 (stable, valid) or 2 (refused)."""
    file = tmp / "point.yaml"
    file.write_text(yaml.safe_dump(mission))
    capsys.readouterr()
    code = cli.main(["check", str(file)])
    capsys.readouterr()
    assert code in (0, 2)
    return code == 0


@pytest.fixture(scope="module")
def local_run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Path, dict]]:
    """The short sweep on a LocalCluster of 2 workers, stopped with SIGINT once a few runs
    are recorded and started again on the same folder."""
    out = tmp_path_factory.mktemp("campaign") / "local"
    cmd = _campaign_cmd(str(SHORT), "--out", str(out), "--workers", "2", "--duration", DURATION)
    first = subprocess.Popen(cmd, cwd=ROOT, env=_env(), stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    try:
        while len(_journal(out)) < 4 + 2 and first.poll() is None:  # 4 refused at once
            assert time.monotonic() < deadline, "no run recorded in 240 s"
            time.sleep(0.2)
        first.send_signal(signal.SIGINT)
        _, err1 = first.communicate(timeout=60)
    finally:
        if first.poll() is None:
            first.kill()
            first.communicate()
    recorded_first = len(_journal(out))
    second = subprocess.run(cmd, cwd=ROOT, env=_env(), capture_output=True, text=True,
                            timeout=600)
    yield out, {"first_code": first.returncode, "first_err": err1,
                "recorded_first": recorded_first, "second": second}


def test_sweep_table_and_resume(local_run: tuple[Path, dict]) -> None:
    out, info = local_run
    assert info["first_code"] == 130, info["first_err"]
    second = info["second"]
    assert second.returncode == 0, second.stderr
    assert f"{info['recorded_first']} runs already recorded, skipped" in second.stderr
    journal = _journal(out)
    assert len(journal) == 12  # every run recorded once: none flown twice
    assert len({r["key"] for r in journal}) == 12
    table = pd.read_parquet(out / "results.parquet")
    assert table.equals(table.sort_values("run"))
    csv = pd.read_csv(out / "results.csv")
    assert list(csv.columns) == list(table.columns) and len(csv) == 12
    assert list(table.columns[:8]) == ["run", "key", "gains.position.kp", "gains.position.kd",
                                       "vehicles[0].start.x", "vehicles[0].start.y",
                                       "vehicles[1].start.x", "vehicles[1].start.y"]
    refused = table[table["gains.position.kp"] == 0.0]
    assert (refused["status"] == "refused").all() and len(refused) == 4
    assert refused["reason"].str.contains("gains.position.kp").all()
    flown = table[table["gains.position.kp"] > 0]
    assert flown["status"].isin(["finished", "out_of_tolerance"]).all(), flown["reason"]
    # the table says which gains miss the mission's expectations, and why
    missed = flown[flown["status"] == "out_of_tolerance"]
    held = flown[flown["status"] == "finished"]
    assert len(missed) and len(held)
    assert (missed["expect_pass"] == False).all()  # noqa: E712 (a column of booleans)
    assert (held["expect_pass"] == True).all()  # noqa: E712
    assert missed["reason"].str.contains(r" > | < ").all()
    for _, row in flown.iterrows():  # each run's record folder, with its summary
        summary = json.loads((out / "runs" / f"run{row['run']:05d}" / "summary.json").read_text())
        assert summary["status"] == row["status"]
        assert summary["duration_s"] == float(DURATION)
        followers = [a for a in summary["per_agent"].values() if a["role"] == "follower"]
        assert row["formation_max_mm"] == pytest.approx(max(a["max_error_mm"] for a in followers))
        assert row["r1_climb_5cm_s"] == summary["per_agent"]["1"]["convergence_time_5cm_s"]
        assert row["r1_link_rx"] == summary["link_stats"]["1"]["rx"] > 0
    # the two runs of a grid point fly different starts
    assert flown.groupby(["gains.position.kp", "gains.position.kd"])["vehicles[0].start.x"] \
        .nunique().eq(2).all()


def test_heat_map_agrees_with_formation_check(local_run: tuple[Path, dict], tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    out, _ = local_run
    cells = pd.read_csv(out / "report" / "heatmap.csv")
    assert len(cells) == 6
    plans = expand(*load_campaign(SHORT), str(SHORT))
    for _, cell in cells.iterrows():
        plan = next(p for p in plans if (p.values["gains.position.kp"],
                                          p.values["gains.position.kd"]) == (cell.x, cell.y))
        verdict = _check_verdict(plan.mission, tmp_path, capsys)
        assert bool(cell["stable"]) is verdict, (cell.x, cell.y)
        assert (cell["margin"] < 0) is verdict
        assert cell["flown"] == (2 if verdict else 0)
    for name in ("heatmap.png", "error_distribution.png", "error_vs_gains_position_kp.png",
                 "report.md"):
        assert (out / "report" / name).stat().st_size > 0
    report = (out / "report" / "report.md").read_text()
    assert "| expect_formation_max_mm |" in report and "p99" in report
    # the report is redrawn from the table alone
    (out / "report" / "heatmap.png").unlink()
    proc = formation("campaign", "report", str(out))
    assert proc.returncode == 0, proc.stderr
    assert (out / "report" / "heatmap.png").is_file()


@pytest.fixture
def scheduler(tmp_path: Path) -> Iterator[str]:
    """`dask scheduler` and one `dask worker` (2 threads), separate processes on loopback."""
    file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1",
                               "--port", "0", "--no-dashboard", "--scheduler-file", str(file)],
                              cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not file.is_file() or not file.read_text().strip():
            assert time.monotonic() < deadline and procs[0].poll() is None, "no scheduler"
            time.sleep(0.2)
        address = json.loads(file.read_text())["address"]
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "dask", "worker", address, "--nthreads", "2",
             "--no-dashboard", "--name", "loopback-worker"],
            cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        yield address
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in procs:
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


# Behind --runslow for CI's time: a separate `dask scheduler` and `dask worker` cost 15-60 s
# to start on the 2-core machine; the local cluster's own rows are checked in CI.
@pytest.mark.slow
def test_scheduler_gives_identical_rows(local_run: tuple[Path, dict], scheduler: str,
                                        tmp_path: Path) -> None:
    local, _ = local_run
    out = tmp_path / "remote"
    proc = subprocess.run(_campaign_cmd(str(SHORT), "--out", str(out), "--scheduler", scheduler,
                                        "--duration", DURATION, "--keep", "summary",
                                        "--no-report"),
                          cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    a = pd.read_parquet(local / "results.parquet").drop(columns=TIMING)
    b = pd.read_parquet(out / "results.parquet").drop(columns=TIMING)
    pd.testing.assert_frame_equal(a, b)
    assert (pd.read_parquet(out / "results.parquet")["worker_host"].dropna() != "").all()
    # --keep summary: the summary stays, the logs go
    kept = {p.name for p in (out / "runs" / "run00002").iterdir()}
    assert "summary.json" in kept and "log.csv" not in kept and "telemetry.tlog" not in kept


def test_a_run_past_its_timeout_is_recorded_and_the_campaign_goes_on(tmp_path: Path) -> None:
    campaign = tmp_path / "slow.yaml"
    campaign.write_text(yaml.safe_dump({
        "name": "slow", "mission": str(ROOT / "missions" / "paper_lemniscate.yaml"),
        "grid": {"gains.position.kp": [0.0, 1.0]}}))
    out = tmp_path / "out"
    # 1000 mission s: longer than the timeout however fast lockstep flies
    proc = subprocess.run(_campaign_cmd(str(campaign), "--out", str(out), "--workers", "1",
                                        "--timeout", "3", "--duration", "1000", "--no-report"),
                          cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stderr  # a run failed: said in the exit code
    assert "Warning" not in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    table = pd.read_parquet(out / "results.parquet")
    assert table["status"].tolist() == ["refused", "timeout"]
    assert "stopped after 3 s" in table["reason"].iloc[1]
    # the run's own process tree is gone: no simulator of it left on the machine, neither by
    # its command line (a new process) nor by the record files it holds open (a forked one:
    # its command line is its worker's fork server's)
    ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
    assert str(out / "runs" / "run00001") not in ps
    assert not _holding(out / "runs" / "run00001")


def _holding(folder: Path) -> list[str]:
    """The processes with a file under ``folder`` open (Linux /proc; those of this user)."""
    holders = []
    for fd in Path("/proc").glob("[0-9]*/fd/*"):
        with contextlib.suppress(OSError):
            if os.readlink(fd).startswith(str(folder)):
                holders.append(fd.parts[2])
    return holders


def _cut(campaign: Path, runs: int, tmp: Path) -> Path:
    """The campaign file with only its first ``runs`` runs (the same seed: the same draws)."""
    data = yaml.safe_load(campaign.read_text())
    data["runs"] = runs
    data["mission"] = str((campaign.parent / data["mission"]).resolve())
    path = tmp / f"{campaign.stem}_{runs}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _report_percentiles(report: str) -> dict[str, list[float]]:
    """report.md's percentile table: column -> [p50, p95, p99]."""
    lines = report.splitlines()
    head = lines.index("| figure | p50 | p95 | p99 |")
    rows = {}
    for line in lines[head + 2:]:
        if not line.startswith("| "):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0]] = [float(c) for c in cells[1:]]
    return rows


def test_wind_monte_carlo_percentiles_seeds_and_reproducibility(tmp_path: Path) -> None:
    """campaigns/monte_carlo_wind.yaml cut to 3 runs of 15 s: every run flown with its own
    turbulence and sensor seed (distinct errors), the report's p50/p95/p99 those of the
    table's rows, and run 0 flown again alone (same seed, same draws) gives the same row."""
    out = tmp_path / "mc"
    proc = subprocess.run(_campaign_cmd(str(_cut(WIND, 3, tmp_path)), "--out", str(out),
                                        "--workers", "2", "--duration", "15", "--keep", "summary"),
                          cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    table = pd.read_parquet(out / "results.parquet")
    assert table["status"].tolist() == ["finished"] * 3, table["reason"].tolist()
    assert table["environment.seed"].nunique() == 3
    assert table[["environment.wind[0]", "environment.wind[1]"]].abs().le(2.0).all().all()
    columns = ["formation_max_mm", "formation_rms_mm", "leader_max_mm", "leader_rms_mm"]
    for column in columns:  # distinct draws, distinct flights
        assert table[column].nunique() == 3, table[column].tolist()
        assert (table[column] > 0).all()
    for _, row in table.iterrows():  # each run flew the integral term in its own world
        run_dir = out / "runs" / f"run{row['run']:05d}"
        mission = yaml.safe_load((run_dir / "mission.yaml").read_text())
        assert mission["environment"]["seed"] == row["environment.seed"]
        assert mission["gains"]["position"]["ki"] == [0.3, 0.3, 0.3]
        summary = json.loads((run_dir / "summary.json").read_text())
        assert row["min_separation_m"] == summary["min_separation"]["m"] > 0
    report = (out / "report" / "report.md").read_text()
    reported = _report_percentiles(report)
    for column in columns:
        expected = np.percentile(table[column].to_numpy(dtype=float), [50, 95, 99])
        assert reported[column] == pytest.approx(expected, abs=5.1e-4), column
    closest = table["min_separation_m"].to_numpy(dtype=float)
    p1, p5, p50 = np.percentile(closest, [1, 5, 50])
    assert (f"p1 {p1:.3f} m, p5 {p5:.3f} m, p50 {p50:.3f} m; the closest {closest.min():.3f} m "
            f"(run {int(table['run'][closest.argmin()])})") in report
    assert (out / "report" / "error_distribution.png").stat().st_size > 0
    # the same seed again: run 0 alone, on one worker, into a fresh folder
    again = tmp_path / "again"
    proc = subprocess.run(_campaign_cmd(str(_cut(WIND, 1, tmp_path)), "--out", str(again),
                                        "--workers", "1", "--duration", "15", "--no-report"),
                          cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    timing = ["wall_s", "flight_wall_s", "worker_host"]
    first = table.drop(columns=timing).iloc[:1]
    second = pd.read_parquet(again / "results.parquet").drop(columns=timing)
    pd.testing.assert_frame_equal(first, second)


@pytest.mark.slow
def test_200_run_paper_sweep(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """campaigns/paper_gains.yaml in full: 200 runs (128 flown 100 s paper flights) on a
    LocalCluster of 2 workers; every grid point's verdict is formation check's."""
    path = ROOT / "campaigns" / "paper_gains.yaml"
    out = tmp_path / "sweep"
    proc = subprocess.run(_campaign_cmd(str(path), "--out", str(out), "--workers", "2",
                                        "--keep", "summary"),
                          cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=4 * 3600)
    assert proc.returncode == 0, proc.stderr
    table = pd.read_parquet(out / "results.parquet")
    assert len(table) == 200
    cells = pd.read_csv(out / "report" / "heatmap.csv")
    plans = expand(*load_campaign(path), str(path))
    for _, cell in cells.iterrows():
        plan = next(p for p in plans if (p.values["gains.position.kp"],
                                          p.values["gains.position.kd"]) == (cell.x, cell.y))
        assert bool(cell["stable"]) is _check_verdict(plan.mission, tmp_path, capsys)
    paper = table[(table["gains.position.kp"] == 1.0) & (table["gains.position.kd"] == 1.0)]
    assert len(paper) == 8 and paper["status"].isin(["finished", "out_of_tolerance"]).all()
