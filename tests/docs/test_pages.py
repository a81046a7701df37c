"""The documentation's examples work: every YAML block of docs/*.md and README.md is a
mission the loader accepts (a `# fragment` block merged into its page's first mission, or the
paper's where the page has none; a `# campaign` block a campaign the campaign loader accepts),
every `formation check` shown passes, and every `formation` command shown names a subcommand
and options that exist.

docs/custom_law.md's blocks are flown by tests/control/test_custom_law_doc.py (they name a
module the page itself defines), so they are left to it here."""

from __future__ import annotations

import argparse
import importlib.util
import re
import shlex
from pathlib import Path
from typing import Any

import pytest
import yaml

from tests.helpers.flight import MISSIONS, ROOT

PAGES = [*sorted((ROOT / "docs").glob("*.md")), ROOT / "README.md"]
FLOWN_ELSEWHERE = {"custom_law.md"}
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.M | re.S)
SPAN = re.compile(r"`([^`\n]+)`")
FRAGMENT, CAMPAIGN = "# fragment", "# campaign"


def _blocks(page: Path, language: str) -> list[str]:
    return [body for lang, body in FENCE.findall(page.read_text()) if lang == language]


def _yaml_blocks() -> list[tuple[str, int, str]]:
    return [(page.name, k, body) for page in PAGES if page.name not in FLOWN_ELSEWHERE
            for k, body in enumerate(_blocks(page, "yaml"))]


def _base_mission(page: str) -> dict[str, Any]:
    """The page's first complete mission, else the paper's."""
    path = ROOT / page if page == "README.md" else ROOT / "docs" / page
    for body in _blocks(path, "yaml"):
        data = yaml.safe_load(body)
        if isinstance(data, dict) and "vehicles" in data:
            return data
    return yaml.safe_load((MISSIONS / "paper_lemniscate.yaml").read_text())


def test_the_pages_have_yaml_to_check() -> None:
    names = {page for page, _, _ in _yaml_blocks()}
    assert {"writing-a-mission.md", "README.md", "campaigns.md"} <= names
    fragments = [b for _, _, b in _yaml_blocks() if b.startswith(FRAGMENT)]
    assert len(fragments) >= 20  # every block of writing-a-mission has its example


@pytest.mark.parametrize(("page", "index", "body"), _yaml_blocks(),
                         ids=[f"{p}#{k}" for p, k, _ in _yaml_blocks()])
def test_every_yaml_block_is_accepted(page: str, index: int, body: str,
                                      tmp_path: Path) -> None:
    from gcs.run.missions import parse_mission

    data = yaml.safe_load(body)
    assert isinstance(data, dict), f"{page} block {index}: not a mapping"
    if body.startswith(CAMPAIGN):
        _check_campaign(body, tmp_path)
        return
    if body.startswith(FRAGMENT):
        mission = {**_base_mission(page), **data}
    else:
        assert "vehicles" in data, (
            f"{page} block {index}: neither a mission nor marked '{FRAGMENT}' or '{CAMPAIGN}'")
        mission = data
    parse_mission(mission, f"{page} block {index}")


def _check_campaign(body: str, tmp_path: Path) -> None:
    """The campaign as a file in campaigns/ beside the checkout's missions/ (its mission path
    is relative to the campaign file), loaded and expanded: every run's mission valid or
    refused in one line."""
    from gcs.campaign.expand import expand
    from gcs.campaign.spec import load_campaign

    (tmp_path / "missions").symlink_to(MISSIONS)
    (tmp_path / "campaigns").mkdir()
    path = tmp_path / "campaigns" / "example.yaml"
    path.write_text(body)
    campaign, mission_path = load_campaign(path)
    plans = expand(campaign, mission_path, str(path), None)
    assert len(plans) == campaign.runs
    assert any(p.refused is None for p in plans)


def test_the_readme_mission_is_the_page_one() -> None:
    readme = _blocks(ROOT / "README.md", "yaml")
    page = _blocks(ROOT / "docs" / "writing-a-mission.md", "yaml")
    assert readme[0] == page[0]


# -- commands -------------------------------------------------------------------------------

SAVED = {"circle4.yaml": ("writing-a-mission.md", 0)}
"""Files a page tells the reader to save: name -> (page, index of its yaml block)."""


def _shell_commands() -> list[str]:
    out = []
    for page in PAGES:
        for body in _blocks(page, "sh"):
            for line in body.splitlines():
                line = line.split("  #", 1)[0].strip()
                for part in line.split("&&"):
                    part = part.strip()
                    if part.startswith(("formation ", "python -m ")):
                        out.append(part)
    return out


def _inline_commands() -> list[str]:
    return [span for page in PAGES for span in SPAN.findall(page.read_text())
            if span.startswith("formation ")]


def test_every_formation_check_shown_passes(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    from gcs.cli import main

    checks = [c for c in _shell_commands() if c.startswith("formation check ")]
    assert len(checks) >= 3
    for command in checks:
        target = shlex.split(command)[2]
        path = ROOT / target
        if target in SAVED:
            page, index = SAVED[target]
            path = tmp_path / target
            path.write_text(_blocks(ROOT / "docs" / page, "yaml")[index])
        assert path.is_file(), f"{command}: no such file"
        code = main(["check", str(path)])
        out = capsys.readouterr()
        assert code == 0, f"{command}: {out.err}"
        assert out.out.strip()


def _parsers() -> dict[str, argparse.ArgumentParser]:
    from gcs.campaign import cli as campaign_cli
    from gcs.cli import build_parser
    from vehicle_sim import cli as sim_cli

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    parsers = dict(sub.choices)
    parsers["campaign"] = campaign_cli.build_parser()
    sim = argparse.ArgumentParser(prog="formation sim")
    sim_cli.add_arguments(sim)
    parsers["sim"] = sim
    return parsers


def _options(parser: argparse.ArgumentParser) -> set[str]:
    return set(parser._option_string_actions)


def test_every_formation_command_shown_exists() -> None:
    parsers = _parsers()
    commands = [c for c in _shell_commands() + _inline_commands() if c.startswith("formation ")]
    assert len(commands) >= 30
    for command in commands:
        words = command.split()
        assert len(words) > 1 and words[1] in parsers, f"{command}: no such subcommand"
        if words[1:3] == ["campaign", "report"]:
            continue
        known = _options(parsers[words[1]])
        for word in words[2:]:
            option = word.split("=", 1)[0]
            if option.startswith("--"):
                assert option in known, f"{command}: {words[1]} has no option {option}"


def test_every_python_module_shown_exists() -> None:
    modules = {c.split()[2] for c in _shell_commands() if c.startswith("python -m ")}
    spans = [s for page in PAGES for s in SPAN.findall(page.read_text())]
    modules |= {s.split()[2] for s in spans if s.startswith("python -m ") and len(s.split()) > 2}
    modules = {m for m in modules if re.fullmatch(r"[\w.]+", m)} - {"pytest", "venv"}
    assert "gcs.mission.reference" in modules
    for module in sorted(modules):
        assert importlib.util.find_spec(module) is not None, f"python -m {module}: not found"
