"""Shared pytest configuration: the --runslow flag for long flights; one flight with the
live view for the live page's and the animation's tests."""

import os
from typing import Any

import pytest

os.environ.setdefault("MAVLINK20", "1")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--runslow", action="store_true", default=False, help="run long flights")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if config.getoption("--runslow"):
        return
    skip = pytest.mark.skip(reason="long flight: use --runslow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def live_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The paper's mission in lockstep with --live, watched (tests/helpers/live_run.py)."""
    from tests.helpers.live_run import fly_watched

    return fly_watched(tmp_path_factory.mktemp("live"))
