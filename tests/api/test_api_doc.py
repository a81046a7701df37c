"""docs/python-api.md's examples run: every ```python block, in order, in one namespace and
an empty folder; the blocks marked ``<!-- example: realtime -->`` alone, as real-time
flights; the ``plugin`` block is a test file, run by tests/api/test_pytest_plugin.py."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.api.doc_blocks import PAGE, examples


def _run(code: str, namespace: dict[str, object], k: int) -> None:
    exec(compile(code, f"{PAGE.name} example {k}", "exec"), namespace)


def test_the_page_has_its_examples() -> None:
    assert len(examples()) == 5
    assert len(examples("realtime")) == 2
    assert len(examples("plugin")) == 1


def test_the_lockstep_examples_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {}
    for k, code in enumerate(examples(), 1):
        _run(code, namespace, k)
    assert (tmp_path / "runs" / "short" / "log.csv").is_file()
    assert (tmp_path / "short.yaml").is_file()


@pytest.mark.serial  # real-time flights: alone on quiet cores
@pytest.mark.parametrize("k", [0, 1])
def test_the_realtime_examples_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                   k: int) -> None:
    monkeypatch.chdir(tmp_path)
    _run(examples("realtime")[k], {}, k)
