"""A campaign's run forked from the warmed fork server (gcs.run.warm) against the same run
as a new ``formation run`` process: the same record byte for byte, its simulator forked too,
and a run past its timeout stopped with every process it started."""

from __future__ import annotations

import contextlib
import multiprocessing.forkserver
import threading
import time
from pathlib import Path

import pytest
import yaml

from gcs.campaign.task import fly_run
from tests.helpers.flight import MISSIONS

pytestmark = pytest.mark.skipif(not hasattr(multiprocessing.forkserver, "ensure_running"),
                                reason="no fork server on this system")


def _job(run_dir: Path, fresh: bool, duration: float | None, timeout_s: float = 300) -> dict:
    mission = yaml.safe_load((MISSIONS / "paper_lemniscate.yaml").read_text())
    return {"run_dir": str(run_dir), "mission": mission, "duration": duration,
            "timeout_s": timeout_s, "keep": "all", "collect": {}, "fresh": fresh}


def _descendants(pid: int) -> set[int]:
    """Every living process below ``pid`` (Linux /proc)."""
    found: set[int] = set()
    todo = [pid]
    while todo:
        parent = todo.pop()
        try:
            text = Path(f"/proc/{parent}/task/{parent}/children").read_text()
        except FileNotFoundError:
            continue
        kids = {int(k) for k in text.split()}
        found |= kids
        todo += kids
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


def test_a_forked_run_leaves_the_record_a_new_process_leaves(tmp_path: Path) -> None:
    fresh = fly_run(_job(tmp_path / "fresh", True, 12.0))
    forked = fly_run(_job(tmp_path / "forked", False, 12.0))
    assert fresh["status"] == forked["status"] == "finished", (fresh, forked)
    assert forked["exit_code"] == 0
    log = (tmp_path / "forked" / "log.csv").read_bytes()
    assert log == (tmp_path / "fresh" / "log.csv").read_bytes()
    assert log.count(b"\n") > 500  # 12 s of rows, not a header alone
    assert forked["formation_max_mm"] == fresh["formation_max_mm"]


def test_a_forked_run_past_its_timeout_is_stopped_with_its_simulator(tmp_path: Path) -> None:
    fly_run(_job(tmp_path / "warm", False, 1.0))  # the fork server up and warm
    server = multiprocessing.forkserver._forkserver._forkserver_pid  # type: ignore[attr-defined]
    assert server is not None
    seen: dict[int, bytes] = {}  # pid: command line
    row: dict = {}

    def fly() -> None:
        # 1000 mission s: longer than the timeout however fast lockstep flies
        row.update(fly_run(_job(tmp_path / "slow", False, 1000.0, timeout_s=4.0)))

    flight = threading.Thread(target=fly)
    flight.start()
    deadline = time.monotonic() + 3.5
    while time.monotonic() < deadline:  # the run, and the simulator it forked
        for pid in _descendants(server) - set(seen):
            with contextlib.suppress(FileNotFoundError):  # gone meanwhile
                seen[pid] = Path(f"/proc/{pid}/cmdline").read_bytes()
        time.sleep(0.1)
    flight.join(60)
    assert row["status"] == "timeout", row
    assert "stopped after 4 s" in row["reason"]
    assert len(seen) >= 2, seen  # the run's process and its simulator's
    # forked: no new interpreter's ``python -m vehicle_sim`` among them
    assert not [c for c in seen.values() if b"-m\x00vehicle_sim\x00" in c], seen
    assert not [pid for pid in seen if _alive(pid)]
    summary = yaml.safe_load((tmp_path / "slow" / "summary.json").read_text())
    assert summary["status"] == "interrupted"  # SIGTERM: the record closed, as a fresh run's
