"""Shared pytest configuration: the --runslow flag for long flights; one flight with the
live view for the live page's and the animation's tests (one per pytest run, shared by the
workers of `pytest -n`)."""

import contextlib
import fcntl
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

os.environ.setdefault("MAVLINK20", "1")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--runslow", action="store_true", default=False, help="run long flights")


LONGEST = (
    "tests/sitl/test_px4_sitl.py",  # PX4 SIH in real time: 90 s
    "tests/sitl/test_ardupilot.py",  # ArduCopter SITL in real time: 75 s
    "tests/campaign/test_campaign_flight.py",  # campaigns on Dask workers: 110 s
    "tests/vehicle_sim/test_interop.py",  # MAVProxy and MAVSDK against the simulator: 90 s
    "tests/run/test_flight.py",  # the paper mission with its figures: 85 s
    "tests/run/test_missions_fly.py",  # 70 s
    "tests/view/test_plots.py",  # 40 s
)
"""Test files that take the longest (seconds of their tests on two cores), longest first."""


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    # The longest files first (each file runs on one worker), so that the shorter ones fill
    # the other workers beside them instead of one worker finishing alone.
    items.sort(key=lambda item: item.nodeid.split("::")[0] not in LONGEST)
    if config.getoption("--runslow"):
        return
    skip = pytest.mark.skip(reason="long flight: use --runslow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    """An exclusive lock on ``path`` among this machine's processes, held for the block."""
    with path.open("w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


_PATHS = ("run_dir", "screenshot")
"""The keys of what fly_watched saw that are paths (the rest is JSON as the page gave it)."""


@pytest.fixture(scope="session")
def live_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The paper's mission in lockstep with --live, watched (tests/helpers/live_run.py).

    Under `pytest -n` each worker collects and runs on its own: the first worker to need the
    flight flies it in the folder the workers share, the others wait for it and read what it
    saw, so two flights never compete for the cores and the tests see one flight as without
    -n."""
    from tests.helpers.live_run import fly_watched

    if "PYTEST_XDIST_WORKER" not in os.environ:
        return fly_watched(tmp_path_factory.mktemp("live"))
    shared = tmp_path_factory.getbasetemp().parent  # pytest-N, above every popen-gwK
    record = shared / "live_run.json"
    with _locked(shared / "live_run.lock"):
        if not record.exists():
            (shared / "live").mkdir()
            seen = fly_watched(shared / "live")
            record.write_text(json.dumps(
                {k: str(v) if k in _PATHS else v for k, v in seen.items()}))
    seen = json.loads(record.read_text())
    return {k: Path(v) if k in _PATHS else v for k, v in seen.items()}
