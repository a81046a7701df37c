"""The shipped missions and campaigns: `formation examples` lists and copies them, a copy
flies from an empty folder, and a built package carries them as gcs/examples data that the
command and the benchmarks find with no checkout around."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from gcs.campaign.spec import load_campaign
from gcs.examples import copy_examples, examples_root, list_examples
from gcs.run.command import formation_command
from tests.helpers.cli import _one_line_error
from tests.helpers.flight import MISSIONS, ROOT

CAMPAIGNS = ROOT / "campaigns"
ENV = {k: v for k, v in os.environ.items() if k != "FORMATION_MISSIONS"}
"""No missions folder named; this checkout's code first (the commands run in other folders)."""
ENV["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [ENV.get("PYTHONPATH")])])


def _formation(*args: str, cwd: Path, env: dict[str, str] | None = None,
               timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(formation_command(*args), capture_output=True, text=True,
                          cwd=cwd, env={**(env or ENV), "MAVLINK20": "1"}, timeout=timeout)


def _names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.glob("*.yaml"))


def test_from_a_checkout_the_examples_are_its_folders() -> None:
    assert examples_root() == ROOT
    shipped = list_examples()
    assert [e.name for e in shipped if e.kind == "missions"] == _names(MISSIONS)
    assert [e.name for e in shipped if e.kind == "campaigns"] == _names(CAMPAIGNS)
    paper = next(e for e in shipped if e.name == "paper_lemniscate.yaml")
    assert paper.description.startswith("Section 5 of the paper: leader R3 tracks m(t)")


def test_formation_examples_lists_them(tmp_path: Path) -> None:
    proc = _formation("examples", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] == f"missions ({MISSIONS}):"
    assert any(line.split()[0] == "paper_lemniscate.yaml" for line in lines[1:])
    assert f"campaigns ({CAMPAIGNS}):" in lines
    assert len(lines) == len(_names(MISSIONS)) + len(_names(CAMPAIGNS)) + 3


def test_a_copy_flies_from_an_empty_folder(tmp_path: Path) -> None:
    proc = _formation("examples", "--copy", ".", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "fly one: formation run missions/paper_lemniscate.yaml" in proc.stdout
    assert _names(tmp_path / "missions") == _names(MISSIONS)
    assert _names(tmp_path / "campaigns") == _names(CAMPAIGNS)
    for name in _names(MISSIONS):
        assert (tmp_path / "missions" / name).read_bytes() == (MISSIONS / name).read_bytes()
    # a campaign of the copy finds its mission beside it, as in the project
    _, mission = load_campaign(tmp_path / "campaigns" / "bench_paper.yaml")
    assert mission == (tmp_path / "missions" / "paper_lemniscate.yaml").resolve()
    proc = _formation("run", "missions/paper_lemniscate.yaml", "--duration", "2", "--quiet",
                      "--no-figures", "--out", "paper", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "paper" / "log.csv").is_file()


def test_a_copy_keeps_what_is_there(tmp_path: Path) -> None:
    copy_examples(tmp_path)
    assert len(copy_examples(tmp_path)) == len(_names(MISSIONS)) + len(_names(CAMPAIGNS))
    mine = tmp_path / "missions" / "chain.yaml"
    mine.write_text("name: mine\n")
    proc = _formation("examples", "--copy", str(tmp_path), cwd=tmp_path)
    _one_line_error(proc, str(mine), "not overwritten")
    assert mine.read_text() == "name: mine\n"


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The packages as the build puts them in a wheel (setup.py's build_py), in a folder
    with no checkout above it."""
    where = tmp_path_factory.mktemp("built")
    proc = subprocess.run(
        [sys.executable, "setup.py", "-q", "egg_info", "--egg-base", str(where), "build_py",
         "--build-lib", str(where / "lib")],
        capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return where / "lib"


def test_the_built_package_carries_the_examples(built: Path) -> None:
    for kind, folder in (("missions", MISSIONS), ("campaigns", CAMPAIGNS)):
        shipped = built / "gcs" / "examples" / kind
        assert _names(shipped) == _names(folder)
        for name in _names(folder):
            assert (shipped / name).read_bytes() == (folder / name).read_bytes()


def test_installed_the_command_and_the_benchmarks_find_them(built: Path,
                                                             tmp_path: Path) -> None:
    env = {**ENV, "PYTHONPATH": str(built)}
    shipped = built / "gcs" / "examples"
    probe = ("import gcs; from gcs.bench.paths import campaign_file, mission_file; "
             "print(gcs.__file__); print(mission_file('paper_lemniscate.yaml')); "
             "print(campaign_file('bench_paper.yaml'))")
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          cwd=tmp_path, env=env, timeout=60)
    assert proc.returncode == 0, proc.stderr
    where, mission, campaign = proc.stdout.split()
    assert Path(where) == built / "gcs" / "__init__.py"  # the build, not the checkout
    assert Path(mission) == shipped / "missions" / "paper_lemniscate.yaml"
    assert Path(campaign) == shipped / "campaigns" / "bench_paper.yaml"
    proc = _formation("examples", "--copy", "here", cwd=tmp_path, env=env)
    assert proc.returncode == 0, proc.stderr
    assert _names(tmp_path / "here" / "missions") == _names(MISSIONS)
    proc = _formation("examples", cwd=tmp_path, env=env)
    assert proc.stdout.splitlines()[0] == f"missions ({shipped / 'missions'}):"
