"""The conventions every `formation` command shares: --version, a description, help on every
positional and the exit codes in every --help, -q / -v, one name per idea (the old spellings
still accepted), and a missing optional extra as one line naming it."""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from gcs.bench.chain import _places
from gcs.cli import build_parser
from gcs.view.cli import animation_path
from tests.helpers.cli import _one_line_error
from tests.helpers.flight import MISSIONS, ROOT, formation

COMMANDS = ["run", "gcs", "check", "plot", "view", "animate", "schema", "relay", "bench",
            "budget"]


def test_version_names_the_package_and_the_commit() -> None:
    proc = formation("--version")
    assert proc.returncode == 0, proc.stderr
    commit = r" \([0-9a-f]{7,}\)" if (ROOT / ".git").exists() else ""  # a checkout names it
    assert re.fullmatch(rf"formation \d+\.\d+\.\d+\S*{commit}\n", proc.stdout), proc.stdout


def test_the_top_level_help_is_whole_sentences_and_lists_the_exit_codes() -> None:
    proc = formation("--help")
    assert proc.returncode == 0
    text = " ".join(proc.stdout.split())
    assert "Formation flight of quad-rotors over MAVLink: fly a mission against simulated or " \
           "external vehicles, check one, and look at its record." in text
    assert "exit codes: 0 done as asked; 1 ran and failed" in text


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_a_description_positional_help_and_the_exit_codes(
        command: str) -> None:
    commands = next(a for a in build_parser()._actions
                    if isinstance(a, argparse._SubParsersAction))
    sub = commands.choices[command]
    assert sub.description, command
    assert "exit codes:" in (sub.epilog or ""), command
    options = {o for a in sub._actions for o in a.option_strings}
    assert {"-q", "--quiet", "-v", "--verbose"} <= options, command
    for action in sub._actions:
        if not action.option_strings:
            assert action.help, (command, action.dest)


def test_campaign_and_sim_have_their_own_names_and_codes() -> None:
    sim = formation("sim", "--help")
    assert sim.returncode == 0 and sim.stdout.startswith("usage: formation sim"), sim.stdout
    assert "exit codes:" in sim.stdout and "-q, --quiet" in sim.stdout
    campaign = formation("campaign", "--help")
    assert campaign.returncode == 0 and campaign.stdout.startswith("usage: formation campaign")
    assert "exit codes:" in campaign.stdout and "--no-figures" in campaign.stdout
    assert "--no-report" not in campaign.stdout  # the old name still works, unlisted


def test_gcs_offers_no_simulator_programs() -> None:
    text = formation("gcs", "--help").stdout
    assert "--px4" not in text and "--ardupilot" not in text
    assert "--px4" in formation("run", "--help").stdout


def test_old_spellings_are_accepted_as_aliases() -> None:
    parser = build_parser()
    run = parser.parse_args(["run", "m.yaml", "--live-port", "8123"])
    assert run.port == 8123 and "--live-port" not in formation("run", "--help").stdout
    assert parser.parse_args(["budget", "m.yaml", "--no-figure"]).no_figures
    animate = parser.parse_args(["animate", "runs/x", "--speed", "10"])
    assert (animate.old_speed, animate.playback) == (10.0, None)
    from gcs.campaign.cli import build_parser as campaign_parser

    assert campaign_parser().parse_args(["c.yaml", "--no-report"]).no_figures


def test_animate_out_is_a_folder_and_a_video_name_is_the_file() -> None:
    run = Path("runs/paper")
    assert animation_path(run, None, gif=False) == run / "flight.mp4"
    assert animation_path(run, "videos", gif=True) == Path("videos/flight.gif")
    assert animation_path(run, "videos/paper.MP4", gif=False) == Path("videos/paper.MP4")


def test_bench_out_is_a_folder_and_keep_says_what_of_the_runs_stays() -> None:
    parser = build_parser()
    assert _places(parser.parse_args(["bench", "--out", "b"])) == (Path("b/bench.json"), None)
    assert _places(parser.parse_args(["bench", "--out", "b", "--keep", "all"])) == (
        Path("b/bench.json"), Path("b/runs"))
    # the old spellings: --json FILE and --keep DIR
    assert _places(parser.parse_args(["bench", "--json", "x.json", "--keep", "kept"])) == (
        Path("x.json"), Path("kept"))


def _without(modules: list[str], *argv: str) -> subprocess.CompletedProcess[str]:
    """`formation ARGV` in an interpreter where ``modules`` cannot be imported (as when the
    extra that installs them is not installed)."""
    code = ("import sys\n"
            f"for name in {modules!r}: sys.modules[name] = None\n"
            "from gcs.cli import main\n"
            f"sys.exit(main({list(argv)!r}))\n")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)


def test_a_missing_extra_is_one_line_naming_it(tmp_path: Path) -> None:
    campaign = tmp_path / "c.yaml"
    campaign.write_text(yaml.safe_dump({"name": "c", "mission": str(MISSIONS / "chain.yaml"),
                                        "grid": {"duration": [1.0]}}))
    _one_line_error(_without(["pandas", "pyarrow", "dask", "distributed"], "campaign",
                             str(campaign), "--out", str(tmp_path / "o")),
                    "formation: campaign needs the campaign extra: "
                    "pip install 'formation-sitl[campaign]'")
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "log.csv").write_text("t\n")
    _one_line_error(_without(["matplotlib"], "plot", str(run_dir)),
                    "formation: plot needs the plot extra: pip install 'formation-sitl[plot]'")
    _one_line_error(_without(["matplotlib"], "budget", str(MISSIONS / "chain.yaml"),
                             "--out", str(tmp_path / "b")), "budget needs the plot extra")


def test_bad_options_are_one_line_and_exit_2() -> None:
    mission = str(MISSIONS / "paper_lemniscate.yaml")
    _one_line_error(formation("run", mission, "--clock", "sometimes"), "--clock")
    _one_line_error(formation("check", mission, "--clock", "never"), "--clock")
    _one_line_error(formation("animate", "x", "--playback", "0"), "--playback")
