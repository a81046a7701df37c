"""`formation run` starts up without Python's cyclic collector (its imports and compiled code
make almost no garbage) and flies with it on, the start-up's objects frozen out of its passes;
a run refused before its flight leaves a caller's collector as it found it."""

from __future__ import annotations

import gc
import subprocess
import sys
from pathlib import Path

import pytest

from gcs import cli
from mavwire.scheduling import collector_paused, resume_collector
from tests.helpers.flight import MISSIONS

PROBE = """
import gc, sys
import gcs.station.station as station
seen = []
build, fly = station.Station.__init__, station.Station.fly
def init(self, *args, **kwargs):
    seen.append(("start-up", gc.isenabled()))
    build(self, *args, **kwargs)
def flight(self, meas):
    seen.append(("flight", gc.isenabled(), gc.get_freeze_count()))
    return fly(self, meas)
station.Station.__init__, station.Station.fly = init, flight
from gcs.cli import main
code = main(sys.argv[1:])
print(seen, flush=True)
sys.exit(code)
"""


def test_formation_run_starts_up_without_the_collector_and_flies_with_it(tmp_path: Path
                                                                           ) -> None:
    proc = subprocess.run(
        [sys.executable, "-c", PROBE, "run", str(MISSIONS / "paper_lemniscate.yaml"),
         "--duration", "1", "--no-figures", "--quiet", "--out", str(tmp_path / "run")],
        capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    seen = eval(proc.stdout.strip().splitlines()[-1])
    assert seen[0] == ("start-up", False)
    assert seen[1][:2] == ("flight", True)
    assert seen[1][2] > 100_000  # the imports and the compiled code, frozen


def test_a_refused_run_leaves_the_callers_collector_on(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nduration: -1\n")
    assert gc.isenabled()
    assert cli.main(["run", str(bad), "--out", str(tmp_path / "run")]) == 2
    assert gc.isenabled()


def test_the_collector_resumed_inside_is_on_and_a_callers_choice_kept() -> None:
    assert gc.isenabled()
    with collector_paused():
        assert not gc.isenabled()
        resume_collector()
        assert gc.isenabled()
    assert gc.isenabled()
    gc.disable()
    try:
        with collector_paused():  # off already: the caller's, kept off, resumed or not
            resume_collector()
            assert not gc.isenabled()
        assert not gc.isenabled()
    finally:
        gc.enable()
