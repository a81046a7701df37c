"""PX4's own position controller on the mission's m(t) (`python -m gcs.bench.px4_position`):
bad input in one line. Its flight is in test_px4_sitl.py, beside the other PX4 flight, so
that the two never run at once."""

from __future__ import annotations

from pathlib import Path

from tests.helpers.flight import MISSIONS, python_module


def test_a_folder_without_px4_is_one_line(tmp_path: Path) -> None:
    proc = python_module("gcs.bench.px4_position", str(MISSIONS / "px4_sitl.yaml"),
                         "--px4", str(tmp_path), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2
    lines = [x for x in proc.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith("formation: --px4: ") and "bin/px4 and etc/" in lines[0]
