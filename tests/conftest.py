"""Shared pytest configuration: the --runslow flag for long flights."""

import os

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
